// Guesses from surface depths (curved plans and the lean path): the point a
// guessed log zs puts on the half-line and its miss measured in logs, the budget
// test from bounds of e^h - 1, Newton in the surface depth, and g on the sphere
// and the cylinder from log(q / R^2).
#include "cezanne/projection/projection.h"
#include "cezanne/trace/warped_ray.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace cz;

namespace {

BezierSurface bumpyBezier() {
    BezierSurface b;
    b.depths = {{{1.2, 1.0, 1.0, 1.2}, {1.0, 0.8, 0.8, 1.0}, {1.0, 0.8, 0.8, 1.0}, {1.2, 1.0, 1.0, 1.2}}};
    b.halfA = b.halfB = 0.7;
    return b;
}

Projection bent(const Surface& s, std::array<Vec2, 4> C) {
    Projection p;
    p.surface = s;
    p.n = {1.0, 0.3, -0.7, -1.0};
    p.C = C;
    p.zNear = 1.0;
    p.zFar = 10.0;
    return p;
}

std::vector<Projection> bentProjections() {
    const std::array<Vec2, 4> axis{}, off{Vec2(0.0), Vec2(0.1, 0.0), Vec2(0.3, 0.1), Vec2(0.5, 0.2)};
    return {bent(SphereSurface{1.0}, axis), bent(SphereSurface{1.0}, off), bent(CylinderSurface{1.0}, off),
            bent(bumpyBezier(), off)};
}

// f(X, z, exact, terms) for each of 300 random screen points and depths (drawn
// from rng) whose inverse exists.
template <class F>
void forSolvedPoints(const Projection& P, std::mt19937_64& rng, F&& f) {
    std::uniform_real_distribution<double> U(-0.5, 0.5), Z(1.0, 10.0);
    for (int k = 0; k < 300; ++k) {
        const Vec2 X(U(rng), U(rng));
        const double z = Z(rng);
        const Inverse exact = P.inverse(X, z);
        if (exact.ok()) f(X, z, exact, P.depthTerms(z));
    }
}

}  // namespace

// T(s) lands (e^h - 1) (X - C) from X, s lies on the half-line from C through
// X, `slope` is H' there, and the exact surface depth gives h = 0.
TEST(SurfaceDepth, PointMeasuresItsMissInLogs) {
    std::mt19937_64 rng(21);
    std::uniform_real_distribution<double> J(-3e-3, 3e-3);
    for (const Projection& P : bentProjections()) {
        int measured = 0;
        forSolvedPoints(P, rng, [&](const Vec2& X, double z, const Inverse& exact, const Projection::DepthTerms& t) {
            const double logZs = P.logSurfaceDepth(t, X, exact.p);
            const Projection::SurfacePoint at = P.pointFromSurfaceDepth(t, X, logZs);
            // Refused only where H' is at most 0.25 (as pointNear refuses).
            if (!at.inv.ok()) {
                EXPECT_LE(P.foldFactor(exact.s, z), 0.25 + 1e-9);
                return;
            }
            EXPECT_LT(std::abs(at.h), 1e-9);
            const Projection::SurfacePoint sp = P.pointFromSurfaceDepth(t, X, logZs + J(rng));
            if (!sp.inv.ok()) return;
            ++measured;
            const Vec2 miss = P.forward(sp.inv.p) - X;
            EXPECT_LT(glm::length(miss - std::expm1(sp.h) * (X - t.c)), 1e-12 * (1.0 + glm::length(X)));
            const Vec2 e = glm::normalize(X - t.c), d = sp.inv.s - t.c;
            EXPECT_LT(std::abs(e.x * d.y - e.y * d.x), 1e-12 * (1.0 + z));
            EXPECT_NEAR(sp.slope, P.foldFactor(sp.inv.s, z), 1e-12);
        });
        EXPECT_GT(measured, 200);
    }
}

// landsWithin decides as pixels(T(s) - X) <= budget does, its bounds of
// e^h - 1 included: every h from 1e-12 to 3 of either sign against budgets on
// both sides of the miss.
TEST(SurfaceDepth, LandsWithinDecidesAsTheMiss) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> E(-12.0, 0.5), F(0.2, 5.0);
    int inside = 0, outside = 0;
    for (int k = 0; k < 20000; ++k) {
        const double h = (k % 2 ? 1.0 : -1.0) * std::pow(10.0, E(rng));
        const double toC = std::pow(10.0, E(rng) + 3.0);
        const double miss = std::abs(std::expm1(h)) * toC, budget = miss * F(rng);
        if (std::abs(budget - miss) <= 1e-9 * miss) continue;
        Projection::SurfacePoint sp;
        sp.h = h;
        const bool within = landsWithin(sp, toC, budget);
        EXPECT_EQ(within, miss <= budget) << h << " " << toC << " " << budget;
        (within ? inside : outside) += 1;
    }
    EXPECT_GT(inside, 1000);
    EXPECT_GT(outside, 1000);
}

// A guess that misses the budget is finished by Newton in the surface depth:
// the same root as the inverse from scratch, to rounding; a kept guess lands
// within the budget.
TEST(SurfaceDepth, NewtonFromAMissedGuessFindsTheInverse) {
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> J(-2e-3, 2e-3);
    const PixelMetric metric(Window{-1.0, 1.0, -1.0, 1.0}, 400, 400);
    const double budget = 0.0125;
    for (const Projection& P : bentProjections()) {
        int solved = 0, kept = 0, newton = 0;
        forSolvedPoints(P, rng, [&](const Vec2& X, double z, const Inverse& exact, const Projection::DepthTerms& t) {
            const double guess = P.logSurfaceDepth(t, X, exact.p) + J(rng);
            const DepthInverse d = inverseFromSurfaceDepth(P, t, X, guess, metric, budget);
            if (!d.inv.ok()) {  // refused only where H' is at most 0.25
                EXPECT_LE(P.foldFactor(exact.s, z), 0.25 + 1e-9);
                return;
            }
            const double miss = metric.pixels(P.forward(d.inv.p) - X);
            if (d.logZs == guess) {
                ++kept;
                EXPECT_LE(miss, budget * (1.0 + 1e-9));
                return;
            }
            ++solved;
            EXPECT_LT(glm::length(d.inv.s - exact.s), 1e-11 * (1.0 + glm::length(exact.s)));
            EXPECT_LT(miss, 1e-9);
            if (std::isfinite(d.logZs)) {  // Newton's, with the surface depth that puts it there
                ++newton;
                EXPECT_NEAR(d.logZs, P.logSurfaceDepth(t, X, d.inv.p), 1e-12);
            }
        });
        EXPECT_GT(solved, 100);
        EXPECT_GT(newton, 100);  // not left to inverseNear
        EXPECT_GT(kept, 10);
    }
}

// g on the sphere and the cylinder from (q / R^2)^(n / 2) is (z / zs)^n of the
// surface depth, and logG its log.
TEST(SurfaceDepth, RadialScaleIsTheSurfaceDepths) {
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> U(-3.0, 3.0), Z(0.5, 10.0);
    for (const Surface& s : {Surface(SphereSurface{1.5}), Surface(CylinderSurface{0.7})}) {
        for (const double n : {0.3, -0.7, 1.0, -2.0, 4.5}) {
            Projection P;
            P.surface = s;
            P.n = {n, n, n, n};
            for (int k = 0; k < 100; ++k) {
                const Vec2 sk(U(rng), U(rng));
                const double z = Z(rng);
                const double expected = std::pow(z / surfaceDepthAt(s, sk, z), n);
                EXPECT_NEAR(P.g(sk, z), expected, 1e-13 * expected);
                EXPECT_NEAR(P.logG(sk, z), std::log(expected), 1e-13 * (1.0 + std::abs(std::log(expected))));
                const Vec3 p = P.unskew(sk, z);
                EXPECT_LT(glm::length(P.forward(p) - expected * sk), 1e-13 * (1.0 + glm::length(expected * sk)));
                EXPECT_EQ(P.forwardAt(P.depthTerms(z), p), P.forward(p));
            }
        }
    }
}
