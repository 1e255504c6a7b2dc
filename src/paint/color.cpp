// The sRGB transfer and Hertzmann's colour jitter.
#include "cezanne/paint/color.h"

#include <algorithm>
#include <cmath>

#include "cezanne/paint/hash.h"
#include "cezanne/paint/params.h"

namespace cz {

float srgbEncode(float v) {
    if (!(v > 0)) return 0;  // also NaN
    if (v >= 1) return 1;
    return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1 / 2.4f) - 0.055f;
}

float srgbDecode(float v) {
    if (!(v > 0)) return 0;
    if (v >= 1) return 1;
    return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

namespace {

// Streams of the stroke hash, one per jittered component (0 and 1 are taken by
// the drawing order and the first direction).
enum : std::uint64_t { kStreamH = 10, kStreamS, kStreamV, kStreamR, kStreamG, kStreamB };

void rgbToHsv(const Rgb& c, float& h, float& s, float& v) {
    const float mx = std::max({c[0], c[1], c[2]}), mn = std::min({c[0], c[1], c[2]});
    const float d = mx - mn;
    v = mx;
    s = mx > 0 ? d / mx : 0;
    if (d <= 0) {
        h = 0;
    } else if (mx == c[0]) {
        h = (c[1] - c[2]) / d / 6;
    } else if (mx == c[1]) {
        h = ((c[2] - c[0]) / d + 2) / 6;
    } else {
        h = ((c[0] - c[1]) / d + 4) / 6;
    }
    h -= std::floor(h);
}

Rgb hsvToRgb(float h, float s, float v) {
    const float h6 = (h - std::floor(h)) * 6;
    const int sector = std::min(5, int(h6));
    const float f = h6 - float(sector);
    const float p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
    switch (sector) {
        case 0:
            return {v, t, p};
        case 1:
            return {q, v, p};
        case 2:
            return {p, v, t};
        case 3:
            return {p, q, v};
        case 4:
            return {t, p, v};
        default:
            return {v, p, q};
    }
}

float clamp01(float v) { return std::clamp(v, 0.0f, 1.0f); }

}  // namespace

Rgb jitterColor(const Rgb& rgb, const PaintParams& p, std::uint64_t layer, std::uint64_t stroke) {
    auto jit = [&](double amount, std::uint64_t stream) {
        return float(amount * (strokeUniform(p.seed, layer, stroke, stream) - 0.5));
    };
    Rgb c = rgb;
    if (p.jitterH > 0 || p.jitterS > 0 || p.jitterV > 0) {
        float h, s, v;
        rgbToHsv(c, h, s, v);
        h += jit(p.jitterH, kStreamH);
        s = clamp01(s + jit(p.jitterS, kStreamS));
        v = clamp01(v + jit(p.jitterV, kStreamV));
        c = hsvToRgb(h, s, v);
    }
    c[0] = clamp01(c[0] + jit(p.jitterR, kStreamR));
    c[1] = clamp01(c[1] + jit(p.jitterG, kStreamG));
    c[2] = clamp01(c[2] + jit(p.jitterB, kStreamB));
    return c;
}

}  // namespace cz
