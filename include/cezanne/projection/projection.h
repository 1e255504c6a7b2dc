// One resolved projection (docs/projection.md): the depth curve n(z), the center curve
// C(z), the projection surface zs, and the skew point K with its pivot, together
// with the forward transform T and its inverse T_z^-1.
//
// Names follow docs/projection.md: p = (x, y, z) is an eye point, s its skewed (x, y), X a
// screen point, g = (z / zs)^n the size-with-distance factor.
//
// The inverse. Because g is a positive scalar, T(s) = X means
// s - C = (X - C) / g: s lies on the half-line from C through X. Writing
// s = C + rho e with e = (X - C) / |X - C| turns the 2D problem into one equation
// in u = log rho,
//     H(u) = u + log g(C + e^u e) - log |X - C| = 0,
// whose derivative is H'(u) = 1 - n rho (grad zs . e) / zs = det J / g^2 (det J
// of docs/projection.md). H -> -inf as rho -> 0 (at C, det J = g^2 > 0), so the principal
// sheet (det J > 0 on the whole segment from C to s) is exactly the first root
// of H along the half-line, found where H is still increasing. The iteration is
// the documented damped Newton continued from C, reduced to the one direction in
// which the solution can lie; it works in logs, so |n| = 12 cannot overflow.
#pragma once

#include "cezanne/common/math.h"
#include "cezanne/projection/surface.h"

#include <array>
#include <optional>
#include <string>

namespace cz {

// Outcome of T_z^-1 at one depth.
enum class InverseStatus {
    Ok,          // s found on the principal sheet
    NoPreimage,  // nothing at this depth lands on X (e.g. outside a sphere's disk)
    Fold,        // the principal sheet folds (det J = 0) before it reaches X
};

struct Inverse {
    InverseStatus status = InverseStatus::NoPreimage;
    Vec2 s{0.0, 0.0};   // skewed point
    Vec3 p{0.0, 0.0, 0.0};  // eye point (un-skewed)
    bool ok() const { return status == InverseStatus::Ok; }
};

struct Projection {
    std::string name;
    std::array<double, 4> n{-1.0, -1.0, -1.0, -1.0};  // n_0 (near) .. n_3 (far)
    std::array<Vec2, 4> C{};                          // C_0 .. C_3, screen units
    Surface surface = PlaneSurface{1.0};
    Vec3 K{0.0, 0.0, 1.0};   // skew point, Kz > 0
    double skewPivot = 0.0;  // z_k
    double zNear = 0.0;      // depth range that parameterizes n and C (docs/projection.md)
    double zFar = 1.0;

    // t(z) = clamp((z - z_near) / (z_far - z_near), 0, 1); 0 for an empty range.
    double depthParameter(double z) const;
    double nAt(double z) const;
    Vec2 centerAt(double z) const;

    // s = (x - kx (z - zk), y - ky (z - zk)) and back.
    // Inline, and with no division where K is on the z axis (no skew): every
    // ray's ends and every residual go through them.
    Vec2 skew(const Vec3& p) const {
        if (K.x == 0.0 && K.y == 0.0) return {p.x, p.y};
        const double dz = p.z - skewPivot;
        return {p.x - K.x / K.z * dz, p.y - K.y / K.z * dz};
    }
    Vec3 unskew(const Vec2& s, double z) const {
        if (K.x == 0.0 && K.y == 0.0) return {s.x, s.y, z};
        const double dz = z - skewPivot;
        return {s.x + K.x / K.z * dz, s.y + K.y / K.z * dz, z};
    }

    // log g = n (log z - log zs), clamped to +-700 so that g stays finite; and g
    // itself within the same clamp (n = +-1 as a plain ratio, 1 where n = 0).
    double logG(const Vec2& s, double z) const;
    double g(const Vec2& s, double z) const;

    // The screen point of T(p) (docs/projection.md); z is kept by the caller. Never NaN for
    // z > 0; may be +-inf where g overflows a double.
    Vec2 forward(const Vec3& p) const;

    // J = dT/ds = g (I - (n / zs) (s - C) grad(zs)^T) at depth z.
    Mat2 jacobian(const Vec2& s, double z) const;
    // det J / g^2 = 1 - (n / zs) grad(zs) . (s - C): its sign is det J's, without
    // the overflow of g^2. <= 0 means the map folds here.
    double foldFactor(const Vec2& s, double z) const;
    double detJ(const Vec2& s, double z) const;

    // T_z^-1(X): the eye point at depth z that lands on X, on the principal sheet.
    Inverse inverse(const Vec2& X, double z) const;

    // On a plane surface g depends on z alone, so T and T_z^-1 at one depth are a
    // scaling about C(z) shared by every ray: the terms once, then any number of
    // points (planTile's bundles). g = 1 where n = 0.
    // Both give the same bits as inverse() and forward() at that depth.
    struct PlaneTerms {
        Vec2 c;
        double g;
        bool identity;  // n = 0 there: s = X
    };
    PlaneTerms planeTerms(double z) const;  // requires a PlaneSurface
    Vec2 planeSkewed(const PlaneTerms& t, const Vec2& X) const {  // s of T_z^-1(X)
        return t.identity ? X : t.c + (X - t.c) / t.g;
    }
    Vec3 planeInverse(const PlaneTerms& t, const Vec2& X, double z) const {
        return unskew(planeSkewed(t, X), z);
    }
    Vec2 planeForward(const PlaneTerms& t, const Vec3& p) const {
        const Vec2 s = skew(p);
        return t.identity ? s : t.c + t.g * (s - t.c);
    }

    // T_z^-1(X) by Newton along the half-line from C, started at the skewed point
    // `guess` (the inverse of a nearby X): Ok only where it converges within a few
    // steps to a root close to the guess with H' well above 0 all the way, so that
    // it is the root continuous with the guess's; otherwise NoPreimage, and the
    // caller falls back to inverse(). For rays whose neighbours are already solved.
    Inverse inverseNear(const Vec2& X, double z, const Vec2& guess) const;

    // Where X's curve ends at a fold between depths zGood, where its inverse is
    // the skewed point sGood, and zBad, where the principal sheet folds before X:
    // the depth at which the branch's top (H' = 0 on the half-line from C through
    // X) rises to H = 0. Newton on (H, H') in (log rho, z) from sGood at zGood,
    // with difference quotients for the second derivatives; NaN where it does not
    // settle strictly between the two depths (the caller bisects instead). A
    // guess: the caller checks it with inverse() on either side.
    double foldDepth(const Vec2& X, double zGood, const Vec2& sGood, double zBad) const;

    // Cheaper still, where the guess is close: the point s at depth z on the
    // half-line from C through X nearest `guess`, with `miss` = T(s) - X, a
    // screen vector along the half-line, from one surface sample and no solve.
    // NoPreimage where that point is not beyond C or H' <= 0.25 there (as
    // inverseNear refuses). The caller accepts it for a miss within its budget.
    struct NearPoint {
        Inverse inv;
        Vec2 miss{0.0};
    };
    NearPoint pointNear(const Vec2& X, double z, const Vec2& guess) const;

    // The terms of one depth z, once for every ray there.
    struct DepthTerms {
        double z, logZ, n;
        Vec2 c;
    };
    DepthTerms depthTerms(double z) const;
    // pointNear with the depth's terms.
    NearPoint pointNear(const DepthTerms& t, const Vec2& X, const Vec2& guess) const;
    // T(p) for an eye point at the terms' depth (p.z = t.z): the same bits as
    // forward(p), with n(z), C(z) and log z once for every point there.
    Vec2 forwardAt(const DepthTerms& t, const Vec3& p) const;
    // jacobian(s, t.z) with the depth's terms.
    Mat2 jacobianAt(const DepthTerms& t, const Vec2& s) const;
    // The same at s, a point of X's curve at the terms' depth (T(s) = X to
    // within a guess's budget): g read off the half-line from C, |X - C| /
    // |s - C|, rather than from the surface depth (no exp or log). Where X is
    // within 1e-3 of C, where that ratio says little, jacobianAt.
    Mat2 jacobianOnCurve(const DepthTerms& t, const Vec2& X, const Vec2& s) const;
    // The same at depth z without the depth's terms (no log z).
    Mat2 jacobianOnCurve(const Vec2& X, const Vec2& s, double z) const;

    // Guesses for T_z^-1(X) from the surface depth zs that a neighbouring point
    // saw. T_z^-1(X) lies on the half-line from C(z) through X at the distance
    // rho with rho g = |X - C|, g = (z / zs)^n(z) (docs/projection.md): exact where zs is
    // known (a plane), close where the surface changes little between the
    // points. log zs at the eye point p = T_z^-1(X); NaN where n(z) = 0 or X = C(z):
    double logSurfaceDepth(const DepthTerms& t, const Vec2& X, const Vec3& p) const;
    // The skewed point that log zs = logZs puts on the half-line; not finite where
    // there is no such point (n = 0, X = C, or g overflows).
    Vec2 guessFromSurfaceDepth(const DepthTerms& t, const Vec2& X, double logZs) const;
    // The point s that log zs = logZs puts on the half-line (the guess above),
    // measured as pointNear measures its point but in logs: T(s) = C + e^h (X - C)
    // with h = n (logZs - log zs(s)), so it lands (e^h - 1) |X - C| from X, found
    // with one exp (for s) and one log (zs at s), and no exp for g. `slope` is
    // H' at s. Not ok where pointNear refuses (s not beyond C, H' <= 0.25 there)
    // or where g's exponent passes its clamp; n = 0 or X = C: the closed forms
    // (h = 0).
    struct SurfacePoint {
        Inverse inv;
        double h = 0.0, slope = 0.0;
    };
    SurfacePoint pointFromSurfaceDepth(const DepthTerms& t, const Vec2& X, double logZs) const;
    // How far in u = log rho inverseNear lets Newton go from its start.
    static constexpr double kNearReach = 0.02;
    // Newton's next guess from such a point: the log zs that puts s where H's
    // tangent reaches 0 (H = h, H' = slope in u = log rho, and u moves by n times
    // log zs).
    static double nextSurfaceDepth(const DepthTerms& t, double logZs, const SurfacePoint& sp) {
        return logZs - sp.h / (t.n * sp.slope);
    }

    // Where a straight warped ray (raysAreStraight()) whose point at depth z0 is
    // `at0` passes depth z: s(z) = C + (s(z0) - C) (z / z0)^-n, n being 0 or -1.
    // One inverse then serves a whole chord.
    Inverse alongStraightRay(const Inverse& at0, double z0, double z) const {
        return alongStraightRayScaled(at0, straightScale(z0, z), z);
    }
    // The same with the factor (z / z0)^-n of depths z0 and z once for every ray.
    double straightScale(double z0, double z) const { return n[0] == 0.0 ? 1.0 : z / z0; }
    Inverse alongStraightRayScaled(const Inverse& at0, double scale, double z) const {
        if (!at0.ok()) return at0;
        const Vec2 c = C[0];  // constant on straight rays
        const Vec2 s = c + (at0.s - c) * scale;
        return {InverseStatus::Ok, s, unskew(s, z)};
    }

    // Whether eye point p lies on the principal sheet (docs/projection.md): the principal
    // inverse of its own image gives it back. Points off it are clipped, by the
    // rasterizer as by the tracer.
    bool onPrincipalSheet(const Vec3& p) const;

    // Unit tangent (with dz > 0) of the warped ray through eye point p: the
    // direction in which the ray arrives there, for shading.
    Vec3 rayTangent(const Vec3& p) const;

    // Whether n(z), C(z) are constant, and the warped rays are straight lines
    // (docs/projection.md): n = 0 on any surface; n = -1 with C = 0 on any surface; a plane
    // with n = -1 and constant C. Skew keeps straight rays straight.
    // Whether T_z^-1 takes no search from a start at any depth: a plane; n = 0; a
    // sphere with C = 0 or a cylinder with C_x = 0 throughout (the radial problem
    // below). Then a guess from a neighbouring solution does not help.
    bool inverseClosed() const;
    // Whether each coordinate of every warped ray's curve s(z) is monotone in z,
    // so that the box of a slab's two ends holds the curve between them: the
    // radial problem below with n and C constant and n < -1 (the folding n).
    // There w rises with z, so does t = r / z on the principal branch up to the
    // fold, and with it r = z t (the sphere's s = r X / |X|, the cylinder's s_x)
    // and 1 / g = (z sqrt(1 + t^2) / R)^-n (the cylinder's s_y - C_y = (X_y - C_y) / g).
    bool curvesMonotone() const;

    bool nConstant() const;
    bool centerConstant() const;
    bool raysAreStraight() const;

private:
    // Where the problem is radial: a sphere with C = 0 (g depends on |s| alone, s
    // along X), a cylinder with C_x = 0 (g depends on s_x alone). Then T_z^-1 is
    // one equation in t = r / z, r = |s| or |s_x|: t (1 + t^2)^(n/2) = w, w =
    // |X| or |X_x| times R^n z^-(1 + n), solved in closed form or by a Newton that
    // cannot pass the fold (projection.cpp); log w by radialLogW.
    bool radialAt(const Vec2& c) const;
    double radialLogW(const Vec2& X, double nz, double z) const;
    Inverse radialInverse(const Vec2& X, const Vec2& c, double nz, double z) const;
    Inverse solveAlongHalfLine(const Vec2& X, const Vec2& C, double n, double z) const;
    Inverse finish(const Vec2& s, double z) const;
    // pointNear's point at distance rho from C along the unit e, |X - C| = dist.
    NearPoint pointOnHalfLine(const DepthTerms& t, const Vec2& e, double dist, double rho) const;
};

}  // namespace cz
