// Kensler's correlated multi-jittered patterns with hash-based permutations, and the
// pixel filters' tabulated inverse distributions.
#include "cezanne/trace/sampler.h"

#include <algorithm>
#include <cmath>

namespace cz {
namespace {

uint32_t permute(uint32_t i, uint32_t l, uint32_t p) {
    uint32_t w = l - 1;
    w |= w >> 1, w |= w >> 2, w |= w >> 4, w |= w >> 8, w |= w >> 16;
    do {
        i ^= p; i *= 0xe170893d; i ^= p >> 16; i ^= (i & w) >> 4; i ^= p >> 8; i *= 0x0929eb3f;
        i ^= p >> 23; i ^= (i & w) >> 1; i *= 1 | p >> 27; i *= 0x6935fa69; i ^= (i & w) >> 11;
        i *= 0x74dcb303; i ^= (i & w) >> 2; i *= 0x9e501cc3; i ^= (i & w) >> 2; i *= 0xc860a3df;
        i &= w; i ^= i >> 5;
    } while (i >= l);
    return (i + p) % l;
}

float randfloat(uint32_t i, uint32_t p) {
    i ^= p; i ^= i >> 17; i ^= i >> 10; i *= 0xb36534e5; i ^= i >> 12; i ^= i >> 21;
    i *= 0x93fc4795; i ^= 0xdf6e307f; i ^= i >> 17; i *= 1 | p >> 18;
    return float(i) * (1.0f / 4294967808.0f);
}

}  // namespace

Vec2 samplePosition(uint32_t s, uint32_t count, uint32_t pixel, uint64_t seed) {
    if (count <= 1) return {0.5, 0.5};
    const uint32_t p = uint32_t(pixel * 0x9e3779b9u) ^ uint32_t(seed) ^ uint32_t(seed >> 32) * 0x85ebca6bu;
    const uint32_t m = uint32_t(std::sqrt(double(count)));
    const uint32_t n = (count + m - 1) / m;
    s = permute(s, count, p * 0x51633e2d);
    const uint32_t sx = permute(s % m, m, p * 0x68bc21eb);
    const uint32_t sy = permute(s / m, n, p * 0x02e5be93);
    const float jx = randfloat(s, p * 0x967a889b);
    const float jy = randfloat(s, p * 0x368cc8b7);
    return {(sx + (sy + jx) / n) / m, (s + jy) / count};
}

namespace {
constexpr size_t kTable = 1024;  // intervals of a filter's tabulated distribution over [0, radius]
}

double PixelFilter::shape(double x) const {
    const double a = std::abs(x);
    if (a > radius_) return 0.0;
    switch (type_) {
    case FilterType::Box:
        return 1.0;
    case FilterType::Gaussian: {  // sigma = radius / 3, less its value at the radius
        const double s = radius_ / 3.0;
        return std::max(0.0, std::exp(-a * a / (2.0 * s * s)) - std::exp(-radius_ * radius_ / (2.0 * s * s)));
    }
    case FilterType::BlackmanHarris: {  // four terms, over the window [-radius, radius]
        const double t = (x + radius_) / (2.0 * radius_);
        return std::max(0.0, 0.35875 - 0.48829 * std::cos(2.0 * kPi * t) + 0.14128 * std::cos(4.0 * kPi * t) -
                                 0.01168 * std::cos(6.0 * kPi * t));
    }
    }
    return 0.0;
}

PixelFilter::PixelFilter(FilterType type, double radius) : type_(type), radius_(radius) {
    if (type_ == FilterType::Box) {
        radius_ = 0.5;
        return;
    }
    // |x| on [0, radius]: the shape integrated interval by interval (Simpson), so
    // the inverse below is exact for a piecewise-linear CDF through these nodes.
    cdf_.assign(kTable + 1, 0.0);
    const double h = radius_ / double(kTable);
    for (size_t k = 0; k < kTable; ++k) {
        const double a = double(k) * h;
        cdf_[k + 1] = cdf_[k] + h / 6.0 * (shape(a) + 4.0 * shape(a + 0.5 * h) + shape(a + h));
    }
    integral_ = 2.0 * cdf_[kTable];
    for (double& c : cdf_) c /= cdf_[kTable];
}

double PixelFilter::axis(double u) const {
    // u < 0.5 goes to the left half, u > 0.5 to the right, each through the
    // distribution of |x|; monotone in u, and 0.5 is the center exactly.
    const double v = std::abs(2.0 * u - 1.0);
    const auto it = std::upper_bound(cdf_.begin(), cdf_.end(), v);
    const size_t k = std::min(kTable - 1, size_t(std::max<std::ptrdiff_t>(1, it - cdf_.begin()) - 1));
    const double width = cdf_[k + 1] - cdf_[k];
    const double f = width > 0.0 ? std::clamp((v - cdf_[k]) / width, 0.0, 1.0) : 0.0;
    const double a = (double(k) + f) * (radius_ / double(kTable));
    return u < 0.5 ? -a : a;
}

}  // namespace cz
