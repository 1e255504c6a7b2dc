// G-buffer guidance for the painterly pass (Meier 1996): normalized depth,
// projected normals and object ids, with a warning for each missing channel.
#include "cezanne/paint/guide.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "cezanne/common/frame_buffer.h"
#include "cezanne/paint/params.h"
#include "cezanne/paint/view_fit.h"

namespace cz {

bool hasChannel(const LoadedRender& in, const char* channel) {
    for (int c = 0; c < kPixelChannels; ++c)
        if (kChannelNames[c] == channel) return in.present[c];
    return false;
}

namespace {

// The derivative of a pixel quantity along one image axis, from neighbours on the
// same object only, so a silhouette does not tilt the surface; false if none.
template <typename F>
bool axisDerivative(const Image& img, int i, int j, int di, int dj, F value,
                    decltype(value(img.at(0, 0)))& out) {
    const Pixel& c = img.at(i, j);
    auto same = [&](int x, int y) {
        if (x < 0 || y < 0 || x >= img.width || y >= img.height) return false;
        const Pixel& q = img.at(x, y);
        return q.objectId == c.objectId && std::isfinite(q.z) && std::isfinite(q.px) &&
               std::isfinite(q.py) && std::isfinite(q.pz);
    };
    const bool fwd = same(i + di, j + dj), back = same(i - di, j - dj);
    if (fwd && back)
        out = (value(img.at(i + di, j + dj)) - value(img.at(i - di, j - dj))) * 0.5;
    else if (fwd)
        out = value(img.at(i + di, j + dj)) - value(c);
    else if (back)
        out = value(c) - value(img.at(i - di, j - dj));
    return fwd || back;
}

struct Projected {
    glm::dvec2 dir{0};  // image direction of N
    double tilt = 0;    // sin of the angle between N and the view axis
};

// N in image space without the camera. J = [dP/di dP/dj] spans the tangent plane,
// and moving along the view ray V leaves a point's pixel in place, so N = a Jx +
// b Jy + c V projects to (a, b) pixels. V comes from fitView; where the view
// could not be fitted, from Z: Z = (P - E).F has unit gradient F, so the surface
// gradient of Z is F's tangential part, F_t = J (J^T J)^-1 (dZ/di, dZ/dj), and F
// is F_t minus its normal part (orthographic, as seen along F).
bool projectNormal(const Image& img, const ViewFit& view, int i, int j, Projected& out) {
    const Pixel& px = img.at(i, j);
    auto pos = [](const Pixel& q) { return glm::dvec3(q.px, q.py, q.pz); };
    auto depth = [](const Pixel& q) { return double(q.z); };
    glm::dvec3 ji, jj;
    double zi = 0, zj = 0;
    if (!axisDerivative(img, i, j, 1, 0, pos, ji) || !axisDerivative(img, i, j, 0, 1, pos, jj) ||
        !axisDerivative(img, i, j, 1, 0, depth, zi) || !axisDerivative(img, i, j, 0, 1, depth, zj))
        return false;
    const double a = glm::dot(ji, ji), b = glm::dot(ji, jj), c = glm::dot(jj, jj);
    const double det = a * c - b * b;
    if (!(a > 0) || !(c > 0) || !(det > 1e-9 * a * c)) return false;
    const glm::dvec2 grad = glm::dvec2(c * zi - b * zj, a * zj - b * zi) / det;  // (J^T J)^-1 dZ
    glm::dvec3 n(px.nx, px.ny, px.nz);
    n /= glm::length(n);
    glm::dvec3 v;
    if (view.hasAxis) {
        v = view.viewRay(pos(px));
    } else {
        const glm::dvec3 ft = ji * grad.x + jj * grad.y;
        const double t2 = std::min(1.0, glm::dot(ft, ft));
        // The geometric normal on N's side; the eye looks at that side, so F
        // points into the surface.
        glm::dvec3 ng = glm::normalize(glm::cross(ji, jj));
        if (glm::dot(ng, n) < 0) ng = -ng;
        v = ft - std::sqrt(1.0 - t2) * ng;
    }
    const double vol = glm::dot(ji, glm::cross(jj, v));
    const double nv = glm::dot(n, v);
    out.tilt = std::sqrt(std::max(0.0, 1.0 - nv * nv));
    if (std::fabs(vol) > 1e-3 * std::sqrt(a * c)) {
        // Cramer's rule for [Jx Jy V] (a, b, c) = N.
        out.dir = glm::dvec2(glm::dot(n, glm::cross(jj, v)), glm::dot(ji, glm::cross(n, v))) / vol;
    } else {
        // Seen edge-on, V nearly lies in the tangent plane: the image direction in
        // which the surface recedes fastest is the projected normal there.
        out.dir = grad;
    }
    return std::isfinite(out.dir.x) && std::isfinite(out.dir.y);
}

}  // namespace

Guide makeGuide(const LoadedRender& in, const PaintParams& p) {
    const Image& img = in.image;
    Guide g;
    g.width = img.width;
    g.height = img.height;
    const size_t n = img.pixels.size();

    g.hasIds = hasChannel(in, "objectId");
    assignFrame(g.ids, n, 0);
    if (g.hasIds)
        for (size_t i = 0; i < n; ++i) g.ids[i] = int(std::lround(img.pixels[i].objectId));
    else if (p.clipIds)
        g.warnings.push_back("no objectId channel: strokes are not clipped at object edges");

    // Depth, normalized over the hit pixels: the render's depth range may be far
    // wider than what is seen.
    float zmin = INFINITY, zmax = -INFINITY;
    if (hasChannel(in, "Z"))
        for (const Pixel& px : img.pixels)
            if (std::isfinite(px.z)) {
                zmin = std::min(zmin, px.z);
                zmax = std::max(zmax, px.z);
            }
    g.hasDepth = zmin <= zmax;
    if (g.hasDepth) {
        resizeFrame(g.depth, n);
        const float span = zmax - zmin;
        for (size_t i = 0; i < n; ++i) {
            const float z = img.pixels[i].z;
            g.depth[i] = !std::isfinite(z) ? 1.0f : span > 0 ? (z - zmin) / span : 0.0f;
        }
    } else {
        g.warnings.push_back(
            "no Z channel (or no hit pixel): brush size does not follow depth, strokes are "
            "drawn in seeded random order");
    }

    g.hasNormals = hasChannel(in, "N.X") && hasChannel(in, "N.Y") && hasChannel(in, "N.Z");
    assignFrame(g.normalDir, n, glm::vec2(0));
    assignFrame(g.normalTilt, n, 0.0f);
    if (!g.hasNormals) {
        g.warnings.push_back("no N channel: strokes are oriented by the colour gradient only");
        return g;
    }
    const bool hasGeometry = hasChannel(in, "P.X") && hasChannel(in, "P.Y") &&
                             hasChannel(in, "P.Z") && hasChannel(in, "Z");
    if (!hasGeometry)
        g.warnings.push_back(
            "no P or Z channel: normals are projected as if seen along -z (N.x, -N.y)");
    const ViewFit view = hasGeometry ? fitView(img) : ViewFit{};
    tbb::parallel_for(0, img.height, [&](int j) {
        for (int i = 0; i < img.width; ++i) {
            const Pixel& px = img.at(i, j);
            const double len =
                std::sqrt(double(px.nx) * px.nx + double(px.ny) * px.ny + double(px.nz) * px.nz);
            if (!(len > 1e-9) || !std::isfinite(len)) continue;
            Projected pr;
            if (hasGeometry) {
                if (!std::isfinite(px.z) || !projectNormal(img, view, i, j, pr)) continue;
            } else {
                pr.dir = glm::dvec2(px.nx, -px.ny);
                pr.tilt = glm::length(pr.dir) / len;
            }
            const double dl = glm::length(pr.dir);
            if (!(dl > 0) || !std::isfinite(dl)) continue;
            const size_t k = size_t(j) * img.width + i;
            g.normalDir[k] = glm::vec2(pr.dir / dl);
            g.normalTilt[k] = float(std::min(1.0, pr.tilt));
        }
    });
    return g;
}

}  // namespace cz
