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

// The tensor-product cubic at (p, q) in [0, 1]^2.
double patchDepth(const BezierSurface& bz, double p, double q) {
    const auto bp = bernstein3(p), bq = bernstein3(q);
    double zs = 0.0;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) zs += bp[i] * bq[j] * bz.depths[j][i];
    return zs;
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
    return patchDepth(bz, pp.p, pp.q);
}

}  // namespace detail

BezierNear::BezierNear(const BezierSurface& bz, const Vec2& dir0) : bz_(bz), dir0_(dir0), least_(kInf) {
    // atan(u0 + d) = atan u0 + sum_k t_k d^k, t_k = (-1)^k Im(w^k) / k, w = 1 / (u0 + i).
    auto taylor = [](double u0, double scale, double shift) {
        Poly c{};
        c[0] = (std::atan(u0) + shift) * scale;
        const double r = 1.0 / (1.0 + u0 * u0);
        const double wr = u0 * r, wi = -r;  // w
        double pr = 1.0, pi = 0.0;          // w^k
        for (size_t k = 1; k < c.size(); ++k) {
            const double nr = pr * wr - pi * wi, ni = pr * wi + pi * wr;
            pr = nr, pi = ni;
            c[k] = ((k % 2) ? -1.0 : 1.0) * pi / double(k) * scale;
        }
        return c;
    };
    // p = (a + A) / 2A, q = (B - b) / 2B.
    cp_ = taylor(dir0.x, 0.5 / bz.halfA, bz.halfA);
    cq_ = taylor(dir0.y, -0.5 / bz.halfB, -bz.halfB);
    double dp = 0.0, dq = 0.0;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) {
            least_ = std::min(least_, bz.depths[j][i]);
            if (i < 3) dp = std::max(dp, std::abs(bz.depths[j][i + 1] - bz.depths[j][i]));
            if (j < 3) dq = std::max(dq, std::abs(bz.depths[j + 1][i] - bz.depths[j][i]));
        }
    // d zs / d p is 3 times a convex combination of the row differences; p = (a + A) / 2A.
    slopes_ = Vec2(3.0 * dp / (2.0 * bz.halfA), 3.0 * dq / (2.0 * bz.halfB));
}

double surfaceDepth(const Surface& surface, double tanA, double tanB) {
    return sampleSurface(surface, Vec2(tanA, tanB), 1.0).zs;
}

std::string surfaceKind(const Surface& surface) {
    static const char* names[] = {"plane", "sphere", "cylinder", "bezier"};
    return names[surface.index()];
}

}  // namespace cz
