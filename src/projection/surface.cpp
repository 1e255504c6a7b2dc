// Depth and gradient of each projection surface kind (docs/projection.md, "Projection surface").
#include "cezanne/projection/surface.h"

#include <algorithm>

namespace cz {
namespace {

// atan2(x, z): for z > 0 there is no quadrant to resolve, and atan is the cheaper.
double angle(double x, double z) { return z > 0.0 ? std::atan(x / z) : std::atan2(x, z); }

// Where s at depth z lies on a Bezier surface's patch: (p, q) before and after
// the clamp to [0, 1]^2 (beyond the field of view the edge values hold).
struct PatchPoint {
    double pRaw, qRaw, p, q;
};
PatchPoint patchPoint(const BezierSurface& bz, const Vec2& s, double z) {
    const double pRaw = (angle(s.x, z) + bz.halfA) / (2.0 * bz.halfA);
    const double qRaw = (bz.halfB - angle(s.y, z)) / (2.0 * bz.halfB);
    return {pRaw, qRaw, std::clamp(pRaw, 0.0, 1.0), std::clamp(qRaw, 0.0, 1.0)};
}

}  // namespace

namespace detail {

// Tensor-product cubic in (p, q); da/ds_x = z / (z^2 + s_x^2), db/ds_y likewise.
SurfaceSample sampleBezier(const BezierSurface& bz, const Vec2& s, double z) {
    const auto [pRaw, qRaw, p, q] = patchPoint(bz, s, z);
    const auto bp = bernstein3(p), bq = bernstein3(q);
    const auto dp = bernstein3Derivative(p), dq = bernstein3Derivative(q);
    double zs = 0.0, dzdp = 0.0, dzdq = 0.0;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) {
            const double d = bz.depths[j][i];
            zs += bp[i] * bq[j] * d;
            dzdp += dp[i] * bq[j] * d;
            dzdq += bp[i] * dq[j] * d;
        }
    // Beyond the field of view the clamp holds the edge values: no gradient.
    const double dpda = (pRaw > 0.0 && pRaw < 1.0) ? 1.0 / (2.0 * bz.halfA) : 0.0;
    const double dqdb = (qRaw > 0.0 && qRaw < 1.0) ? -1.0 / (2.0 * bz.halfB) : 0.0;
    const double dadsx = z / (z * z + s.x * s.x), dbdsy = z / (z * z + s.y * s.y);
    return {zs, {dzdp * dpda * dadsx, dzdq * dqdb * dbdsy}};
}

// zs alone: the same value as sampleBezier's.
double bezierDepthAt(const BezierSurface& bz, const Vec2& s, double z) {
    const PatchPoint pp = patchPoint(bz, s, z);
    const auto bp = bernstein3(pp.p), bq = bernstein3(pp.q);
    double zs = 0.0;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) zs += bp[i] * bq[j] * bz.depths[j][i];
    return zs;
}

}  // namespace detail

double surfaceDepth(const Surface& surface, double tanA, double tanB) {
    return sampleSurface(surface, Vec2(tanA, tanB), 1.0).zs;
}

std::string surfaceKind(const Surface& surface) {
    static const char* names[] = {"plane", "sphere", "cylinder", "bezier"};
    return names[surface.index()];
}

}  // namespace cz
