// Inertial fitting of projection subsets: imaging, moments, Welzl's circle, and
// the similarity (docs/fitting.md).
#include "cezanne/composite/fit.h"

#include "cezanne/trace/render.h"

#include <algorithm>
#include <cstdint>

namespace cz {
namespace {

// Coverage of `subset` under `proj` on a canvas window, `nx` by `ny` cells: the
// renderer itself over that window, one sample a cell at its center, that subset
// alone and unshaded.
std::vector<uint8_t> coverage(const ResolvedScene& rs, const EmbreeScene& scene, int subset,
                              const Projection& proj, const Window& canvas, int nx, int ny) {
    ResolvedScene alone = rs;
    alone.window = canvas;
    alone.width = nx, alone.height = ny, alone.spp = 1;
    alone.projections[size_t(subset)].model = proj;
    alone.projections[size_t(subset)].placement = Similarity{};
    RenderSettings set;
    set.ray.tol = 0.25;  // in cells: fitting needs the region, not sub-pixel hits
    set.quiet = true;
    set.shade = false;
    set.subset = subset;
    const Image img = renderImage(alone, scene, set, nullptr);
    std::vector<uint8_t> mask(size_t(nx) * ny, 0);
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) mask[size_t(j) * nx + i] = img.at(i, j).objectId >= 0.0f;
    return mask;
}

}  // namespace

Window fitCanvas(const Window& w, double margin) {
    const double dx = margin * (w.xmax - w.xmin), dy = margin * (w.ymax - w.ymin);
    return {w.xmin - dx, w.xmax + dx, w.ymin - dy, w.ymax + dy};
}

Region imageSubset(const ResolvedScene& rs, const EmbreeScene& scene, int subset,
                   const Projection& proj, const Window& canvas, int resolution, double minCell) {
    Region region;
    const double cw = canvas.xmax - canvas.xmin, ch = canvas.ymax - canvas.ymin;
    // Pass 1: the canvas in cells of about 4 pixels (at most 640 across), for the
    // region's box.
    const double spanX = cw / (rs.window.xmax - rs.window.xmin), spanY = ch / (rs.window.ymax - rs.window.ymin);
    const int nx0 = std::clamp(int(std::ceil(0.25 * rs.width * spanX)), 8, 640);
    const int ny0 = std::clamp(int(std::ceil(0.25 * rs.height * spanY)), 8, 640);
    const auto coarse = coverage(rs, scene, subset, proj, canvas, nx0, ny0);
    int iLo = nx0, iHi = -1, jLo = ny0, jHi = -1;
    for (int j = 0; j < ny0; ++j)
        for (int i = 0; i < nx0; ++i)
            if (coarse[size_t(j) * nx0 + i])
                iLo = std::min(iLo, i), iHi = std::max(iHi, i), jLo = std::min(jLo, j), jHi = std::max(jHi, j);
    if (iHi < 0) return region;  // nothing inside the canvas

    // Pass 2: that box, padded by a coarse cell and kept inside the canvas, in
    // square cells: `resolution` across its longer side, none smaller than minCell.
    Vec2 lo = canvas.screenPoint(iLo - 1.0, jHi + 2.0, nx0, ny0);
    Vec2 hi = canvas.screenPoint(iHi + 2.0, jLo - 1.0, nx0, ny0);
    lo = glm::max(lo, Vec2(canvas.xmin, canvas.ymin)), hi = glm::min(hi, Vec2(canvas.xmax, canvas.ymax));
    const double w = hi.x - lo.x, h = hi.y - lo.y;
    const double cellSize = std::max(std::max(w, h) / resolution, minCell);
    const int nx = std::max(1, int(std::ceil(w / cellSize))), ny = std::max(1, int(std::ceil(h / cellSize)));
    const Window fine{lo.x, lo.x + nx * cellSize, lo.y, lo.y + ny * cellSize};
    const auto mask = coverage(rs, scene, subset, proj, fine, nx, ny);
    region.cell = {cellSize, cellSize};
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
            if (!mask[size_t(j) * nx + i]) continue;
            const Vec2 X = fine.screenPoint(i + 0.5, j + 0.5, nx, ny);
            // The fine grid starts at the box's low corner, so its last column
            // and its top row may run past the canvas: only cells inside count.
            if (X.x <= canvas.xmax && X.y <= canvas.ymax) region.points.push_back(X);
        }
    return region;
}

Circle smallestEnclosingCircle(std::vector<Vec2> pts) {
    // Deterministic shuffle (a fixed LCG), then Welzl's incremental form.
    uint64_t state = 0x9e3779b97f4a7c15ull;
    for (size_t i = pts.size(); i > 1; --i) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        std::swap(pts[i - 1], pts[size_t((state >> 33) % i)]);
    }
    auto contains = [](const Circle& c, const Vec2& p) {
        return glm::length(p - c.center) <= c.radius * (1.0 + 1e-12) + 1e-300;
    };
    auto fromTwo = [](const Vec2& a, const Vec2& b) {
        return Circle{0.5 * (a + b), 0.5 * glm::length(a - b)};
    };
    auto fromThree = [&](const Vec2& a, const Vec2& b, const Vec2& c) {
        const Vec2 ab = b - a, ac = c - a;
        const double d = 2.0 * (ab.x * ac.y - ab.y * ac.x);
        if (std::abs(d) < 1e-300) {  // collinear: the widest pair
            Circle best = fromTwo(a, b);
            for (const Circle& o : {fromTwo(a, c), fromTwo(b, c)})
                if (o.radius > best.radius) best = o;
            return best;
        }
        const double b2 = glm::dot(ab, ab), c2 = glm::dot(ac, ac);
        const Vec2 center = a + Vec2(ac.y * b2 - ab.y * c2, ab.x * c2 - ac.x * b2) / d;
        return Circle{center, glm::length(center - a)};
    };
    Circle c{pts.empty() ? Vec2(0.0) : pts[0], 0.0};
    for (size_t i = 1; i < pts.size(); ++i) {
        if (contains(c, pts[i])) continue;
        c = {pts[i], 0.0};
        for (size_t j = 0; j < i; ++j) {
            if (contains(c, pts[j])) continue;
            c = fromTwo(pts[i], pts[j]);
            for (size_t k = 0; k < j; ++k)
                if (!contains(c, pts[k])) c = fromThree(pts[i], pts[j], pts[k]);
        }
    }
    return c;
}

RegionMoments regionMoments(const Region& region) {
    RegionMoments m;
    const size_t n = region.points.size();
    if (n == 0) return m;
    const double cellArea = region.cell.x * region.cell.y;
    Vec2 sum(0.0);
    for (const Vec2& p : region.points) sum += p;
    m.area = double(n) * cellArea;
    m.centroid = sum / double(n);
    double sxx = 0.0, sxy = 0.0, syy = 0.0;
    for (const Vec2& p : region.points) {
        const Vec2 d = p - m.centroid;
        sxx += d.x * d.x, sxy += d.x * d.y, syy += d.y * d.y;
    }
    // Each cell's own inertia (a w x h box: w^2 / 12 per unit area).
    sxx = (sxx + n * region.cell.x * region.cell.x / 12.0) * cellArea;
    syy = (syy + n * region.cell.y * region.cell.y / 12.0) * cellArea;
    sxy *= cellArea;
    m.second = Mat2(sxx, sxy, sxy, syy);
    // Eigen-decomposition of the symmetric 2x2.
    const double tr = sxx + syy, diff = sxx - syy;
    const double root = std::sqrt(diff * diff + 4.0 * sxy * sxy);
    m.l1 = 0.5 * (tr + root), m.l2 = 0.5 * (tr - root);
    const double angle = 0.5 * std::atan2(2.0 * sxy, diff);  // major axis
    const Vec2 major(std::cos(angle), std::sin(angle)), minor(-major.y, major.x);
    m.axes = Mat2(major, minor);  // columns; det +1
    // The enclosing circle of every cell's corners.
    std::vector<Vec2> corners;
    corners.reserve(4 * n);
    const Vec2 h = 0.5 * region.cell;
    for (const Vec2& p : region.points)
        for (const Vec2 o : {Vec2(-h.x, -h.y), Vec2(h.x, -h.y), Vec2(-h.x, h.y), Vec2(h.x, h.y)})
            corners.push_back(p + o);
    const Circle c = smallestEnclosingCircle(std::move(corners));
    m.radius = c.radius;
    m.circleCenter = c.center;
    return m;
}

Similarity fitRegions(const RegionMoments& src, const RegionMoments& dst) {
    Similarity f;
    f.ci = src.centroid;
    f.cd = dst.centroid;
    f.k = src.radius > 0.0 ? dst.radius / src.radius : 1.0;
    auto isotropic = [](const RegionMoments& m) {
        return !(m.l1 + m.l2 > 0.0) || (m.l1 - m.l2) / (m.l1 + m.l2) < 0.05;
    };
    if (isotropic(src) || isotropic(dst)) {  // no unique axes: R = I, translation and k stay
        f.degenerate = true;
        return f;
    }
    Mat2 R = dst.axes * glm::transpose(src.axes);  // T S^-1, S orthonormal
    if (R[0][0] + R[1][1] < 0.0) R = -R;            // the smaller of the two angles
    f.R = R;
    return f;
}

Mat2 rotation(double degrees) {
    const double a = degrees * kPi / 180.0, c = std::cos(a), s = std::sin(a);
    return Mat2(c, s, -s, c);  // columns (c, s) and (-s, c)
}

Similarity adjustFit(Similarity f, const FitControls& c) {
    if (c.rotate != 0.0) f.R = rotation(c.rotate) * f.R;
    f.k *= c.scale;
    f.cd += c.offset;
    return f;
}

// Cells across the longer side of a region's box: the enclosing circle's radius
// is then within about 0.5% (a cell's half diagonal over the radius).
constexpr int kFitResolution = 200;

void fitProjections(ResolvedScene& rs, const EmbreeScene& scene) {
    const Window canvasBase = rs.window;
    // The fine pass's cells need be no smaller than a pixel: the viewer sees no finer.
    const double pixel = std::min((rs.window.xmax - rs.window.xmin) / rs.width,
                                  (rs.window.ymax - rs.window.ymin) / rs.height);
    for (size_t p = 1; p < rs.projections.size(); ++p) {
        ResolvedProjection& rp = rs.projections[p];
        if (!rp.fit || scene.subsetEmpty(int(p))) continue;
        const FitControls& c = rp.fitControls;
        const Window canvas = fitCanvas(canvasBase, c.margin);
        const Region own = imageSubset(rs, scene, int(p), rp.model, canvas, kFitResolution, pixel);
        const Region target = imageSubset(rs, scene, int(p), rs.projections[0].model, canvas, kFitResolution, pixel);
        const std::string name = "projection '" + rp.model.name + "': ";
        Similarity f;
        if (own.points.empty() || target.points.empty()) {
            const char* under = own.points.empty() ? "its own projection" : "the default projection";
            rs.warnings.push_back(name + "its subset covers nothing inside the window" +
                                  (c.margin > 0.0 ? " and its fit_margin" : "") + " under " + under +
                                  ": the fit is the identity");
        } else if (c.translateOnly) {
            f.ci = regionMoments(own).centroid;
            f.cd = regionMoments(target).centroid;
        } else {
            f = fitRegions(regionMoments(own), regionMoments(target));
            if (f.degenerate)
                rs.warnings.push_back(name + "its region is nearly isotropic: no unique inertia axes, "
                                             "R = identity (translation and scale still apply)");
        }
        rp.placement = adjustFit(f, c);
    }
}

}  // namespace cz
