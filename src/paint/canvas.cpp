// Rasterizing strokes: a round brush swept along the sampled spline, coverage from
// the distance to the curve (a one-pixel ramp at the rim), composited "over" in
// drawing order. Tiles run in parallel; within a tile the order is the global one.
#include "cezanne/paint/canvas.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace cz {

Canvas::Canvas(int w, int h)
    : width(w),
      height(h),
      premult(size_t(w) * h * 3, 0.0f),
      alpha(size_t(w) * h, 0.0f),
      owner(size_t(w) * h, -1) {}

void Canvas::color(size_t i, float out[3]) const {
    const float a = alpha[i];
    for (int c = 0; c < 3; ++c) out[c] = a > 0 ? premult[3 * i + c] / a : 0.0f;
}

namespace {

constexpr int kTile = 64;

struct Footprint {
    std::vector<glm::vec2> poly;
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixel box [x0, x1) x [y0, y1), clipped
};

Footprint footprint(const Stroke& s, int width, int height) {
    Footprint f;
    // Segments of half a radius keep the chord within a fraction of a pixel of
    // the spline for the curvature strokes can have.
    f.poly = strokePolyline(s, std::max(1.0f, 0.5f * s.radius));
    glm::vec2 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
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

// Squared distance from pixel centres in [x0, x1) x [y0, y1) to the polyline,
// kept as a minimum in `d2` (row stride x1 - x0).
void distanceField(const std::vector<glm::vec2>& poly, float reach, int x0, int y0, int x1, int y1,
                   std::vector<float>& d2) {
    const int w = x1 - x0;
    std::fill(d2.begin(), d2.begin() + size_t(w) * (y1 - y0),
              std::numeric_limits<float>::infinity());
    const size_t segments = poly.size() == 1 ? 1 : poly.size() - 1;
    for (size_t k = 0; k < segments; ++k) {
        const glm::vec2 a = poly[k], b = poly[std::min(k + 1, poly.size() - 1)];
        const glm::vec2 ab = b - a;
        const float l2 = glm::dot(ab, ab);
        const float inv = l2 > 0 ? 1.0f / l2 : 0.0f;
        const int sx0 = std::max(x0, int(std::floor(std::min(a.x, b.x) - reach)));
        const int sx1 = std::min(x1, int(std::ceil(std::max(a.x, b.x) + reach)) + 1);
        const int sy0 = std::max(y0, int(std::floor(std::min(a.y, b.y) - reach)));
        const int sy1 = std::min(y1, int(std::ceil(std::max(a.y, b.y) + reach)) + 1);
        for (int y = sy0; y < sy1; ++y) {
            const float apy = float(y) + 0.5f - a.y;
            float* row = d2.data() + size_t(y - y0) * w - x0;
            for (int x = sx0; x < sx1; ++x) {
                const float apx = float(x) + 0.5f - a.x;
                const float t = std::clamp((apx * ab.x + apy * ab.y) * inv, 0.0f, 1.0f);
                const float ex = apx - t * ab.x, ey = apy - t * ab.y;
                row[x] = std::min(row[x], ex * ex + ey * ey);
            }
        }
    }
}

}  // namespace

DrawCounts drawStrokes(Canvas& canvas, const std::vector<Stroke>& strokes, size_t first,
                       size_t last, const std::vector<int>& ids, bool clipIds) {
    DrawCounts total;
    if (last <= first) return total;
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

    std::vector<DrawCounts> counts(bins.size());
    tbb::parallel_for(size_t(0), bins.size(), [&](size_t t) {
        const int ox = int(t % tx) * kTile, oy = int(t / tx) * kTile;
        const int ex = std::min(W, ox + kTile), ey = std::min(H, oy + kTile);
        std::vector<float> d2(size_t(kTile) * kTile);
        DrawCounts c;
        for (std::uint32_t k : bins[t]) {
            const Stroke& s = strokes[first + k];
            const Footprint& f = feet[k];
            const int x0 = std::max(ox, f.x0), x1 = std::min(ex, f.x1);
            const int y0 = std::max(oy, f.y0), y1 = std::min(ey, f.y1);
            if (x1 <= x0 || y1 <= y0) continue;
            const float rim = s.radius + 0.5f;
            distanceField(f.poly, rim, x0, y0, x1, y1, d2);
            const float r2 = rim * rim;
            const float col[3] = {s.color[0] * 255.0f, s.color[1] * 255.0f, s.color[2] * 255.0f};
            const int w = x1 - x0;
            for (int y = y0; y < y1; ++y) {
                for (int x = x0; x < x1; ++x) {
                    const float dd = d2[size_t(y - y0) * w + (x - x0)];
                    if (!(dd < r2)) continue;
                    const float cov = std::min(1.0f, rim - std::sqrt(dd));
                    const size_t i = size_t(y) * W + x;
                    if (clipIds && ids[i] != s.objectId) continue;
                    const float kk = cov * s.opacity;
                    float* pm = &canvas.premult[3 * i];
                    for (int ch = 0; ch < 3; ++ch) pm[ch] = col[ch] * kk + pm[ch] * (1 - kk);
                    canvas.alpha[i] = kk + canvas.alpha[i] * (1 - kk);
                    if (cov >= 0.5f) {
                        canvas.owner[i] = std::int32_t(first + k);
                        ++c.strokePixels;
                        if (ids[i] != s.objectId) ++c.crossingPixels;
                    }
                }
            }
        }
        counts[t] = c;
    });
    for (const DrawCounts& c : counts) {
        total.strokePixels += c.strokePixels;
        total.crossingPixels += c.crossingPixels;
    }
    return total;
}

}  // namespace cz
