// Planning one Hertzmann layer: which grid cells get a stroke, and how each
// stroke grows along the normal to the gradient (or to the projected surface
// normal, after Meier) until the canvas already matches or an object edge stops it.
#include "cezanne/paint/layer.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "cezanne/paint/color.h"
#include "cezanne/paint/hash.h"

namespace cz {

namespace {

enum : std::uint64_t { kStreamOrder = 0, kStreamDirection = 1 };

// Below this luminance gradient (0..255 a pixel) the field has no direction.
constexpr float kVanishingGradient = 1e-3f;
// Below this tilt the surface faces the eye and its normal has no direction either.
constexpr float kVanishingTilt = 0.05f;

float colorDistance(const float* a, const float* b) {
    const float dr = a[0] - b[0], dg = a[1] - b[1], db = a[2] - b[2];
    return std::sqrt(dr * dr + dg * dg + db * db);
}

// The Gaussian mean of `source` around (x0, y0) over pixels of the seed's object,
// with the kernel OIIO's blur uses (sigma, cut at 2 sigma).
void objectBlur(const LayerContext& ctx, double sigma, int x0, int y0, float out[3]) {
    const int W = ctx.ref.width, H = ctx.ref.height;
    const std::vector<float>& src = *ctx.source;
    const std::vector<int>& ids = ctx.guide.ids;
    const int id = ids[size_t(y0) * W + x0];
    const int reach = int(std::ceil(2 * sigma));
    const double inv = 1 / (2 * sigma * sigma), cut = 4 * sigma * sigma;
    // The squared distance is a whole number below `cut`: one exp for each value,
    // not one for each pixel (four times fewer), worked out when first met.
    // (Past 2^16 values, as huge brushes have, each pixel gets its own.)
    const bool table = cut < 65536;
    thread_local std::vector<double> weights;
    if (table) weights.assign(size_t(std::ceil(cut)) + 1, -1.0);
    double sum[3] = {0, 0, 0}, weight = 0;
    for (int y = std::max(0, y0 - reach); y <= std::min(H - 1, y0 + reach); ++y)
        for (int x = std::max(0, x0 - reach); x <= std::min(W - 1, x0 + reach); ++x) {
            const size_t k = size_t(y) * W + x;
            const double d2 = double(x - x0) * (x - x0) + double(y - y0) * (y - y0);
            if (ids[k] != id || d2 >= cut) continue;
            double w;
            if (table) {
                double& t = weights[size_t(d2)];
                if (t < 0) t = std::exp(-d2 * inv);
                w = t;
            } else {
                w = std::exp(-d2 * inv);
            }
            for (int c = 0; c < 3; ++c) sum[c] += w * src[3 * k + c];
            weight += w;
        }
    for (int c = 0; c < 3; ++c) out[c] = float(sum[c] / weight);
}

// The blend weight of the coarser reference at depth zn.
float coarserWeight(const LayerContext& ctx, float zn) {
    if (!ctx.guide.hasDepth || ctx.coarserSigma <= ctx.sigma) return 0.0f;
    return float((effectiveSigma(ctx, zn) - ctx.sigma) / (ctx.coarserSigma - ctx.sigma));
}

// The colour part of referenceAt, for the area error's sweep over every pixel.
void referenceColor(const LayerContext& ctx, size_t k, float out[3]) {
    const float* f = &ctx.ref.rgb[3 * k];
    if (!ctx.coarser) {
        for (int c = 0; c < 3; ++c) out[c] = f[c];
        return;
    }
    const float* q = &ctx.coarser->rgb[3 * k];
    const float w = coarserWeight(ctx, ctx.guide.depth[k]);
    for (int c = 0; c < 3; ++c) out[c] = f[c] + w * (q[c] - f[c]);
}

}  // namespace

ReferenceSample referenceAt(const LayerContext& ctx, size_t k) {
    ReferenceSample s;
    referenceColor(ctx, k, s.rgb);
    const LayerReference& f = ctx.ref;
    if (!ctx.coarser) {
        s.gx = f.gx[k];
        s.gy = f.gy[k];
        return s;
    }
    const LayerReference& q = *ctx.coarser;
    const float w = coarserWeight(ctx, ctx.guide.depth[k]);
    s.gx = f.gx[k] + w * (q.gx[k] - f.gx[k]);
    s.gy = f.gy[k] + w * (q.gy[k] - f.gy[k]);
    return s;
}

double effectiveSigma(const LayerContext& ctx, float zn) {
    if (!ctx.guide.hasDepth) return ctx.sigma;
    const double s = ctx.sigma * (1.0 + ctx.params.depthScale * double(zn));
    return ctx.coarserSigma > ctx.sigma ? std::min(s, ctx.coarserSigma) : ctx.sigma;
}

Stroke growStroke(const LayerContext& ctx, int x0, int y0, std::uint32_t index) {
    const LayerReference& ref = ctx.ref;
    const Guide& guide = ctx.guide;
    const PaintParams& p = ctx.params;
    const int W = ref.width, H = ref.height;
    const size_t seed = size_t(y0) * W + x0;

    Stroke s;
    s.layer = ctx.layer;
    s.index = index;
    s.objectId = guide.ids[seed];
    s.depth = guide.hasDepth ? guide.depth[seed] : 0.0f;
    s.radius = float(ctx.radius * (guide.hasDepth ? 1.0 + p.depthScale * s.depth : 1.0));
    s.opacity = float(p.opacity);
    float own[3];
    const ReferenceSample seedRef = referenceAt(ctx, seed);
    const float* strokeColor = seedRef.rgb;
    const double sigma = effectiveSigma(ctx, s.depth);
    if (p.clipIds && guide.hasIds && ctx.source && sigma > 0.25) {
        objectBlur(ctx, sigma, x0, y0, own);
        strokeColor = own;
    }
    const Rgb base{strokeColor[0] / 255.0f, strokeColor[1] / 255.0f, strokeColor[2] / 255.0f};
    s.color = jitterColor(base, p, std::uint64_t(ctx.layer), index);

    glm::vec2 pos(float(x0) + 0.5f, float(y0) + 0.5f);
    s.points.reserve(size_t(p.maxLength) + 1);
    s.points.push_back(pos);
    glm::vec2 last(0);
    const float step = s.radius;
    for (int i = 1; i <= p.maxLength; ++i) {
        const int xi = std::clamp(int(pos.x), 0, W - 1), yi = std::clamp(int(pos.y), 0, H - 1);
        const size_t k = size_t(yi) * W + xi;
        const ReferenceSample r = referenceAt(ctx, k);
        if (i > p.minLength && ctx.canvas) {
            float shown[3];
            ctx.canvas->color(k, shown);
            if (colorDistance(r.rgb, shown) < colorDistance(r.rgb, strokeColor)) break;
        }

        glm::vec2 grad(r.gx, r.gy);
        const float mag = glm::length(grad);
        if (guide.hasNormals && mag < p.normalThreshold && guide.normalTilt[k] > kVanishingTilt) {
            grad = guide.normalDir[k];  // Meier: the surface orients where colour is flat
        } else if (mag > kVanishingGradient) {
            grad /= mag;
        } else if (i == 1) {
            // A flat start has no preferred way: a seeded one, so flat regions are
            // painted with strokes too (Hertzmann would stop at a dab here).
            const double a =
                2 * 3.14159265358979 *
                strokeUniform(p.seed, std::uint64_t(ctx.layer), index, kStreamDirection);
            grad = glm::vec2(float(std::cos(a)), float(std::sin(a)));
        } else {
            grad = glm::vec2(last.y, -last.x);  // keep going straight
        }
        glm::vec2 d(-grad.y, grad.x);
        if (glm::dot(last, d) < 0) d = -d;
        d = float(p.curvature) * d + float(1 - p.curvature) * last;
        const float dl = glm::length(d);
        if (!(dl > 1e-6f)) break;
        d /= dl;
        const glm::vec2 next = pos + step * d;
        if (next.x < 0 || next.y < 0 || next.x >= float(W) || next.y >= float(H)) break;
        if (p.clipIds && guide.ids[size_t(int(next.y)) * W + int(next.x)] != s.objectId) break;
        pos = next;
        last = d;
        s.points.push_back(pos);
    }
    return s;
}

std::vector<Stroke> planLayer(const LayerContext& ctx) {
    const int W = ctx.ref.width, H = ctx.ref.height;
    const int grid = std::max(1, int(std::lround(ctx.params.gridFactor * ctx.radius)));
    const int nx = (W + grid - 1) / grid, ny = (H + grid - 1) / grid;

    // One list a row of cells, each in cell order: concatenated, cell index order.
    std::vector<std::vector<Stroke>> rows(static_cast<size_t>(ny));
    tbb::parallel_for(0, ny, [&](int cy) {
        for (int cx = 0; cx < nx; ++cx) {
            const int x0 = cx * grid, y0 = cy * grid;
            const int x1 = std::min(W, x0 + grid), y1 = std::min(H, y0 + grid);
            int sx = (x0 + x1 - 1) / 2, sy = (y0 + y1 - 1) / 2;
            if (ctx.canvas) {
                // Area error over the cell (D, the colour distance between canvas
                // and reference), and its worst pixel as the seed.
                double sum = 0;
                float worst = -1;
                for (int y = y0; y < y1; ++y)
                    for (int x = x0; x < x1; ++x) {
                        const size_t k = size_t(y) * W + x;
                        float r[3], shown[3];
                        referenceColor(ctx, k, r);
                        ctx.canvas->color(k, shown);
                        const float d = colorDistance(r, shown);
                        sum += d;
                        if (d > worst) {
                            worst = d;
                            sx = x;
                            sy = y;
                        }
                    }
                if (sum / double(grid * grid) <= ctx.params.threshold) continue;
            }
            const std::uint32_t index = std::uint32_t(cy * nx + cx);
            rows[size_t(cy)].push_back(growStroke(ctx, sx, sy, index));
        }
    });

    // The strokes in cell index order, where they lie.
    std::vector<Stroke*> strokes;
    size_t total = 0;
    for (const auto& r : rows) total += r.size();
    strokes.reserve(total);
    for (auto& r : rows)
        for (auto& s : r) strokes.push_back(&s);

    // Back to front: larger normalized depth first, jittered by the seed. Ties go
    // by cell index, which is the order of `strokes`: with k the position there
    // every key is distinct, so the sort has one answer at any thread count.
    std::vector<std::pair<double, std::uint32_t>> keys(strokes.size());
    tbb::parallel_for(size_t(0), strokes.size(), [&](size_t k) {
        const Stroke& s = *strokes[k];
        const double u =
            strokeUniform(ctx.params.seed, std::uint64_t(ctx.layer), s.index, kStreamOrder);
        const double key =
            ctx.guide.hasDepth ? double(s.depth) + ctx.params.orderJitter * (u - 0.5) : u;
        keys[k] = {key, std::uint32_t(k)};
    });
    tbb::parallel_sort(keys.begin(), keys.end(), [](const auto& a, const auto& b) {
        if (a.first != b.first) return a.first > b.first;
        return a.second < b.second;
    });
    std::vector<Stroke> ordered;
    ordered.reserve(strokes.size());
    for (const auto& k : keys) ordered.push_back(std::move(*strokes[k.second]));
    return ordered;
}

}  // namespace cz
