// Depth and gradient of each projection surface kind (SPEC 2, "Projection surface").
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

struct Sampler {
    Vec2 s;
    double z;

    SurfaceSample operator()(const PlaneSurface& p) const { return {p.distance, {0.0, 0.0}}; }

    // zs = R z / sqrt(z^2 + |s|^2); d zs/d s = -zs s / (z^2 + |s|^2).
    SurfaceSample operator()(const SphereSurface& sp) const {
        const double q = z * z + s.x * s.x + s.y * s.y;
        const double zs = sp.radius * z / std::sqrt(q);
        return {zs, -zs * s / q};
    }

    // zs = R z / sqrt(z^2 + s_x^2).
    SurfaceSample operator()(const CylinderSurface& c) const {
        const double q = z * z + s.x * s.x;
        const double zs = c.radius * z / std::sqrt(q);
        return {zs, {-zs * s.x / q, 0.0}};
    }

    // Tensor-product cubic in (p, q); da/ds_x = z / (z^2 + s_x^2), db/ds_y likewise.
    SurfaceSample operator()(const BezierSurface& bz) const {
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
};

// zs alone (T itself needs no gradient): the same value as Sampler's.
struct DepthSampler {
    Vec2 s;
    double z;
    double operator()(const PlaneSurface& p) const { return p.distance; }
    double operator()(const SphereSurface& sp) const {
        return sp.radius * z / std::sqrt(z * z + s.x * s.x + s.y * s.y);
    }
    double operator()(const CylinderSurface& c) const { return c.radius * z / std::sqrt(z * z + s.x * s.x); }
    double operator()(const BezierSurface& bz) const {
        const PatchPoint pp = patchPoint(bz, s, z);
        const auto bp = bernstein3(pp.p), bq = bernstein3(pp.q);
        double zs = 0.0;
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) zs += bp[i] * bq[j] * bz.depths[j][i];
        return zs;
    }
};

}  // namespace

double surfaceDepthAt(const Surface& surface, const Vec2& s, double z) {
    return std::visit(DepthSampler{s, z}, surface);
}

SurfaceSample sampleSurface(const Surface& surface, const Vec2& s, double z) {
    return std::visit(Sampler{s, z}, surface);
}

double surfaceDepth(const Surface& surface, double tanA, double tanB) {
    return sampleSurface(surface, Vec2(tanA, tanB), 1.0).zs;
}

std::string surfaceKind(const Surface& surface) {
    static const char* names[] = {"plane", "sphere", "cylinder", "bezier"};
    return names[surface.index()];
}

}  // namespace cz
