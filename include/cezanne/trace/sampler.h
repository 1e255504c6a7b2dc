// Stratified sample positions inside a pixel: correlated multi-jittered sampling
// (Kensler 2013), stratified in 2D and in each axis for any count, and a pure
// function of (pixel, sample, seed), so the image does not depend on threads; and
// the pixel filter, by filter importance sampling: each stratified position is
// moved to an offset drawn from the filter, every sample weighing the same.
#pragma once

#include "cezanne/common/math.h"
#include "cezanne/scene/scene.h"

#include <cstdint>
#include <vector>

namespace cz {

// Offset in [0, 1)^2 of sample `s` of `count` in pixel `pixel`; one sample is the
// pixel center (0.5, 0.5) exactly (docs/projection.md).
Vec2 samplePosition(uint32_t s, uint32_t count, uint32_t pixel, uint64_t seed);

// A separable reconstruction filter f(x) f(y) on [-radius, radius]^2 around the
// pixel's center, sampled by inverting its tabulated distribution per axis; the
// box is the identity (offsets stay in the pixel). Monotone in each axis, so the
// strata of samplePosition are kept, and u = 0.5 maps to the center exactly.
class PixelFilter {
public:
    PixelFilter() = default;  // the box
    PixelFilter(FilterType type, double radius);
    explicit PixelFilter(const RenderDesc& d) : PixelFilter(d.filter, d.filterRadius) {}

    // Where in pixel coordinates, from the pixel's corner, a sample of stratified
    // position u lands (may leave [0, 1)^2 for a filter wider than the box).
    Vec2 offset(const Vec2& u) const {
        if (type_ == FilterType::Box) return u;
        return Vec2(0.5 + axis(u.x), 0.5 + axis(u.y));
    }
    // Pixels beyond the pixel's own square that offsets reach (0 for the box).
    double margin() const { return type_ == FilterType::Box ? 0.0 : std::max(0.0, radius_ - 0.5); }
    double radius() const { return radius_; }
    FilterType type() const { return type_; }
    // The filter's one-dimensional shape at x (pixels from the center), unnormalized;
    // and the density of the offsets along an axis (the shape over its integral).
    double shape(double x) const;
    double density(double x) const { return shape(x) / integral_; }

private:
    double axis(double u) const;  // offset from the center along one axis
    FilterType type_ = FilterType::Box;
    double radius_ = 0.5;
    double integral_ = 1.0;      // of shape over [-radius, radius]
    std::vector<double> cdf_;    // of |x| on [0, radius], kTable + 1 entries
};

}  // namespace cz
