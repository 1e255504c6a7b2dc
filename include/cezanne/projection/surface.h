// The projection surface zs(a, b) of docs/projection.md: the four kinds as a closed set
// (std::variant), each giving the surface depth and its gradient with respect to
// the skewed point s at eye depth z.
//
// Directions are handled through u = tan a = s_x / z and v = tan b = s_y / z, so
// the plane, sphere and cylinder never call atan; only the Bezier patch, whose
// control points are evenly spaced in (a, b), needs the angles.
#pragma once

#include "cezanne/common/math.h"

#include <algorithm>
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

// The Bezier patch near one direction dir0 = (tan a0, tan b0), for the many
// directions a tile's straight rays look along: zs with no atan a direction.
// Each patch coordinate is atan's Taylor polynomial about dir0 to degree 7 (the
// k-th coefficient is (-1)^k Im((u0 + i)^-k) / k, and the remainder is at most
// |u - u0|^8 / 8), so each zs comes with a bound on how far it can be from the
// patch's own value (surfaceDepthAt's, to rounding): the angles' error times
// the patch's slopes.
class BezierNear {
public:
    BezierNear(const BezierSurface& bz, const Vec2& dir0);
    struct Depth {
        double zs;   // the patch's depth in direction dir
        double err;  // |zs - the patch's value| <= err; negative: dir too far from dir0, zs not computed
    };
    // Inline, for the many rays of a tile.
    Depth at(const Vec2& dir) const {
        const double du = dir.x - dir0_.x, dv = dir.y - dir0_.y;
        // Within 1/8 of dir0 the remainder is under 7.5e-9 rad (2e-16 at 1/64).
        if (!(std::abs(du) <= 0.125 && std::abs(dv) <= 0.125)) return {0.0, -1.0};
        // The patch coordinates (patchPoint's, surface.cpp); the clamp moves no
        // point farther from another.
        const double p = std::clamp(poly(cp_, du), 0.0, 1.0), q = std::clamp(poly(cq_, dv), 0.0, 1.0);
        // The tensor-product cubic, row by row (four independent sums).
        const auto bp = bernstein3(p), bq = bernstein3(q);
        double zs = 0.0;
        for (size_t j = 0; j < 4; ++j) {
            const auto& d = bz_.depths[j];
            zs += bq[j] * ((bp[0] * d[0] + bp[1] * d[1]) + (bp[2] * d[2] + bp[3] * d[3]));
        }
        // The remainders in each angle, and rounding: a few ulps of the angles
        // and of a sum of positive terms.
        auto rest = [](double d) {
            const double d2 = d * d, d4 = d2 * d2;
            return 0.125 * d4 * d4 + 1e-14;
        };
        return {zs, slopes_.x * rest(du) + slopes_.y * rest(dv) + 1e-15 * zs};
    }
    // Bounds of |d zs / d a| and |d zs / d b| over the whole patch (a, b: the
    // direction's angles), from the control net: a Bezier patch's derivative is
    // a Bezier patch of its control points' differences.
    const Vec2& slopes() const { return slopes_; }
    // The least depth on the patch (its control points' least: a Bezier patch
    // lies in their convex hull).
    double least() const { return least_; }

private:
    using Poly = std::array<double, 8>;
    // c0 + c1 d + ... + c7 d^7 by Estrin's scheme (a short chain of operations).
    static double poly(const Poly& c, double d) {
        const double d2 = d * d, d4 = d2 * d2;
        return ((c[0] + c[1] * d) + d2 * (c[2] + c[3] * d)) + d4 * ((c[4] + c[5] * d) + d2 * (c[6] + c[7] * d));
    }
    const BezierSurface& bz_;
    Vec2 dir0_, slopes_;
    double least_;
    Poly cp_, cq_;  // p and q as polynomials in u - u0 and v - v0
};

// zs in the direction (a, b) given as (tan a, tan b).
double surfaceDepth(const Surface& surface, double tanA, double tanB);

std::string surfaceKind(const Surface& surface);

}  // namespace cz
