// Invariants of the projection model (docs/projection.md): round trips, limiting cases,
// fixed points, the Jacobian, folds, and extreme parameters.
#include "cezanne/projection/projection.h"

#include <gtest/gtest.h>

#include <random>

using namespace cz;

namespace {

BezierSurface testBezier() {
    BezierSurface b;
    b.depths = {{{1.0, 1.1, 1.2, 1.0}, {1.0, 0.8, 0.85, 1.0}, {1.1, 0.8, 0.8, 1.0}, {1.0, 1.0, 1.3, 1.0}}};
    b.halfA = 0.6;
    b.halfB = 0.45;
    return b;
}

std::vector<Surface> allSurfaces() {
    return {PlaneSurface{2.0}, SphereSurface{2.0}, CylinderSurface{2.0}, testBezier()};
}

Projection makeProjection(const Surface& s, std::array<double, 4> n, std::array<Vec2, 4> C,
                          Vec3 K = {0, 0, 1}, double pivot = 0.0) {
    Projection p;
    p.surface = s;
    p.n = n;
    p.C = C;
    p.K = K;
    p.skewPivot = pivot;
    p.zNear = 1.0;
    p.zFar = 10.0;
    return p;
}

double relErr(const Vec2& a, const Vec2& b) {
    return glm::length(a - b) / std::max(1e-300, std::max(glm::length(a), glm::length(b)));
}

}  // namespace

// T(T_z^-1(X)) = X, and T_z^-1(T(p)) = p, for every surface kind, fold-free cases.
TEST(Projection, RoundTripEverySurface) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> U(-1.0, 1.0), Z(1.0, 12.0);
    const std::array<Vec2, 4> curvedC = {Vec2(0, 0), Vec2(0.05, 0.02), Vec2(0.1, -0.03), Vec2(0.2, 0)};
    const std::vector<std::array<double, 4>> ns = {
        {-1, -1, -1, -1}, {1, 1, 1, 1}, {1, 0.5, -0.5, -1}, {0.3, 0.3, 0.3, 0.3}, {-0.5, -1, -1, -0.7}};
    for (const Surface& surf : allSurfaces()) {
        for (const auto& n : ns) {
            const Projection P = makeProjection(surf, n, curvedC, {0.1, -0.05, 1.0}, 3.0);
            int okCount = 0;
            for (int k = 0; k < 400; ++k) {
                const double z = Z(rng);
                const Vec3 p(U(rng) * 0.8 * z, U(rng) * 0.6 * z, z);
                const Vec2 s = P.skew(p);
                if (P.foldFactor(s, z) <= 0.05) continue;  // fold-free points only
                const Vec2 X = P.forward(p);
                const Inverse inv = P.inverse(X, z);
                ASSERT_TRUE(inv.ok()) << surfaceKind(surf) << " n0=" << n[0] << " z=" << z;
                EXPECT_LT(relErr(P.forward(inv.p), X), 1e-9) << surfaceKind(surf);
                EXPECT_LT(glm::length(inv.p - p) / glm::length(p), 1e-9) << surfaceKind(surf);
                ++okCount;
            }
            EXPECT_GT(okCount, 200) << surfaceKind(surf);
        }
    }
}

// n = -1 on a plane is a pinhole: X = d (x / z, y / z).
TEST(Projection, PlaneWithNMinusOneIsPinhole) {
    const Projection P = makeProjection(PlaneSurface{3.0}, {-1, -1, -1, -1}, {});
    for (const Vec3 p : {Vec3(1, 2, 5), Vec3(-3, 0.5, 0.1), Vec3(100, -50, 1000)}) {
        const Vec2 X = P.forward(p);
        EXPECT_NEAR(X.x, 3.0 * p.x / p.z, 1e-12 * std::abs(3.0 * p.x / p.z) + 1e-15);
        EXPECT_NEAR(X.y, 3.0 * p.y / p.z, 1e-12 * std::abs(3.0 * p.y / p.z) + 1e-15);
    }
}

// n = 0 is the identity after skew, on every surface and for any C.
TEST(Projection, NZeroIsIdentityAfterSkew) {
    for (const Surface& surf : allSurfaces()) {
        const Projection P =
            makeProjection(surf, {0, 0, 0, 0}, {Vec2(0.3, 0.1), Vec2(0.3, 0.1), Vec2(0, 0), Vec2(1, 1)},
                           {-0.35, -0.35, 1.0}, 4.0);
        for (const Vec3 p : {Vec3(1, 2, 5), Vec3(-3, 0.5, 0.1), Vec3(0.2, -0.1, 9)}) {
            const Vec2 X = P.forward(p);
            const Vec2 s = P.skew(p);
            EXPECT_DOUBLE_EQ(X.x, s.x);
            EXPECT_DOUBLE_EQ(X.y, s.y);
            EXPECT_NEAR(s.x, p.x + 0.35 * (p.z - 4.0), 1e-12);
        }
    }
}

// Points on the projection surface are fixed points of the scaling (g = 1).
TEST(Projection, SurfacePointsAreFixed) {
    for (const Surface& surf : allSurfaces()) {
        for (double n0 : {-2.0, -1.0, 0.5, 1.0, 3.0}) {
            const Projection P = makeProjection(surf, {n0, n0, n0, n0}, {Vec2(0.2, -0.1)});
            for (double ta : {-0.5, 0.0, 0.3}) {
                for (double tb : {-0.4, 0.1}) {
                    const double zs = surfaceDepth(surf, ta, tb);
                    const Vec3 p(zs * ta, zs * tb, zs);
                    const Vec2 X = P.forward(p);
                    EXPECT_NEAR(X.x, p.x, 1e-12) << surfaceKind(surf);
                    EXPECT_NEAR(X.y, p.y, 1e-12) << surfaceKind(surf);
                }
            }
        }
    }
}

// The analytic J = dT/ds matches central finite differences.
TEST(Projection, JacobianMatchesFiniteDifferences) {
    for (const Surface& surf : allSurfaces()) {
        const Projection P = makeProjection(surf, {1.5, 0.5, -1, -2}, {Vec2(0.1, 0.2), Vec2(0.1, 0), Vec2(0), Vec2(-0.2, 0)});
        for (const Vec3 p : {Vec3(0.4, 0.3, 2.0), Vec3(-1.0, 0.5, 5.0), Vec3(0.1, -0.8, 8.0)}) {
            const Vec2 s = P.skew(p);
            const Mat2 J = P.jacobian(s, p.z);
            const double h = 1e-6;
            for (int c = 0; c < 2; ++c) {
                Vec3 dp(0.0);
                dp[c] = h;  // K = (0,0,1): s moves with x, y
                const Vec2 fd = (P.forward(p + dp) - P.forward(p - dp)) / (2.0 * h);
                EXPECT_NEAR(J[c][0], fd.x, 1e-6 * (1.0 + std::abs(fd.x))) << surfaceKind(surf);
                EXPECT_NEAR(J[c][1], fd.y, 1e-6 * (1.0 + std::abs(fd.y))) << surfaceKind(surf);
            }
            EXPECT_NEAR(P.detJ(s, p.z), glm::determinant(J), 1e-9 * (1.0 + std::abs(glm::determinant(J))));
        }
    }
}

// A cylinder with n = -2 folds 45 degrees off axis: det J <= 0 beyond, and a
// screen point past the fold's image has no preimage on the principal sheet.
TEST(Projection, CylinderFoldIsDetected) {
    const Projection P = makeProjection(CylinderSurface{1.0}, {-2, -2, -2, -2}, {});
    const double z = 3.0;
    EXPECT_GT(P.foldFactor({0.9 * z, 0.0}, z), 0.0);
    EXPECT_LT(P.foldFactor({1.1 * z, 0.0}, z), 0.0);
    // The fold's image: T_x at s_x = z.
    const double Xfold = P.forward({z, 0.0, z}).x;
    const Inverse inside = P.inverse({0.9 * Xfold, 0.1}, z);
    ASSERT_TRUE(inside.ok());
    EXPECT_LT(inside.s.x, z);  // principal sheet: inside the fold
    EXPECT_GT(P.foldFactor(inside.s, z), 0.0);
    const Inverse beyond = P.inverse({1.1 * Xfold, 0.0}, z);
    EXPECT_EQ(beyond.status, InverseStatus::Fold);
}

// Where a curve ends at a fold (foldDepth): on the cylinder with n = -2 and
// C = 0, X_x = R^2 s_x / (z^2 + s_x^2) is largest at s_x = z, so X's curve ends
// at z = R^2 / (2 |X_x|). Newton finds it from either side of the bracket, and
// the inverse is on the principal sheet just short of it and folds just past it.
TEST(Projection, FoldDepthIsWhereTheCurveEnds) {
    const double R = 2.0;
    const Projection P = makeProjection(CylinderSurface{R}, {-2, -2, -2, -2}, {});
    for (const Vec2 X : {Vec2(0.5, 0.3), Vec2(-0.8, -0.1), Vec2(0.25, 1.5)}) {
        const double zf = R * R / (2.0 * std::abs(X.x));
        const Inverse good = P.inverse(X, 0.5 * zf);
        ASSERT_TRUE(good.ok());
        ASSERT_EQ(P.inverse(X, 2.0 * zf).status, InverseStatus::Fold);
        const double z = P.foldDepth(X, 0.5 * zf, good.s, 2.0 * zf);
        EXPECT_NEAR(z, zf, 1e-10 * zf) << X.x;
        EXPECT_TRUE(P.inverse(X, z * (1.0 - 4e-10)).ok()) << X.x;
        EXPECT_EQ(P.inverse(X, z * (1.0 + 4e-10)).status, InverseStatus::Fold) << X.x;
    }
    // A plane does not fold: no guess.
    const Projection Q = makeProjection(PlaneSurface{2.0}, {-2, -2, -2, -2}, {});
    EXPECT_TRUE(std::isnan(Q.foldDepth({0.5, 0.3}, 1.0, {0.1, 0.1}, 2.0)));
}

// The radial inverse (a sphere with C = 0, a cylinder with C_x = 0: one equation
// in t = r / z) agrees with the half-line search, which it replaces there: the
// same status and the same point, for n with and without a fold, on a grid of
// screen points and depths. The search is reached by moving C off the axis by
// 1e-12 (the sphere) or by a C_x of 1e-12 (the cylinder). Points within 1e-6 of
// the fold (by foldDepth) are left out, where the two may round either way.
TEST(Projection, RadialInverseAgreesWithTheSearch) {
    int compared = 0, folds = 0;
    for (const Surface& surface : {Surface(SphereSurface{1.5}), Surface(CylinderSurface{1.5})}) {
        // The cylinder's problem stays radial with C_y != 0.
        const Vec2 c = std::holds_alternative<SphereSurface>(surface) ? Vec2(0.0) : Vec2(0.0, 0.2);
        for (double n : {-3.0, -2.0, -1.5, -0.5, 0.5, 2.0, -2.0 + 1e-9}) {
            const Projection R = makeProjection(surface, {n, n, n, n}, {c, c, c, c});
            const Vec2 off = c + Vec2(1e-12, 0.0);
            const Projection S = makeProjection(surface, {n, n, n, n}, {off, off, off, off});
            for (double x : {-1.3, -0.4, 0.0, 0.05, 0.7, 2.0})
                for (double y : {-0.9, 0.1, 0.6})
                    for (double z : {0.3, 1.0, 2.5, 7.0}) {
                        const Vec2 X(x, y);
                        // Away from the fold's depth for this X (where there is one).
                        const double zf = R.foldDepth(X, 1e-6, Vec2(0.0), 1e6);
                        if (std::isfinite(zf) && std::abs(z - zf) <= 1e-6 * zf) continue;
                        const Inverse a = R.inverse(X, z), b = S.inverse(X, z);
                        ++compared;
                        ASSERT_EQ(a.status, b.status) << n << " " << x << " " << y << " " << z;
                        folds += a.status == InverseStatus::Fold;
                        if (!a.ok()) continue;
                        EXPECT_LE(glm::length(a.p - b.p), 1e-9 * (1.0 + glm::length(a.p))) << n << " " << x << " " << y << " " << z;
                        EXPECT_LE(glm::length(R.forward(a.p) - X), 1e-12 * (1.0 + glm::length(X)));
                    }
        }
    }
    EXPECT_GT(compared, 900);
    EXPECT_GT(folds, 50);  // both statuses were compared
}

// curvesMonotone: on the radial problem with n < -1 and n, C constant, each
// coordinate of a curve's eye point rises or falls with z all the way to the
// fold (the walker drops a slab whose ends' box is clear on that alone), on a
// fine grid of depths for screen points all over; not claimed elsewhere.
TEST(Projection, CurvesAreMonotoneOnTheRadialFold) {
    int steps = 0;
    for (const Surface& surface : {Surface(SphereSurface{1.5}), Surface(CylinderSurface{1.5})}) {
        const Vec2 c = std::holds_alternative<SphereSurface>(surface) ? Vec2(0.0) : Vec2(0.0, 0.2);
        for (double n : {-3.0, -2.0, -1.5}) {
            const Projection R = makeProjection(surface, {n, n, n, n}, {c, c, c, c});
            ASSERT_TRUE(R.curvesMonotone()) << n;
            for (double x : {-1.3, -0.4, 0.0, 0.05, 0.7, 2.0})
                for (double y : {-0.9, 0.1, 0.6}) {
                    const Vec2 X(x, y);
                    Inverse last = R.inverse(X, 0.01);
                    ASSERT_TRUE(last.ok());
                    std::array<int, 3> sign{0, 0, 0};  // each coordinate's direction, once it moves
                    for (double z = 0.01 * 1.01; z < 50.0; z *= 1.01) {
                        const Inverse a = R.inverse(X, z);
                        if (!a.ok()) break;  // the curve ended at the fold
                        for (int k = 0; k < 3; ++k) {
                            const double d = a.p[k] - last.p[k];
                            if (d == 0.0) continue;
                            const int sg = d > 0.0 ? 1 : -1;
                            if (sign[size_t(k)] == 0) sign[size_t(k)] = sg;
                            EXPECT_EQ(sg, sign[size_t(k)]) << n << " " << x << " " << y << " " << z << " coordinate " << k;
                        }
                        last = a;
                        ++steps;
                    }
                }
        }
    }
    EXPECT_GT(steps, 10000);
    // Not claimed: no fold (n >= -1), n or C varying, C off the axis, a plane.
    EXPECT_FALSE(makeProjection(SphereSurface{1.5}, {-0.5, -0.5, -0.5, -0.5}, {}).curvesMonotone());
    EXPECT_FALSE(makeProjection(CylinderSurface{1.5}, {-2, -2, -1, -1}, {}).curvesMonotone());
    const Vec2 off(0.1, 0.0);
    EXPECT_FALSE(makeProjection(CylinderSurface{1.5}, {-2, -2, -2, -2}, {off, off, off, off}).curvesMonotone());
    EXPECT_FALSE(makeProjection(PlaneSurface{1.5}, {-2, -2, -2, -2}, {}).curvesMonotone());
}

// The sphere with n = -1 covers a disk of radius R: outside, no preimage.
TEST(Projection, SphereDiskHasNoPreimageOutside) {
    const Projection P = makeProjection(SphereSurface{2.0}, {-1, -1, -1, -1}, {});
    EXPECT_TRUE(P.inverse({1.9, 0.0}, 5.0).ok());
    EXPECT_EQ(P.inverse({1.5, 1.5}, 5.0).status, InverseStatus::NoPreimage);
    // The same through the numeric path (C != 0 but tiny).
    const Projection Q = makeProjection(SphereSurface{2.0}, {-1, -1, -1, -1}, {Vec2(1e-9, 0)});
    EXPECT_TRUE(Q.inverse({1.9, 0.0}, 5.0).ok());
    EXPECT_NE(Q.inverse({1.5, 1.5}, 5.0).status, InverseStatus::Ok);
}

// The fold factor on the sphere and the cylinder stays positive where the map
// does not fold, however far out: with n = -1 (or just above, as an n blend ends) it is
// z^2 / (z^2 + |s|^2), which 1 - |s|^2 / (z^2 + |s|^2) rounds to 0 (a fold)
// once |s| > 1e8 z. There is no fold for n >= -1 with C = 0, so inverse() must
// not report one; n = -1.5 still folds, at |s| = sqrt(2) z.
TEST(Projection, FarFoldFactorDoesNotCancel) {
    const double z = 2.0;
    for (const Surface& surface : {Surface(SphereSurface{1.0}), Surface(CylinderSurface{1.0})}) {
        for (double n : {-1.0, -1.0 + 1e-12, -0.999999}) {
            const Projection P = makeProjection(surface, {n, n, n, n}, {});
            for (double r : {1e3, 1e9, 1e15, 1e21}) {
                const double f = P.foldFactor({r, 0.0}, z);
                EXPECT_GT(f, 0.0) << "n " << n << " |s| " << r;
                // z^2 / q + (1 + n) |s|^2 / q, summed the other way round from foldAt.
                const double q = z * z + r * r;
                EXPECT_NEAR(f, z * z / q + (1.0 + n) * (r * r / q), 1e-12 * f) << "n " << n << " |s| " << r;
                EXPECT_NE(P.inverse(P.forward({r, 0.0, z}), z).status, InverseStatus::Fold)
                    << "n " << n << " |s| " << r;
            }
        }
        const Projection Q = makeProjection(surface, {-1.5, -1.5, -1.5, -1.5}, {});
        EXPECT_GT(Q.foldFactor({1.4 * z, 0.0}, z), 0.0);
        EXPECT_LT(Q.foldFactor({1.42 * z, 0.0}, z), 0.0);
    }
}

// n = +-12, a 179 degree field of view, depths of 1e-6 and Kz = 1e-6 produce no
// NaN or inf, and every inverse found still round-trips.
TEST(Projection, ExtremeParametersGiveNoNaN) {
    const double halfB = 179.0 / 2.0 * kPi / 180.0;
    BezierSurface wide = testBezier();
    wide.halfA = halfB;
    wide.halfB = halfB;
    const std::vector<Surface> surfaces = {PlaneSurface{1.0}, SphereSurface{1.0}, CylinderSurface{1.0}, wide};
    for (const Surface& surf : surfaces) {
        for (double n0 : {-12.0, 12.0}) {
            for (const Vec3 K : {Vec3(0, 0, 1), Vec3(1e-7, -1e-7, 1e-6)}) {
                const Projection P = makeProjection(surf, {n0, n0, n0, n0}, {Vec2(0.01, 0)}, K, 1e-6);
                const double tanEdge = std::tan(halfB);
                for (double z : {1e-6, 1e-3, 1.0, 1e3}) {
                    for (double t : {-1.0, -0.3, 0.0, 0.5, 1.0}) {
                        const Vec3 p(t * tanEdge * z, 0.5 * t * z, z);
                        const Vec2 X = P.forward(p);
                        EXPECT_FALSE(std::isnan(X.x) || std::isnan(X.y));
                        EXPECT_FALSE(std::isnan(P.foldFactor(P.skew(p), z)));
                        for (const Vec2 Xq : {Vec2(0.5 * t, 0.2), Vec2(t * 50.0, -3.0)}) {
                            const Inverse inv = P.inverse(Xq, z);
                            if (!inv.ok()) continue;
                            EXPECT_TRUE(isFinite(inv.p)) << surfaceKind(surf) << " n=" << n0;
                            // Where s is indistinguishable from C, or the skew offset swamps s, in
                            // doubles (g ~ 1e72),
                            // T cannot give X back: only well-conditioned cases round-trip.
                            const Vec2 c = P.centerAt(z);
                            const double cond = std::max({glm::length(c), glm::length(inv.s),
                                                          glm::length(Vec2(inv.p))}) /
                                                glm::length(inv.s - c);
                            const Vec2 back = P.forward(inv.p);
                            if (isFinite(back) && cond < 1e6) {
                                EXPECT_LT(relErr(back, Xq), 1e-6) << surfaceKind(surf) << " n=" << n0 << " z=" << z << " K=" << K.x << " X=" << Xq.x << "," << Xq.y << " back=" << back.x << "," << back.y;
                            }
                        }
                    }
                }
            }
        }
    }
}

TEST(Projection, StraightRayClassification) {
    EXPECT_TRUE(makeProjection(PlaneSurface{1}, {-1, -1, -1, -1}, {Vec2(0.2, 0.1), Vec2(0.2, 0.1), Vec2(0.2, 0.1), Vec2(0.2, 0.1)}).raysAreStraight());
    EXPECT_TRUE(makeProjection(SphereSurface{1}, {-1, -1, -1, -1}, {}).raysAreStraight());
    EXPECT_TRUE(makeProjection(testBezier(), {0, 0, 0, 0}, {Vec2(0.2, 0.1)}).raysAreStraight());
    EXPECT_FALSE(makeProjection(SphereSurface{1}, {-1, -1, -1, -1}, {Vec2(0.2, 0.1), Vec2(0.2, 0.1), Vec2(0.2, 0.1), Vec2(0.2, 0.1)}).raysAreStraight());
    EXPECT_FALSE(makeProjection(PlaneSurface{1}, {1, 1, 1, 1}, {}).raysAreStraight());
    EXPECT_FALSE(makeProjection(PlaneSurface{1}, {-1, -1, -0.5, 0}, {}).raysAreStraight());
}

// A straight warped ray is known from one inverse: alongStraightRay gives the
// inverse at any other depth, for every kind of straight ray, skew included.
TEST(Projection, StraightRayFromOneInverse) {
    const Vec2 c(0.2, 0.1);
    const std::vector<Projection> straight = {
        makeProjection(PlaneSurface{1.5}, {-1, -1, -1, -1}, {c, c, c, c}, {0.3, -0.2, 1.0}, 2.0),
        makeProjection(SphereSurface{2}, {-1, -1, -1, -1}, {}, {0.1, 0.1, 1.0}, 1.0),
        makeProjection(CylinderSurface{2}, {-1, -1, -1, -1}, {}),
        makeProjection(testBezier(), {-1, -1, -1, -1}, {}, {-0.2, 0.0, 1.0}, 4.0),
        makeProjection(testBezier(), {0, 0, 0, 0}, {Vec2(0.0), c, c, Vec2(0.3, 0.0)}, {0.2, 0.1, 1.0}),
    };
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> U(-0.7, 0.7), Z(0.5, 20.0);
    for (const Projection& P : straight) {
        ASSERT_TRUE(P.raysAreStraight()) << surfaceKind(P.surface);
        int ok = 0;
        for (int k = 0; k < 200; ++k) {
            const Vec2 X(U(rng), U(rng));
            const double z0 = Z(rng), z = Z(rng);
            const Inverse a = P.inverse(X, z0), direct = P.inverse(X, z);
            const Inverse along = P.alongStraightRay(a, z0, z);
            ASSERT_EQ(along.ok(), direct.ok()) << surfaceKind(P.surface);
            if (!direct.ok()) continue;
            ++ok;
            EXPECT_LT(glm::length(along.p - direct.p), 1e-9 * glm::length(direct.p)) << surfaceKind(P.surface);
        }
        EXPECT_GT(ok, 100) << surfaceKind(P.surface);
    }
}

// Smooth geometry far from any fold stays on the principal sheet at every point:
// with C far off screen the root is steep in u (H' ~ 30), and the march used to
// stop a Newton step short of it, under the resolution of u, and call that a fold
// (1 point in 10 along this ground segment), which made the rasterizer split
// edges down to its sheet limit and the tracer lose hits.
TEST(Projection, SteepRootIsNotAFold) {
    const Vec2 c(1e3, -1e3);
    for (double radius : {1.0, 4.0, 8.5}) {
        const Projection P = makeProjection(SphereSurface{radius}, {-1, -1, -1, -1}, {c, c, c, c});
        const Vec3 a(-0.70164, -1.5, 4.70963), b(-0.70302, -1.5, 4.70808);
        const Vec3 e(-2.0, -1.5, 3.0), f(2.0, -1.5, 9.0);
        int checked = 0;
        for (int k = 0; k <= 400; ++k) {
            const double t = k / 400.0;
            for (const Vec3& p : {a + t * (b - a), e + t * (f - e)}) {
                if (P.foldFactor(P.skew(p), p.z) < 1.0) continue;
                ++checked;
                ASSERT_TRUE(P.inverse(P.forward(p), p.z).ok()) << "R " << radius << " t " << t;
                EXPECT_TRUE(P.onPrincipalSheet(p)) << "R " << radius << " t " << t;
            }
        }
        EXPECT_GT(checked, 400) << radius;
    }
}

// inverseNear, started from a neighbour's solution, gives inverse()'s answer
// wherever it accepts, and refuses a start far from the root.
TEST(Projection, InverseNearAgreesOrRefuses) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> U(-0.6, 0.6), Z(1.0, 12.0), J(-1e-3, 1e-3);
    for (const std::array<double, 4>& n : {std::array<double, 4>{-1, -1, -1, -1}, {1, 0.5, -0.5, -1}}) {
        const Projection P = makeProjection(testBezier(), n, {});
        int accepted = 0, refusedFar = 0;
        for (int k = 0; k < 300; ++k) {
            const Vec2 X(U(rng), U(rng));
            const double z = Z(rng);
            const Inverse exact = P.inverse(X, z);
            if (!exact.ok()) continue;
            const Vec2 nearGuess = exact.s * (1.0 + J(rng)) + Vec2(J(rng), J(rng)) * z;
            const Inverse a = P.inverseNear(X, z, nearGuess);
            if (a.ok()) {
                ++accepted;
                EXPECT_LT(glm::length(a.s - exact.s), 1e-9 * std::max(1.0, glm::length(exact.s)));
            }
            const Inverse far = P.inverseNear(X, z, 3.0 * exact.s + Vec2(0.5 * z, 0.0));
            if (!far.ok()) ++refusedFar;
            else EXPECT_LT(glm::length(far.s - exact.s), 1e-9 * std::max(1.0, glm::length(exact.s)));
        }
        EXPECT_GT(accepted, 200) << n[0];
        EXPECT_GT(refusedFar, 100) << n[0];
    }
}

// pointNear: its point lies on the half-line from C through X, its miss is
// T(point) - X (one sample, no solve), the exact root misses by ~0, and a guess
// behind C is refused.
TEST(Projection, PointNearMeasuresItsMiss) {
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> U(-0.6, 0.6), Z(1.0, 12.0), J(-1e-2, 1e-2);
    for (const std::array<double, 4>& n : {std::array<double, 4>{-1, -1, -1, -1}, {1, 0.5, -0.5, -1}}) {
        const Projection P = makeProjection(testBezier(), n, {Vec2(0.05, -0.02)});
        int accepted = 0;
        for (int k = 0; k < 300; ++k) {
            const Vec2 X(U(rng), U(rng));
            const double z = Z(rng);
            const Inverse exact = P.inverse(X, z);
            if (!exact.ok()) continue;
            const Projection::NearPoint at = P.pointNear(X, z, exact.s);
            ASSERT_TRUE(at.inv.ok());
            EXPECT_LT(glm::length(at.miss), 1e-9);
            const Projection::NearPoint np = P.pointNear(X, z, exact.s + Vec2(J(rng), J(rng)) * z);
            if (!np.inv.ok()) continue;
            ++accepted;
            const Vec2 image = P.forward(np.inv.p);
            EXPECT_LT(glm::length(image - X - np.miss), 1e-12 * (1.0 + glm::length(X)));
            const Vec2 c = P.centerAt(z), e = glm::normalize(X - c);
            EXPECT_LT(std::abs(e.x * (np.inv.s - c).y - e.y * (np.inv.s - c).x), 1e-12 * (1.0 + z));
            const Projection::NearPoint behind = P.pointNear(X, z, c - (exact.s - c));
            EXPECT_FALSE(behind.inv.ok());
        }
        EXPECT_GT(accepted, 200) << n[0];
    }
}

// The ray tangent is the direction of the warped ray: T is constant along it.
TEST(Projection, RayTangentFollowsTheWarpedRay) {
    for (const Surface& surf : allSurfaces()) {
        const Projection P = makeProjection(surf, {1, 0.5, -1, -1.5}, {Vec2(0), Vec2(0.1, 0), Vec2(0.2, 0.1), Vec2(0.3, 0)},
                                            {0.1, 0.05, 1.0}, 2.0);
        const Vec3 p(0.5, -0.3, 4.0);
        const Vec2 X = P.forward(p);
        const Inverse a = P.inverse(X, 4.0 - 1e-3), b = P.inverse(X, 4.0 + 1e-3);
        ASSERT_TRUE(a.ok() && b.ok());
        const Vec3 fd = glm::normalize(b.p - a.p);
        EXPECT_GT(glm::dot(fd, P.rayTangent(p)), 1.0 - 1e-6) << surfaceKind(surf);
        EXPECT_TRUE(P.onPrincipalSheet(p)) << surfaceKind(surf);
    }
    // Beyond a cylinder's n = -2 fold, points are off the principal sheet.
    const Projection F = makeProjection(CylinderSurface{1.0}, {-2, -2, -2, -2}, {});
    EXPECT_TRUE(F.onPrincipalSheet({0.5, 0.2, 1.0}));
    EXPECT_FALSE(F.onPrincipalSheet({1.5, 0.2, 1.0}));
}

// BezierNear, the patch near one direction without an atan a direction: its
// depth is within its own error bound of the patch's (surfaceDepthAt), that
// bound is tiny near the anchor, it refuses directions too far off, and its
// slopes bound the patch's gradient in the angles.
TEST(Projection, BezierNearIsWithinItsBound) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> anchor(-0.8, 0.8), off(-0.13, 0.13);
    for (const BezierSurface& bz : {testBezier(), [] {
             BezierSurface b = testBezier();
             b.depths = {{{5, 6, 6, 5}, {5, 3, 3, 5}, {5, 3, 3, 5}, {5, 6, 6, 5}}};
             return b;
         }()}) {
        const Surface surface = bz;
        long evaluated = 0;
        double worstClose = 0.0;
        for (int k = 0; k < 200; ++k) {
            const Vec2 dir0(anchor(rng), anchor(rng));
            const BezierNear near(bz, dir0);
            for (int m = 0; m < 50; ++m) {
                const Vec2 dir = dir0 + Vec2(off(rng), off(rng));
                const BezierNear::Depth d = near.at(dir);
                if (std::abs(dir.x - dir0.x) > 0.125 || std::abs(dir.y - dir0.y) > 0.125) {
                    EXPECT_LT(d.err, 0.0);
                    continue;
                }
                ASSERT_GE(d.err, 0.0);
                ++evaluated;
                const double exact = surfaceDepthAt(surface, dir, 1.0);
                EXPECT_LE(std::abs(d.zs - exact), d.err) << dir.x << " " << dir.y;
                if (std::abs(dir.x - dir0.x) < 0.02 && std::abs(dir.y - dir0.y) < 0.02)
                    worstClose = std::max(worstClose, d.err / exact);
            }
        }
        EXPECT_GT(evaluated, 5000);
        EXPECT_LT(worstClose, 1e-13);
        // The slopes bound |d zs / d a| (a = atan u) at points across the patch.
        const BezierNear near(bz, Vec2(0.0));
        for (int k = 0; k < 500; ++k) {
            const Vec2 dir(anchor(rng), anchor(rng));
            const SurfaceSample ss = sampleSurface(surface, dir, 1.0);
            // d zs / d a = d zs / d s_x (1 + u^2) at z = 1.
            EXPECT_LE(std::abs(ss.grad.x) * (1.0 + dir.x * dir.x), near.slopes().x * (1.0 + 1e-12));
            EXPECT_LE(std::abs(ss.grad.y) * (1.0 + dir.y * dir.y), near.slopes().y * (1.0 + 1e-12));
            EXPECT_GE(ss.zs, near.least() * (1.0 - 1e-12));
        }
    }
}
