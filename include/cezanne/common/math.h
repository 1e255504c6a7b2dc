// Vector types shared by every stage: double precision for all projection math
// (docs/projection.md), floats only at the Embree and image boundaries.
#pragma once

#include <algorithm>
#include <glm/glm.hpp>

#include <array>
#include <cmath>
#include <limits>

namespace cz {

using Vec2 = glm::dvec2;
using Vec3 = glm::dvec3;
using Vec4 = glm::dvec4;
using Mat3 = glm::dmat3;
using Mat4 = glm::dmat4;
using Mat2 = glm::dmat2;

inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr double kPi = 3.14159265358979323846;

// Component-wise min and max with glm::min's rule ((b < a) ? b : a), written out:
// glm's own go through a function pointer that the compiler does not inline.
inline Vec3 minOf(const Vec3& a, const Vec3& b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
inline Vec3 maxOf(const Vec3& a, const Vec3& b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}

inline bool isFinite(double v) { return std::isfinite(v); }
inline bool isFinite(const Vec2& v) { return std::isfinite(v.x) && std::isfinite(v.y); }
inline bool isFinite(const Vec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Cubic Bernstein basis B0..B3 at t (docs/projection.md).
inline std::array<double, 4> bernstein3(double t) {
    const double s = 1.0 - t;
    return {s * s * s, 3.0 * t * s * s, 3.0 * t * t * s, t * t * t};
}

// Derivatives dB_i/dt of the cubic Bernstein basis.
inline std::array<double, 4> bernstein3Derivative(double t) {
    const double s = 1.0 - t;
    return {-3.0 * s * s, 3.0 * s * s - 6.0 * t * s, 6.0 * t * s - 3.0 * t * t, 3.0 * t * t};
}

}  // namespace cz
