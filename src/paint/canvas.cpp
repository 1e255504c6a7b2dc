// Rasterizing strokes: a round brush swept along the sampled spline, coverage from
// the distance to the curve (a one-pixel ramp at the rim), composited "over" in
// drawing order. Tiles run in parallel; within a tile the order is the global one.
#include "cezanne/paint/canvas.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "cezanne/common/frame_buffer.h"

namespace cz {

Canvas::Canvas(int w, int h) : width(w), height(h) {
    assignFrame(premult, size_t(w) * h * 3, 0.0f);
    assignFrame(alpha, size_t(w) * h, 0.0f);
    assignFrame(owner, size_t(w) * h, std::int32_t(-1));
}

namespace {

constexpr int kTile = 64;
constexpr float kBig = std::numeric_limits<float>::max();
// How far the drawn chords may stray from the spline, in pixels.
constexpr float kCurveTolerance = 0.2f;

struct Footprint {
    std::vector<glm::vec2> poly;
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixel box [x0, x1) x [y0, y1), clipped
};

Footprint footprint(const Stroke& s, int width, int height) {
    Footprint f;
    f.poly = strokePolyline(s, kCurveTolerance);
    glm::vec2 lo(kBig), hi(-kBig);
    for (const auto& q : f.poly) {
        lo = glm::min(lo, q);
        hi = glm::max(hi, q);
    }
    const float reach = s.radius + 1.0f;
    f.x0 = std::max(0, int(std::floor(lo.x - reach)));
    f.y0 = std::max(0, int(std::floor(lo.y - reach)));
    f.x1 = std::min(width, int(std::ceil(hi.x + reach)) + 1);
    f.y1 = std::min(height, int(std::ceil(hi.y + reach)) + 1);
    if (f.poly.empty()) f.x1 = f.x0;
    return f;
}

// The x-interval [lo, hi] of the row y within distance rho of the segment a-b: the
// capsule is convex and the union of two discs and a rectangle, so the interval
// is the hull of theirs.
bool capsuleRow(glm::vec2 a, glm::vec2 b, float rho, float y, float& lo, float& hi) {
    lo = kBig;
    hi = -kBig;
    for (const glm::vec2& c : {a, b}) {
        const float dy = y - c.y, h2 = rho * rho - dy * dy;
        if (h2 >= 0) {
            const float h = std::sqrt(h2);
            lo = std::min(lo, c.x - h);
            hi = std::max(hi, c.x + h);
        }
    }
    const glm::vec2 ab = b - a;
    const float len = glm::length(ab);
    if (len > 1e-6f) {
        const glm::vec2 u = ab / len, n(-u.y, u.x);
        const float dy = y - a.y;
        float tlo = -kBig, thi = kBig;  // in t = x - a.x
        // mn <= coef * t + c0 <= mx
        auto clip = [&](float coef, float c0, float mn, float mx) {
            if (std::fabs(coef) < 1e-9f) return c0 >= mn && c0 <= mx;
            float t1 = (mn - c0) / coef, t2 = (mx - c0) / coef;
            if (t1 > t2) std::swap(t1, t2);
            tlo = std::max(tlo, t1);
            thi = std::min(thi, t2);
            return true;
        };
        if (clip(n.x, n.y * dy, -rho, rho) && clip(u.x, u.y * dy, 0, len) && tlo <= thi) {
            lo = std::min(lo, a.x + tlo);
            hi = std::max(hi, a.x + thi);
        }
    }
    return lo <= hi;
}

float segmentDistance(glm::vec2 a, glm::vec2 ab, float inv, glm::vec2 q) {
    const glm::vec2 aq = q - a;
    const float t = std::clamp(glm::dot(aq, ab) * inv, 0.0f, 1.0f);
    return glm::length(aq - t * ab);
}

// Per-tile scratch: the stroke's coverage over the tile and the span of each row
// it touched, so compositing and clearing visit only those pixels; and the span
// of each row that is not yet done (opaque and owned), outside which a stroke
// drawn under the ones before it can change nothing, so its coverage is not
// computed there.
struct Scratch {
    std::vector<float> cov = std::vector<float>(size_t(kTile) * kTile, 0.0f);
    int rowLo[kTile], rowHi[kTile];
    int todoLo[kTile], todoHi[kTile];  // image x, inclusive; empty when lo > hi
};

// Coverage of the stroke (polyline, radius r) over [x0, x1) x [y0, y1) of a tile
// whose corner is (ox, oy), within each row's span still to do. Inside r - 1/2 of
// some segment coverage is 1 and needs no distance; only the rim does.
void coverage(const std::vector<glm::vec2>& poly, float r, int ox, int oy, int x0, int y0, int x1,
              int y1, Scratch& sc) {
    const float outer = r + 0.5f, inner = r - 0.5f;
    for (int y = y0; y < y1; ++y) {
        sc.rowLo[y - oy] = x1;
        sc.rowHi[y - oy] = x0 - 1;
    }
    const size_t segments = poly.size() == 1 ? 1 : poly.size() - 1;
    for (size_t k = 0; k < segments; ++k) {
        const glm::vec2 a = poly[k], b = poly[std::min(k + 1, poly.size() - 1)];
        if (std::max(a.x, b.x) + outer < float(x0) || std::min(a.x, b.x) - outer > float(x1) ||
            std::max(a.y, b.y) + outer < float(y0) || std::min(a.y, b.y) - outer > float(y1))
            continue;
        const glm::vec2 ab = b - a;
        const float l2 = glm::dot(ab, ab), inv = l2 > 0 ? 1 / l2 : 0.0f;
        const int sy0 = std::max(y0, int(std::floor(std::min(a.y, b.y) - outer)));
        const int sy1 = std::min(y1, int(std::ceil(std::max(a.y, b.y) + outer)) + 1);
        for (int y = sy0; y < sy1; ++y) {
            const int tlo = std::max(x0, sc.todoLo[y - oy]);
            const int thi = std::min(x1 - 1, sc.todoHi[y - oy]);
            if (tlo > thi) continue;
            const float yc = float(y) + 0.5f;
            float lo, hi;
            if (!capsuleRow(a, b, outer, yc, lo, hi)) continue;
            // Pixel x is in when its centre x + 1/2 lies in [lo, hi].
            const int xo0 = std::max(tlo, int(std::ceil(lo - 0.5f)));
            const int xo1 = std::min(thi, int(std::floor(hi - 0.5f)));
            if (xo0 > xo1) continue;
            int& rlo = sc.rowLo[y - oy];
            int& rhi = sc.rowHi[y - oy];
            rlo = std::min(rlo, xo0);
            rhi = std::max(rhi, xo1);
            float* row = sc.cov.data() + size_t(y - oy) * kTile - ox;
            int xi0 = xo1 + 1, xi1 = xo1;
            if (inner > 0 && capsuleRow(a, b, inner, yc, lo, hi)) {
                xi0 = std::max(xo0, int(std::ceil(lo - 0.5f)));
                xi1 = std::min(xo1, int(std::floor(hi - 0.5f)));
                if (xi0 > xi1) {
                    xi0 = xo1 + 1;
                    xi1 = xo1;
                }
                for (int x = xi0; x <= xi1; ++x) row[x] = 1.0f;
            }
            auto rim = [&](int from, int to) {
                for (int x = from; x <= to; ++x) {
                    if (row[x] >= 1.0f) continue;
                    const float d = segmentDistance(a, ab, inv, {float(x) + 0.5f, yc});
                    row[x] = std::max(row[x], std::clamp(outer - d, 0.0f, 1.0f));
                }
            };
            rim(xo0, xi0 - 1);
            rim(xi1 + 1, xo1);
        }
    }
}

}  // namespace

void drawStrokes(Canvas& canvas, const std::vector<Stroke>& strokes, size_t first, size_t last,
                 const std::vector<int>& ids, bool clipIds) {
    if (last <= first) return;
    const int W = canvas.width, H = canvas.height;
    std::vector<Footprint> feet(last - first);
    tbb::parallel_for(size_t(0), feet.size(),
                      [&](size_t k) { feet[k] = footprint(strokes[first + k], W, H); });

    const int tx = (W + kTile - 1) / kTile, ty = (H + kTile - 1) / kTile;
    std::vector<std::vector<std::uint32_t>> bins(size_t(tx) * ty);
    for (size_t k = 0; k < feet.size(); ++k) {
        const Footprint& f = feet[k];
        if (f.x1 <= f.x0 || f.y1 <= f.y0) continue;
        for (int b = f.y0 / kTile; b <= (f.y1 - 1) / kTile; ++b)
            for (int a = f.x0 / kTile; a <= (f.x1 - 1) / kTile; ++a)
                bins[size_t(b) * tx + a].push_back(std::uint32_t(k));
    }

    tbb::parallel_for(size_t(0), bins.size(), [&](size_t t) {
        if (bins[t].empty()) return;
        const int ox = int(t % tx) * kTile, oy = int(t / tx) * kTile;
        const int ex = std::min(W, ox + kTile), ey = std::min(H, oy + kTile);
        Scratch sc;
        for (int y = oy; y < ey; ++y) {
            sc.todoLo[y - oy] = ox;
            sc.todoHi[y - oy] = ex - 1;
        }
        // The batch is composited front to back ("under") into a tile-local layer,
        // then that layer over the canvas: the same as drawing back to front, but a
        // pixel is done once it is opaque and owned, and so is a whole tile, so the
        // heavy overdraw of long strokes costs little.
        std::vector<float> color(size_t(kTile) * kTile * 3, 0.0f),
            alpha(size_t(kTile) * kTile, 0.0f);
        std::vector<std::int32_t> owner(size_t(kTile) * kTile, -1);
        int pending = (ex - ox) * (ey - oy);
        for (auto it = bins[t].rbegin(); it != bins[t].rend() && pending > 0; ++it) {
            const std::uint32_t k = *it;
            const Stroke& s = strokes[first + k];
            const Footprint& f = feet[k];
            const int x0 = std::max(ox, f.x0), x1 = std::min(ex, f.x1);
            const int y0 = std::max(oy, f.y0), y1 = std::min(ey, f.y1);
            if (x1 <= x0 || y1 <= y0) continue;
            bool todo = false;
            for (int y = y0; y < y1 && !todo; ++y)
                todo = std::max(x0, sc.todoLo[y - oy]) <= std::min(x1 - 1, sc.todoHi[y - oy]);
            if (!todo) continue;
            coverage(f.poly, s.radius, ox, oy, x0, y0, x1, y1, sc);
            const float col[3] = {s.color[0] * 255.0f, s.color[1] * 255.0f, s.color[2] * 255.0f};
            const std::int32_t id = std::int32_t(first + k);
            for (int y = y0; y < y1; ++y) {
                if (sc.rowLo[y - oy] > sc.rowHi[y - oy]) continue;
                float* row = sc.cov.data() + size_t(y - oy) * kTile - ox;
                for (int x = sc.rowLo[y - oy]; x <= sc.rowHi[y - oy]; ++x) {
                    const float cov = row[x];
                    row[x] = 0.0f;  // cleared for the next stroke
                    if (cov <= 0) continue;
                    if (clipIds && ids[size_t(y) * W + x] != s.objectId) continue;
                    const size_t li = size_t(y - oy) * kTile + (x - ox);
                    if (alpha[li] >= 1.0f && owner[li] >= 0) continue;
                    const float w = (1.0f - alpha[li]) * cov * s.opacity;
                    for (int ch = 0; ch < 3; ++ch) color[3 * li + ch] += w * col[ch];
                    alpha[li] = std::min(1.0f, alpha[li] + w);
                    if (cov >= 0.5f && owner[li] < 0) owner[li] = id;
                    if (alpha[li] >= 1.0f && owner[li] >= 0) --pending;
                }
                const std::int32_t* own = owner.data() + size_t(y - oy) * kTile - ox;
                const float* al = alpha.data() + size_t(y - oy) * kTile - ox;
                auto done = [&](int x) { return al[x] >= 1.0f && own[x] >= 0; };
                int& tlo = sc.todoLo[y - oy];
                int& thi = sc.todoHi[y - oy];
                while (tlo <= thi && done(tlo)) ++tlo;
                while (thi >= tlo && done(thi)) --thi;
            }
        }
        for (int y = oy; y < ey; ++y)
            for (int x = ox; x < ex; ++x) {
                const size_t li = size_t(y - oy) * kTile + (x - ox), i = size_t(y) * W + x;
                const float keep = 1.0f - alpha[li];
                float* pm = &canvas.premult[3 * i];
                for (int ch = 0; ch < 3; ++ch) pm[ch] = color[3 * li + ch] + keep * pm[ch];
                canvas.alpha[i] = alpha[li] + keep * canvas.alpha[i];
                if (owner[li] >= 0) canvas.owner[i] = owner[li];
            }
    });
}

}  // namespace cz
