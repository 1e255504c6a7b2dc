// The projection surface zs(a, b) of docs/projection.md: the four kinds as a closed set
// (std::variant), each giving the surface depth and its gradient with respect to
// the skewed point s at eye depth z.
//
// Directions are handled through u = tan a = s_x / z and v = tan b = s_y / z, so
// the plane, sphere and cylinder never call atan; only the Bezier patch, whose
// control points are evenly spaced in (a, b), needs the angles.
#pragma once

#include "cezanne/common/math.h"

#include <array>
#include <cmath>
#include <string>
#include <variant>

namespace cz {

// zs and d zs / d s (at fixed z).
struct SurfaceSample {
    double zs = 1.0;
    Vec2 grad{0.0, 0.0};
};

// `plane`: zs = d.
struct PlaneSurface {
    double distance = 1.0;  // d > 0
};

// `sphere` centered on the eye: zs = R / sqrt(1 + tan^2 a + tan^2 b).
struct SphereSurface {
    double radius = 1.0;  // R > 0
};

// `cylinder` with the eye's y axis as its axis: zs = R / sqrt(1 + tan^2 a).
struct CylinderSurface {
    double radius = 1.0;  // R > 0
};

// `bezier`: zs = sum_i sum_j B_i(p) B_j(q) d[j][i], p = clamp((a + A) / 2A),
// q = clamp((B - b) / 2B): depths[0] is the top row, depths[j][0] the left column.
struct BezierSurface {
    std::array<std::array<double, 4>, 4> depths{};  // all > 0
    double halfA = 0.5;  // A, horizontal half angle (radians)
    double halfB = 0.5;  // B, vertical half angle (radians)
};

using Surface = std::variant<PlaneSurface, SphereSurface, CylinderSurface, BezierSurface>;

namespace detail {  // the Bezier patch, out of line (surface.cpp)
SurfaceSample sampleBezier(const BezierSurface& bz, const Vec2& s, double z);
double bezierDepthAt(const BezierSurface& bz, const Vec2& s, double z);
}  // namespace detail

// zs(a, b) and its gradient with respect to s = (s_x, s_y) at depth z > 0.
// Inline for the closed forms: every inverse and forward step samples it.
inline SurfaceSample sampleSurface(const Surface& surface, const Vec2& s, double z) {
    if (const auto* p = std::get_if<PlaneSurface>(&surface)) return {p->distance, {0.0, 0.0}};
    // zs = R z / sqrt(z^2 + |s|^2); d zs/d s = -zs s / (z^2 + |s|^2).
    if (const auto* sp = std::get_if<SphereSurface>(&surface)) {
        const double q = z * z + s.x * s.x + s.y * s.y;
        const double zs = sp->radius * z / std::sqrt(q);
        return {zs, -zs * s / q};
    }
    // zs = R z / sqrt(z^2 + s_x^2).
    if (const auto* c = std::get_if<CylinderSurface>(&surface)) {
        const double q = z * z + s.x * s.x;
        const double zs = c->radius * z / std::sqrt(q);
        return {zs, {-zs * s.x / q, 0.0}};
    }
    return detail::sampleBezier(std::get<BezierSurface>(surface), s, z);
}
// zs alone, the same value: for T, which needs no gradient (inlined, the closed
// forms' gradients are never computed; the Bezier patch skips its derivatives).
inline double surfaceDepthAt(const Surface& surface, const Vec2& s, double z) {
    if (const auto* bz = std::get_if<BezierSurface>(&surface)) return detail::bezierDepthAt(*bz, s, z);
    return sampleSurface(surface, s, z).zs;
}

// zs in the direction (a, b) given as (tan a, tan b).
double surfaceDepth(const Surface& surface, double tanA, double tanB);

std::string surfaceKind(const Surface& surface);

}  // namespace cz
