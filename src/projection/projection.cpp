// The forward transform T, its Jacobian, and the inverse T_z^-1 on the principal
// sheet (docs/projection.md; the method is explained in projection.h).
#include "cezanne/projection/projection.h"

#include <algorithm>

namespace cz {
namespace {

constexpr double kLogGMax = 700.0;  // exp(700) ~ 1e304: finite

// log z where g = (z / zs)^n needs it: not for n = 0 or +-1.
inline double logZFor(double nz, double z) {
    return nz == 0.0 || nz == 1.0 || nz == -1.0 || nz == 2.0 || nz == -2.0 ? 0.0 : std::log(z);
}

// g = (z / zs)^n, as exp of the clamped log g (logZ = logZFor(nz, z)); n = +-1
// as a plain ratio (the common case, and exact), n = +-2 as its square (the
// fold's n: no log and exp in every T of its chord tests), within the same clamp.
inline double scaleFactor(double nz, double z, double logZ, double zs) {
    constexpr double kGMax = 1.0142320547350045e304, kGMin = 9.8596765437597708e-305;  // e^+-700
    if (nz == -1.0) return std::clamp(zs / z, kGMin, kGMax);
    if (nz == 1.0) return std::clamp(z / zs, kGMin, kGMax);
    if (nz == -2.0) return std::clamp((zs / z) * (zs / z), kGMin, kGMax);
    if (nz == 2.0) return std::clamp((z / zs) * (z / zs), kGMin, kGMax);
    return std::exp(std::clamp(nz * (logZ - std::log(zs)), -kLogGMax, kLogGMax));
}
inline double scaleFactor(double nz, double z, double zs) { return scaleFactor(nz, z, logZFor(nz, z), zs); }

// On the sphere and the cylinder, zs = R z / sqrt(q), q = z^2 + |s|^2 (s_x^2 on
// the cylinder), so log g = n (log z - log zs) = (n / 2) log(q / R^2): one log,
// without the square root, the division and log z. That log, and false on the
// other surfaces.
inline bool logQOverR2(const Surface& surface, const Vec2& s, double z, double& logQ) {
    double radius, r2;
    if (const auto* sp = std::get_if<SphereSurface>(&surface)) radius = sp->radius, r2 = s.x * s.x + s.y * s.y;
    else if (const auto* cy = std::get_if<CylinderSurface>(&surface)) radius = cy->radius, r2 = s.x * s.x;
    else return false;
    logQ = std::log((z * z + r2) / (radius * radius));
    return true;
}

// g at the skewed point s at depth z (logZ = log z where logZFor needs it):
// scaleFactor of the surface depth there, and on the sphere and the cylinder
// from logQOverR2 (n = +-1, +-2 keep their plain ratios).
inline double scaleAt(const Surface& surface, double nz, double z, double logZ, const Vec2& s) {
    double logQ;
    if (!(nz == 1.0 || nz == -1.0 || nz == 2.0 || nz == -2.0) && logQOverR2(surface, s, z, logQ))
        return std::exp(std::clamp(0.5 * nz * logQ, -kLogGMax, kLogGMax));
    return scaleFactor(nz, z, logZ, surfaceDepthAt(surface, s, z));
}
// The same where log z is not known yet (taken only where needed).
inline double scaleAt(const Surface& surface, double nz, double z, const Vec2& s) {
    const bool radial = std::holds_alternative<SphereSurface>(surface) || std::holds_alternative<CylinderSurface>(surface);
    return scaleAt(surface, nz, z, radial ? 0.0 : logZFor(nz, z), s);
}

// det J / g^2 = 1 - (n / zs) grad zs . (s - C) at s, from the surface there
// (docs/projection.md); on the half-line s = C + rho e it is H'(u). The sphere and the
// cylinder have grad zs / zs = -s / q, q = z^2 + |s|^2 (x alone on the
// cylinder), so it is (z^2 + (1 + n) |s|^2 - n s . C) / q, written so that it
// does not cancel: 1 - n |s|^2 / q rounds to 0 for n = -1 once |s| > 1e8 z,
// which flagged folds where there are none (fov 179, the spherical preset with
// an n blend, whose corner rays' curves run out to |s| ~ 1e21).
double foldAt(const Surface& surface, double nz, const Vec2& s, const Vec2& c, double z,
              const SurfaceSample& ss) {
    if (std::holds_alternative<SphereSurface>(surface)) {
        const double s2 = glm::dot(s, s);
        return (z * z + (1.0 + nz) * s2 - nz * glm::dot(s, c)) / (z * z + s2);
    }
    if (std::holds_alternative<CylinderSurface>(surface)) {
        const double s2 = s.x * s.x;
        return (z * z + (1.0 + nz) * s2 - nz * s.x * c.x) / (z * z + s2);
    }
    return 1.0 - nz * glm::dot(ss.grad, s - c) / ss.zs;
}

// H(u) and H'(u) of projection.h on the half-line s = c + e^u e from C through X
// at depth z (logZ = log z, logDist = log |X - C|).
struct HalfLine {
    const Surface& surface;
    Vec2 c, e;
    double nz, z, logZ, logDist;
    struct Eval {
        double H, dH;
    };
    Eval operator()(double u) const {
        const Vec2 s = c + std::exp(u) * e;
        const SurfaceSample ss = sampleSurface(surface, s, z);
        return {u + nz * (logZ - std::log(ss.zs)) - logDist, foldAt(surface, nz, s, c, z, ss)};
    }
};

// The radial problem of a sphere surface with C = 0 and a cylinder with C_x = 0
// (projection.h): the principal root t >= 0 of phi(t) = t (1 + t^2)^(n/2) = w,
// given log w. phi' = (1 + t^2)^(n/2 - 1) (1 + (1 + n) t^2) > 0 up to the top
// t_f^2 = -1 / (1 + n) where n < -1 (the fold; for n >= -1 there is none). In
// v = log t it is psi(v) = v + (n/2) log(1 + t^2) - log w = 0, with psi' =
// (1 + (1 + n) t^2) / (1 + t^2) (H' of the half-line) and psi'' = 2 n t^2 /
// (1 + t^2)^2: concave for n < 0, so Newton from below the root climbs to it
// without passing it, and convex for n > 0, so Newton from above comes down.
struct RadialRoot {
    InverseStatus status;
    double t;
};
// n = -2 (w itself, no log): t / (1 + t^2) = w, a quadratic, folding at w = 1/2 (t = 1).
RadialRoot radialRootSquare(double w) {
    const double q = 1.0 - 4.0 * w * w;
    if (!(q > 0.0)) return {InverseStatus::Fold, 0.0};
    return {InverseStatus::Ok, 2.0 * w / (1.0 + std::sqrt(q))};
}
RadialRoot radialRoot(double n, double logW) {
    if (n == -2.0) return radialRootSquare(std::exp(logW));
    struct Psi {
        double f, df;
    };
    auto psi = [&](double v) {
        const double t2 = std::exp(2.0 * v);
        return Psi{v + 0.5 * n * std::log1p(t2) - logW, (1.0 + (1.0 + n) * t2) / (1.0 + t2)};
    };
    // Start at v = log w: psi = (n/2) log(1 + w^2) there, below the root for
    // n < 0 and above it for n > 0 (phi(t) < t for n < 0, and w < phi(t_f) < t_f).
    double v = logW, vTop = kInf;
    if (n < -1.0) {
        const double t2 = -1.0 / (1.0 + n);
        vTop = 0.5 * std::log(t2);
        const double top = psi(vTop).f;
        if (!(top > 0.0)) return {InverseStatus::Fold, 0.0};
        // Near the top psi is a parabola: from its root on the rising side where
        // that is closer (Newton alone crawls there, the root being nearly double).
        const double bend = -n * t2 / ((1.0 + t2) * (1.0 + t2));  // -psi''(vTop) / 2
        v = std::max(v, vTop - std::sqrt(top / bend));
    }
    for (int iter = 0; iter < 100; ++iter) {
        const Psi f = psi(v);
        if (!(f.df > 0.0)) return {InverseStatus::Fold, 0.0};
        double next = v - f.f / f.df;
        if (!(next < vTop)) next = 0.5 * (v + vTop);  // never over the top
        if (!(std::abs(next - v) > 1e-15 * std::max(1.0, std::abs(v)))) break;
        v = next;
    }
    return {InverseStatus::Ok, std::exp(v)};
}

}  // namespace

double Projection::depthParameter(double z) const {
    const double width = zFar - zNear;
    if (!(width > 0.0)) return 0.0;
    return std::clamp((z - zNear) / width, 0.0, 1.0);
}

double Projection::nAt(double z) const {
    if (nConstant()) return n[0];
    const auto b = bernstein3(depthParameter(z));
    return b[0] * n[0] + b[1] * n[1] + b[2] * n[2] + b[3] * n[3];
}

Vec2 Projection::centerAt(double z) const {
    if (centerConstant()) return C[0];
    const auto b = bernstein3(depthParameter(z));
    return b[0] * C[0] + b[1] * C[1] + b[2] * C[2] + b[3] * C[3];
}

double Projection::logG(const Vec2& s, double z) const {
    const double nz = nAt(z);
    if (nz == 0.0) return 0.0;
    if (double logQ; logQOverR2(surface, s, z, logQ)) return std::clamp(0.5 * nz * logQ, -kLogGMax, kLogGMax);
    const double zs = surfaceDepthAt(surface, s, z);
    return std::clamp(nz * (std::log(z) - std::log(zs)), -kLogGMax, kLogGMax);
}

Vec2 Projection::forward(const Vec3& p) const {
    const Vec2 s = skew(p);
    const double nz = nAt(p.z);
    if (nz == 0.0) return s;
    const Vec2 c = centerAt(p.z);
    return c + scaleAt(surface, nz, p.z, s) * (s - c);
}

double Projection::g(const Vec2& s, double z) const {
    const double nz = nAt(z);
    return nz == 0.0 ? 1.0 : scaleAt(surface, nz, z, s);
}

namespace {
// J from g, n and the surface sample at s (d = s - C): jacobian's and jacobianAt's.
Mat2 jacobianOf(double g, double nz, const Vec2& d, const SurfaceSample& ss) {
    const double k = nz / ss.zs;
    // glm matrices are column-major: m[col][row].
    Mat2 J;
    J[0][0] = g * (1.0 - k * d.x * ss.grad.x);
    J[0][1] = g * (-k * d.y * ss.grad.x);
    J[1][0] = g * (-k * d.x * ss.grad.y);
    J[1][1] = g * (1.0 - k * d.y * ss.grad.y);
    return J;
}
}  // namespace

Mat2 Projection::jacobian(const Vec2& s, double z) const {
    const double nz = nAt(z);
    const SurfaceSample ss = sampleSurface(surface, s, z);
    const double g = nz == 0.0 ? 1.0 : scaleFactor(nz, z, ss.zs);
    return jacobianOf(g, nz, s - centerAt(z), ss);
}

Mat2 Projection::jacobianAt(const DepthTerms& t, const Vec2& s) const {
    if (t.n == 0.0) return Mat2(1.0);
    const SurfaceSample ss = sampleSurface(surface, s, t.z);
    return jacobianOf(scaleFactor(t.n, t.z, t.logZ, ss.zs), t.n, s - t.c, ss);
}

namespace {
// jacobianOnCurve's rule: J with g = |X - C| / |s - C|; the identity where n =
// 0; `fallback` (J from the surface depth) where X is within 1e-3 of C.
template <class Fallback>
Mat2 onCurve(const Surface& surface, double nz, const Vec2& c, const Vec2& X, const Vec2& s, double z,
             Fallback&& fallback) {
    if (nz == 0.0) return Mat2(1.0);
    const Vec2 d = s - c, toX = X - c;
    const double rho2 = glm::dot(d, d), dist2 = glm::dot(toX, toX);
    if (!(dist2 >= 1e-6) || !(rho2 > 0.0)) return fallback();
    return jacobianOf(std::sqrt(dist2 / rho2), nz, d, sampleSurface(surface, s, z));
}
}  // namespace

Mat2 Projection::jacobianOnCurve(const DepthTerms& t, const Vec2& X, const Vec2& s) const {
    return onCurve(surface, t.n, t.c, X, s, t.z, [&] { return jacobianAt(t, s); });
}

Mat2 Projection::jacobianOnCurve(const Vec2& X, const Vec2& s, double z) const {
    return onCurve(surface, nAt(z), centerAt(z), X, s, z, [&] { return jacobian(s, z); });
}

double Projection::foldFactor(const Vec2& s, double z) const {
    const double nz = nAt(z);
    if (nz == 0.0) return 1.0;
    return foldAt(surface, nz, s, centerAt(z), z, sampleSurface(surface, s, z));
}

double Projection::detJ(const Vec2& s, double z) const {
    const double nz = nAt(z);
    if (nz == 0.0) return 1.0;
    const SurfaceSample ss = sampleSurface(surface, s, z);  // once, for g and the fold factor
    const double g = scaleFactor(nz, z, ss.zs);
    return g * g * foldAt(surface, nz, s, centerAt(z), z, ss);
}

Inverse Projection::finish(const Vec2& s, double z) const {
    Inverse inv;
    inv.status = InverseStatus::Ok;
    inv.s = s;
    inv.p = unskew(s, z);
    return inv;
}

Inverse Projection::inverse(const Vec2& X, double z) const {
    const double nz = nAt(z);
    const Vec2 c = centerAt(z);
    const Vec2 d = X - c;
    // At C the scaling does nothing, whatever g is.
    if (d.x == 0.0 && d.y == 0.0) return finish(c, z);
    // n = 0: g = 1, orthographic after skew.
    if (nz == 0.0) return finish(X, z);

    // Closed forms where g does not depend on s, or where it depends on one
    // coordinate and C = 0 there.
    if (const auto* plane = std::get_if<PlaneSurface>(&surface)) {
        return finish(c + d / scaleFactor(nz, z, plane->distance), z);
    }
    if (nz == -1.0) {
        // Central projection onto a sphere: X = R s / sqrt(z^2 + |s|^2).
        if (const auto* sp = std::get_if<SphereSurface>(&surface); sp && c == Vec2(0.0)) {
            const double r2 = sp->radius * sp->radius - glm::dot(X, X);
            if (!(r2 > 0.0)) return {InverseStatus::NoPreimage, {}, {}};
            return finish(X * (z / std::sqrt(r2)), z);
        }
        // Cylinder: g = R / sqrt(z^2 + s_x^2) depends on s_x alone.
        if (const auto* cy = std::get_if<CylinderSurface>(&surface); cy && c.x == 0.0) {
            const double r2 = cy->radius * cy->radius - X.x * X.x;
            if (!(r2 > 0.0)) return {InverseStatus::NoPreimage, {}, {}};
            const double sx = X.x * z / std::sqrt(r2);
            const double g = cy->radius / std::sqrt(z * z + sx * sx);
            return finish({sx, c.y + d.y / g}, z);
        }
    }
    if (radialAt(c)) return radialInverse(X, c, nz, z);
    return solveAlongHalfLine(X, c, nz, z);
}

bool Projection::radialAt(const Vec2& c) const {
    return (std::holds_alternative<SphereSurface>(surface) && c == Vec2(0.0)) ||
           (std::holds_alternative<CylinderSurface>(surface) && c.x == 0.0);
}

double Projection::radialLogW(const Vec2& X, double nz, double z) const {
    // The sphere's radial coordinate is |s| (s along X, C = 0), the cylinder's
    // |s_x|: |X|, or |X_x|, = g r = z^(1 + n) R^-n phi(r / z), as zs = R / sqrt(1 + t^2).
    if (const auto* sp = std::get_if<SphereSurface>(&surface))
        return std::log(glm::length(X)) + nz * std::log(sp->radius) - (1.0 + nz) * std::log(z);
    return std::log(std::abs(X.x)) + nz * std::log(std::get<CylinderSurface>(surface).radius) -
           (1.0 + nz) * std::log(z);
}

Inverse Projection::radialInverse(const Vec2& X, const Vec2& c, double nz, double z) const {
    const bool sphere = std::holds_alternative<SphereSurface>(surface);
    const double radius = sphere ? std::get<SphereSurface>(surface).radius : std::get<CylinderSurface>(surface).radius;
    double t = 0.0;  // on the cylinder's axis plane (X_x = 0): s_x = 0
    if (sphere || X.x != 0.0) {
        // w = |X| (or |X_x|) z / R^2 for n = -2.
        const RadialRoot r = nz == -2.0 ? radialRootSquare((sphere ? glm::length(X) : std::abs(X.x)) * z / (radius * radius))
                                        : radialRoot(nz, radialLogW(X, nz, z));
        if (r.status != InverseStatus::Ok) return {r.status, {}, {}};
        t = r.t;
    }
    // s - C = (X - C) / g, with g that of the surface depth R / sqrt(1 + t^2).
    const Vec2 d = X - c;
    const Vec2 s = c + d / scaleFactor(nz, z, radius / std::sqrt(1.0 + t * t));
    // As far out as the half-line's search goes (solveAlongHalfLine's uFar).
    if (!isFinite(s) || !(glm::length(s - c) <= 1e12 * (glm::length(d) + z + glm::length(c))))
        return {InverseStatus::NoPreimage, {}, {}};
    return finish(s, z);
}

Projection::PlaneTerms Projection::planeTerms(double z) const {
    const double nz = nAt(z);
    const double d = std::get<PlaneSurface>(surface).distance;
    return {centerAt(z), nz == 0.0 ? 1.0 : scaleFactor(nz, z, d), nz == 0.0};
}

Inverse Projection::inverseNear(const Vec2& X, double z, const Vec2& guess) const {
    const Inverse refused{InverseStatus::NoPreimage, {}, {}};
    const double nz = nAt(z);
    const Vec2 c = centerAt(z);
    const Vec2 d = X - c;
    const double dist = glm::length(d);
    if (nz == 0.0 || !(dist > 0.0) || radialAt(c)) return inverse(X, z);  // closed forms
    const Vec2 e = d / dist;
    const double rho0 = glm::dot(guess - c, e);
    if (!(rho0 > 0.0)) return refused;
    const HalfLine eval{surface, c, e, nz, z, std::log(z), std::log(dist)};
    const double u0 = std::log(rho0);
    double u = u0;
    for (int iter = 0; iter < 6; ++iter) {
        const HalfLine::Eval f = eval(u);
        if (!(f.dH > 0.25)) return refused;
        if (std::abs(u - u0) > 0.02) return refused;
        if (std::abs(f.H) <= 1e-12) return finish(c + std::exp(u) * e, z);
        u -= f.H / f.dH;
    }
    return refused;
}

Projection::NearPoint Projection::pointNear(const Vec2& X, double z, const Vec2& guess) const {
    return pointNear(depthTerms(z), X, guess);
}

Projection::NearPoint Projection::pointNear(const DepthTerms& t, const Vec2& X, const Vec2& guess) const {
    const Vec2 d = X - t.c;
    const double dist = glm::length(d);
    if (t.n == 0.0 || !(dist > 0.0)) return {inverse(X, t.z), Vec2(0.0)};  // closed forms
    const Vec2 e = d / dist;
    return pointOnHalfLine(t, e, dist, glm::dot(guess - t.c, e));
}

Projection::SurfacePoint Projection::pointFromSurfaceDepth(const DepthTerms& t, const Vec2& X,
                                                           double logZs) const {
    const Vec2 d = X - t.c;
    if (t.n == 0.0 || (d.x == 0.0 && d.y == 0.0)) return {inverse(X, t.z), 0.0, 1.0};  // closed forms
    if (!std::isfinite(logZs)) return {};
    // s - C = (X - C) / g, g = (z / zs)^n: the ratio rho / |X - C| in logs.
    const double logRatio = t.n * (logZs - t.logZ);
    if (!(std::abs(logRatio) <= kLogGMax)) return {};
    const Vec2 s = t.c + std::exp(logRatio) * d;
    if (!isFinite(s)) return {};
    double slope, logZsAt, logQ;
    if (logQOverR2(surface, s, t.z, logQ)) {  // the sphere and the cylinder need no surface sample
        slope = foldAt(surface, t.n, s, t.c, t.z, SurfaceSample{});
        logZsAt = t.logZ - 0.5 * logQ;
    } else {
        const SurfaceSample ss = sampleSurface(surface, s, t.z);
        slope = foldAt(surface, t.n, s, t.c, t.z, ss);
        logZsAt = std::log(ss.zs);
    }
    if (!(slope > 0.25)) return {};
    if (!(std::abs(t.n * (t.logZ - logZsAt)) <= kLogGMax)) return {};  // g within its clamp
    return {finish(s, t.z), t.n * (logZs - logZsAt), slope};
}

Projection::NearPoint Projection::pointOnHalfLine(const DepthTerms& t, const Vec2& e, double dist,
                                                  double rho) const {
    if (!(rho > 0.0)) return {};
    const Vec2 s = t.c + rho * e;
    if (!isFinite(s)) return {};
    const SurfaceSample ss = sampleSurface(surface, s, t.z);
    if (!(foldAt(surface, t.n, s, t.c, t.z, ss) > 0.25)) return {};
    // T(s) = C + g rho e: on the half-line, off X by rho g - |X - C|.
    return {finish(s, t.z), (rho * scaleFactor(t.n, t.z, t.logZ, ss.zs) - dist) * e};
}

Projection::DepthTerms Projection::depthTerms(double z) const {
    return {z, std::log(z), nAt(z), centerAt(z)};
}

Vec2 Projection::forwardAt(const DepthTerms& t, const Vec3& p) const {
    const Vec2 s = skew(p);
    if (t.n == 0.0) return s;
    return t.c + scaleAt(surface, t.n, t.z, t.logZ, s) * (s - t.c);
}

double Projection::logSurfaceDepth(const DepthTerms& t, const Vec2& X, const Vec3& p) const {
    const double logG = std::log(glm::length(X - t.c) / glm::length(skew(p) - t.c));
    return t.n != 0.0 ? t.logZ - logG / t.n : std::nan("");
}

Vec2 Projection::guessFromSurfaceDepth(const DepthTerms& t, const Vec2& X, double logZs) const {
    if (t.n == 0.0 || !std::isfinite(logZs)) return Vec2(std::nan(""));
    const double g = std::exp(std::clamp(t.n * (t.logZ - logZs), -kLogGMax, kLogGMax));
    return t.c + (X - t.c) / g;
}

Inverse Projection::solveAlongHalfLine(const Vec2& X, const Vec2& c, double nz,
                                       double z) const {
    const Vec2 d = X - c;
    const double dist = glm::length(d);
    const Vec2 e = d / dist;
    const double logDist = std::log(dist);
    const double logZ = std::log(z);

    const HalfLine eval{surface, c, e, nz, z, logZ, logDist};
    using Eval = HalfLine::Eval;

    // Start well toward C from where the surface depth at C would put the root
    // (exact for a plane): near C, H ~ u + const with H' -> 1, so that start is on
    // the principal branch with H < 0. Then march up the branch with Newton steps
    // capped by a growing step, checking that H keeps increasing (so no fold is
    // jumped), until the root is bracketed or the branch folds.
    const double zs0 = sampleSurface(surface, c, z).zs;
    const double u0 = logDist - nz * (logZ - std::log(zs0));
    constexpr double kUMax = 700.0;
    double lo = u0 - 8.0;
    Eval flo = eval(lo);
    // On the branch for sure: H < 0 and the surface term still small (H' ~ 1).
    auto startsBranch = [](const Eval& f) { return f.H < 0.0 && std::abs(1.0 - f.dH) <= 0.25; };
    for (int k = 0; k < 100 && !startsBranch(flo) && lo > -kUMax; ++k)
        flo = eval(lo -= 8.0);
    if (!startsBranch(flo)) return {InverseStatus::NoPreimage, {}, {}};

    // The surfaces vary on the scale sqrt(z^2 + |s|^2) (their angles), sharply
    // where the half-line passes the eye's axis far from C: until that closest
    // approach is well behind, steps close in on it geometrically and then move s
    // by at most half the scale there, so a fold near the axis is not stepped over.
    const double rhoAxis = -glm::dot(c, e);  // where |s| is least
    const double axisScale = std::sqrt(z * z + std::max(0.0, glm::dot(c, c) - rhoAxis * rhoAxis));
    auto featureCap = [&](double uAt) {
        const double rho = std::exp(uAt);
        if (rho > rhoAxis + 4.0 * axisScale) return kInf;
        const double drho = std::max(0.5 * (rhoAxis - rho), 0.5 * axisScale);
        return std::log1p(drho / rho);
    };
    const double uFar = std::min(kUMax, std::log(1e12 * (dist + z + glm::length(c))));
    double hi = kInf, fold = kInf, u = lo;
    double foldSlope = 0.0;  // H' at `fold`
    bool converged = false;
    for (double step = 2.0; hi == kInf && fold == kInf; step *= 2.0) {
        // H still below 0 a trillion scene scales out: nothing there can be seen
        // (nor traced in floats), so no preimage (a sphere's curve outside its disk).
        if (lo >= uFar) return {InverseStatus::NoPreimage, {}, {}};
        u = std::min({lo + step, lo - flo.H / flo.dH, lo + featureCap(lo)});
        const Eval f = eval(u);
        if (!(f.dH > 0.0) || f.H <= flo.H) {
            // Left the monotone branch, or a Newton step below the resolution of u
            // at the root: lo (on the branch) is then the root to rounding.
            if (std::abs(flo.H) <= 1e-12) u = lo, converged = true, hi = lo;
            else fold = u, foldSlope = f.dH;
        } else if (std::abs(f.H) <= 1e-14) converged = true, hi = u;
        else if (f.H > 0.0) hi = u;
        else lo = u, flo = f;
    }
    // The branch folds before the root: find its top, where H' = 0, in the
    // bracket [lo, fold]; if H reaches 0 first, that brackets the root, else X is
    // beyond the fold. Regula falsi on H' (linear in u near the top) with the
    // Illinois rule, so the bracket closes from both sides; a halving where fold
    // is off the branch without H' <= 0 there (H fell, a jump past a valley).
    // Where H' is a straight line it lands on the top in one step, where the
    // bisection took ~42 (1e-13 from a bracket of 0.4).
    double loSlope = flo.dH;
    int lastMoved = 0;  // +1: lo moved last, -1: fold did
    while (hi == kInf) {
        const double width = fold - lo, minWidth = 1e-13 * std::max(1.0, std::abs(lo));
        if (width <= minWidth) {
            if (std::abs(flo.H) > 1e-12) return {InverseStatus::Fold, {}, {}};
            u = lo, converged = true, hi = lo;  // lo is the root to rounding
            break;
        }
        double m = 0.5 * (lo + fold);
        if (foldSlope <= 0.0 && loSlope > 0.0) {
            m = lo + width * (loSlope / (loSlope - foldSlope));
            // At least a quarter of the closing width inside: the last step
            // closes the bracket over the top instead of creeping up to it.
            m = std::clamp(m, lo + 0.25 * minWidth, fold - 0.25 * minWidth);
        }
        const Eval f = eval(m);
        if (!(f.dH > 0.0) || f.H <= flo.H) {
            fold = m, foldSlope = f.dH;
            if (lastMoved < 0) loSlope *= 0.5;
            lastMoved = -1;
        } else if (f.H >= 0.0) {
            hi = m;
        } else {
            lo = m, flo = f, loSlope = f.dH;
            if (lastMoved > 0) foldSlope *= 0.5;
            lastMoved = 1;
        }
    }
    // The root in [lo, hi]: Newton, kept inside the bracket, else bisection.
    if (!converged) {
        u = hi;
        for (int iter = 0; iter < 200; ++iter) {
            const Eval f = eval(u);
            if (std::abs(f.H) <= 1e-14 && f.dH > 0.0) break;
            if (f.H < 0.0) lo = u;
            else hi = u;
            if (hi - lo <= 1e-15 * std::max(1.0, std::abs(lo))) break;
            double next = f.dH > 0.0 ? u - f.H / f.dH : 0.5 * (lo + hi);
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            u = next;
        }
    }
    const Eval f = eval(u);
    if (!(f.dH > 0.0)) return {InverseStatus::Fold, {}, {}};
    if (!(std::abs(f.H) <= 1e-10)) return {InverseStatus::NoPreimage, {}, {}};
    return finish(c + std::exp(u) * e, z);
}

double Projection::foldDepth(const Vec2& X, double zGood, const Vec2& sGood, double zBad) const {
    const double nan = std::nan("");
    const double zLo = std::min(zGood, zBad), zHi = std::max(zGood, zBad);
    if (!(zLo > 0.0) || !(zHi > zLo) || std::holds_alternative<PlaneSurface>(surface)) return nan;
    // The radial problem with n and C constant: w(z) rises as z^-(1 + n) to
    // phi's top phi(t_f) there, t_f^2 = -1 / (1 + n).
    if (nConstant() && centerConstant() && radialAt(C[0])) {
        const double nz = n[0];
        if (!(nz < -1.0)) return nan;
        double zf;
        if (nz == -2.0) {
            // w = r z / R^2 (radialInverse's), its top 1/2: no log or exp.
            const bool sphere = std::holds_alternative<SphereSurface>(surface);
            const double radius = sphere ? std::get<SphereSurface>(surface).radius : std::get<CylinderSurface>(surface).radius;
            zf = 0.5 * radius * radius / (sphere ? glm::length(X) : std::abs(X.x));
        } else {
            const double t2 = -1.0 / (1.0 + nz), logTop = 0.5 * std::log(t2) + 0.5 * nz * std::log1p(t2);
            // log w(z) = log w(1) - (1 + n) log z.
            zf = std::exp((radialLogW(X, nz, 1.0) - logTop) / (1.0 + nz));
        }
        return zf > zLo && zf < zHi ? zf : nan;
    }
    // H and H' at (u, z): the half-line of depth z (C and n may vary with it).
    auto at = [&](double u, double z, HalfLine::Eval& f) {
        const double nz = nAt(z);
        const Vec2 c = centerAt(z);
        const double dist = glm::length(X - c);
        if (nz == 0.0 || !(dist > 0.0)) return false;
        f = HalfLine{surface, c, (X - c) / dist, nz, z, std::log(z), std::log(dist)}(u);
        return std::isfinite(f.H) && std::isfinite(f.dH);
    };
    const Vec2 c0 = centerAt(zGood);
    const double dist0 = glm::length(X - c0);
    if (!(dist0 > 0.0)) return nan;
    const double rho0 = glm::dot(sGood - c0, (X - c0) / dist0);
    if (!(rho0 > 0.0)) return nan;
    double u = std::log(rho0), z = zGood;
    for (int iter = 0; iter < 24; ++iter) {
        const double hu = 1e-6, hz = 1e-7 * z;
        HalfLine::Eval f, fu, fz;
        if (!at(u, z, f) || !at(u + hu, z, fu) || !at(u, z + hz, fz)) return nan;
        // The Jacobian of (H, H') in (u, z).
        const double a = f.dH, b = (fz.H - f.H) / hz, c = (fu.dH - f.dH) / hu, d = (fz.dH - f.dH) / hz;
        const double det = a * d - b * c;
        if (!(std::abs(det) > 0.0) || !std::isfinite(det)) return nan;
        const double du = -(d * f.H - b * f.dH) / det, dz = -(a * f.dH - c * f.H) / det;
        if (!std::isfinite(du) || !std::isfinite(dz)) return nan;
        u += std::clamp(du, -0.5, 0.5);
        // Kept inside the bracket: at most halfway to the end it heads for.
        z = dz > 0.0 ? std::min(z + dz, 0.5 * (z + zHi)) : std::max(z + dz, 0.5 * (z + zLo));
        if (std::abs(dz) <= 1e-13 * z && std::abs(du) <= 1e-9) return z > zLo && z < zHi ? z : nan;
    }
    return nan;
}

bool Projection::onPrincipalSheet(const Vec3& p) const {
    const Vec2 s = skew(p);
    const Vec2 c = centerAt(p.z);
    // Cheap cases: no scaling, or g independent of s (plane): a single sheet.
    if (nAt(p.z) == 0.0 || std::holds_alternative<PlaneSurface>(surface)) return true;
    if (foldFactor(s, p.z) <= 0.0) return false;
    const Inverse inv = inverse(forward(p), p.z);
    if (!inv.ok()) return false;
    const double scale = std::max(glm::length(s - c), 1e-300);
    return glm::length(inv.s - s) <= 1e-6 * scale;
}

Vec3 Projection::rayTangent(const Vec3& p) const {
    // T(gamma(z)) = X: with v = d(x, y)/dz along the ray and k the skew slope,
    // J (v - k) + dT/dz|_s = 0, so v = k - J^-1 dT/dz|_s.
    const Vec2 s = skew(p);
    const double h = 1e-6 * std::max(p.z, 1e-300);
    auto screenAt = [&](double z) {
        const Vec2 c = centerAt(z);
        return c + g(s, z) * (s - c);
    };
    const Vec2 dTdz = (screenAt(p.z + h) - screenAt(p.z - h)) / (2.0 * h);
    const Mat2 J = jacobian(s, p.z);
    const double det = glm::determinant(J);
    Vec2 v(K.x / K.z, K.y / K.z);
    if (std::abs(det) > 0.0 && std::isfinite(det)) v -= glm::inverse(J) * dTdz;
    const Vec3 t(v.x, v.y, 1.0);
    return isFinite(t) ? glm::normalize(t) : glm::normalize(Vec3(p.x, p.y, p.z));
}

bool Projection::inverseClosed() const {
    if (std::holds_alternative<PlaneSurface>(surface) || (nConstant() && n[0] == 0.0)) return true;
    return centerConstant() && radialAt(C[0]);
}

bool Projection::curvesMonotone() const {
    return nConstant() && n[0] < -1.0 && centerConstant() && radialAt(C[0]);
}

bool Projection::nConstant() const { return n[0] == n[1] && n[1] == n[2] && n[2] == n[3]; }

bool Projection::centerConstant() const {
    return C[0] == C[1] && C[1] == C[2] && C[2] == C[3];
}

bool Projection::raysAreStraight() const {
    if (!nConstant()) return false;
    if (n[0] == 0.0) return true;
    if (n[0] != -1.0) return false;
    if (centerConstant() && C[0] == Vec2(0.0)) return true;
    return centerConstant() && std::holds_alternative<PlaneSurface>(surface);
}

}  // namespace cz
