// The in-memory mip-map: building the pyramid and its anisotropic trilinear lookup.
#include "cezanne/texture/mipmap.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cz {
namespace {

// One output texel of a 1-D box resampling from n to m < n texels (m >= n / 3):
// the source texels it covers and their area weights (summing to 1).
struct Taps {
    int first = 0, count = 0;
    std::array<float, 4> weight{};
};

std::vector<Taps> boxTaps(int n, int m) {
    std::vector<Taps> taps(static_cast<size_t>(m));
    const double r = double(n) / double(m);
    for (int i = 0; i < m; ++i) {
        const double lo = i * r, hi = (i + 1) * r;
        Taps& t = taps[size_t(i)];
        t.first = int(std::floor(lo));
        const int last = std::min(n - 1, int(std::ceil(hi)) - 1);
        t.count = last - t.first + 1;
        for (int k = 0; k < t.count; ++k) {
            const double a = std::max(lo, double(t.first + k)), b = std::min(hi, double(t.first + k + 1));
            t.weight[size_t(k)] = float(std::max(0.0, b - a) / r);
        }
    }
    return taps;
}

}  // namespace

// s, t in texture units (t down), wrapped to [0, 1]; texel centres at (i + 0.5) / w.
// The four texels' weighted sum added to `sum` (four lanes: RGB and the pad).
inline __attribute__((always_inline)) MipMap::F4 MipMap::bilinear4(const Level& l, float s, float t, float weight,
                                                                  F4 sum) const {
    s -= std::floor(s);
    t -= std::floor(t);
    const float x = s * l.fw - 0.5f, y = t * l.fh - 0.5f;
    const float xf = std::floor(x), yf = std::floor(y);
    const float fx = x - xf, fy = y - yf;
    int x0 = int(xf), y0 = int(yf);
    if (x0 < 0) x0 += l.w;
    if (y0 < 0) y0 += l.h;
    const int x1 = x0 + 1 < l.w ? x0 + 1 : 0, y1 = y0 + 1 < l.h ? y0 + 1 : 0;
    const F4* row0 = &texels_[l.offset + size_t(y0) * size_t(l.w)];
    const F4* row1 = &texels_[l.offset + size_t(y1) * size_t(l.w)];
    const float w11 = weight * fx * fy, w10 = weight * fx - w11, w01 = weight * fy - w11;
    const float w00 = weight - w10 - w01 - w11;
    return sum + w00 * row0[x0] + w10 * row0[x1] + w01 * row1[x0] + w11 * row1[x1];
}

MipMap::MipMap(int width, int height, const std::vector<float>& rgb) {
    if (width < 1 || height < 1 || rgb.size() != size_t(width) * size_t(height) * 3)
        throw std::invalid_argument("MipMap: the image is not width x height RGB");
    size_t total = 0;
    for (int w = width, h = height;; w = std::max(1, w / 2), h = std::max(1, h / 2)) {
        levels_.push_back({w, h, float(w), float(h), total});
        total += size_t(w) * size_t(h);
        if (w == 1 && h == 1) break;
    }
    texels_.resize(total);
    for (size_t k = 0; k < size_t(width) * size_t(height); ++k)
        texels_[k] = F4{rgb[3 * k], rgb[3 * k + 1], rgb[3 * k + 2], 0.0f};
    std::vector<F4> across;  // a level resampled in x only
    for (size_t l = 1; l < levels_.size(); ++l) {
        const Level &a = levels_[l - 1], &b = levels_[l];
        const F4* src = &texels_[a.offset];
        F4* dst = &texels_[b.offset];
        const std::vector<Taps> tx = boxTaps(a.w, b.w), ty = boxTaps(a.h, b.h);
        across.assign(size_t(b.w) * size_t(a.h), F4{0, 0, 0, 0});
        for (int y = 0; y < a.h; ++y)
            for (int x = 0; x < b.w; ++x) {
                const Taps& t = tx[size_t(x)];
                F4& o = across[size_t(y) * size_t(b.w) + size_t(x)];
                for (int k = 0; k < t.count; ++k) o += t.weight[size_t(k)] * src[size_t(y) * size_t(a.w) + size_t(t.first + k)];
            }
        for (int y = 0; y < b.h; ++y) {
            const Taps& t = ty[size_t(y)];
            for (int x = 0; x < b.w; ++x) {
                F4 o{0, 0, 0, 0};
                for (int k = 0; k < t.count; ++k) o += t.weight[size_t(k)] * across[size_t(t.first + k) * size_t(b.w) + size_t(x)];
                dst[size_t(y) * size_t(b.w) + size_t(x)] = o;
            }
        }
    }
}

Vec3 MipMap::texel(int level, int x, int y) const {
    const Level& l = levels_[size_t(level)];
    const F4& t = texels_[l.offset + size_t(y) * size_t(l.w) + size_t(x)];
    return Vec3(t[0], t[1], t[2]);
}

Vec3 MipMap::bilinear(int level, float x, float y) const {
    const Level& l = levels_[size_t(level)];
    const F4 c = bilinear4(l, x / l.fw, y / l.fh, 1.0f, F4{0, 0, 0, 0});
    return Vec3(c[0], c[1], c[2]);
}

Vec3 MipMap::filtered(const Vec2& uv, const Vec2& duvdx, const Vec2& duvdy) const {
    // Texture units with t down the image, wrapped in double (UVs can be large).
    const double su = uv.x - std::floor(uv.x), tv = -uv.y - std::floor(-uv.y);
    if (!std::isfinite(su) || !std::isfinite(tv)) return Vec3(0.0);
    const float s = float(su), t = float(tv);
    const F4 zero{0, 0, 0, 0};
    const Level& top = levels_[0];
    // The footprint in texels of the finest level: the ellipse of the 2 x 2 map
    // [a b] from pixel steps to texel steps, through the eigenvalues of [a b][a b]^T.
    const double ax = duvdx.x * top.w, ay = -duvdx.y * top.h, bx = duvdy.x * top.w, by = -duvdy.y * top.h;
    const double A = ax * ax + bx * bx, B = ax * ay + bx * by, C = ay * ay + by * by;
    const double mean = 0.5 * (A + C), d = std::sqrt(0.25 * (A - C) * (A - C) + B * B);
    const double major = std::sqrt(mean + d);
    F4 c = zero;
    if (!(major < 1e30)) c = bilinear4(levels_.back(), s, t, 1.0f, zero);  // beyond any texture (or NaN): its mean
    else if (!(major > 1e-6)) c = bilinear4(top, s, t, 1.0f, zero);  // no footprint: a point sample, finest level
    if (!(major < 1e30 && major > 1e-6)) return Vec3(c[0], c[1], c[2]);
    const double minor = std::max(std::sqrt(std::max(mean - d, 0.0)), major / kMaxProbes);
    // Probes a minor axis apart cover the major axis; one where it is under 1.5
    // minor axes long.
    const int n = std::clamp(int(major / minor + 0.5), 1, kMaxProbes);
    // The probes' spacing along the major axis (an eigenvector of the larger
    // eigenvalue: whichever of the two forms is better conditioned), in texture units.
    float stepS = 0.0f, stepT = 0.0f;
    if (n > 1) {
        double ex = B, ey = mean + d - A;
        const double fx = mean + d - C, fy = B;
        if (fx * fx + fy * fy > ex * ex + ey * ey) ex = fx, ey = fy;
        const double len = std::sqrt(ex * ex + ey * ey);
        if (len > 0.0) {
            const double k = major / (len * n);
            stepS = float(ex * k / top.w), stepT = float(ey * k / top.h);
        }
    }
    // The level where the minor axis is one texel, and the next coarser one.
    const double lod = std::log2(minor);
    const int last = int(levels_.size()) - 1;
    int l0 = 0;
    float frac = 0.0f;
    if (lod >= double(last)) l0 = last;
    else if (lod > 0.0) l0 = int(lod), frac = float(lod - double(l0));
    const Level& L0 = levels_[size_t(l0)];
    const float w = 1.0f / float(n), w0 = w * (1.0f - frac), w1 = w * frac;
    for (int k = 0; k < n; ++k) {
        const float o = float(k) + 0.5f - 0.5f * float(n);
        const float ps = s + o * stepS, pt = t + o * stepT;
        c = bilinear4(L0, ps, pt, w0, c);
        if (frac > 0.0f) c = bilinear4(levels_[size_t(l0 + 1)], ps, pt, w1, c);
    }
    return Vec3(c[0], c[1], c[2]);
}

}  // namespace cz
