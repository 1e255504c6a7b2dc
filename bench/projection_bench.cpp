// Nanoseconds per call of the projection model (docs/projection.md): the forward transform
// T, the inverse T_z^-1 and det J, on each surface kind (plane, sphere, cylinder,
// bezier), once as a central projection (n = -1, C = 0, where the plane, sphere
// and cylinder have closed-form inverses) and once with a general n(z) and C(z)
// (n = [1, 0, -1, -1], C = [[0,0],[0.3,0],[0.9,0.4],[1.8,1.0]]), which takes the
// 1D Newton solve. Each iteration runs 256 different eye points in the field of
// view, so branch prediction cannot learn one input; `ns_per_call` is the time of
// one call (shown with an SI prefix: 25n = 25 ns).
#include "cezanne/projection/projection.h"

#include <benchmark/benchmark.h>

#include <cstdint>
#include <string>
#include <vector>

namespace {

using cz::Vec2;
using cz::Vec3;

enum class Kind { Plane, Sphere, Cylinder, Bezier };

constexpr int kPoints = 256;
constexpr double kL = 8.0, kHalfA = 0.5, kHalfB = 0.4;

cz::Projection makeProjection(Kind kind, bool general) {
    cz::Projection p;
    p.zNear = 2.0, p.zFar = 20.0;
    switch (kind) {
    case Kind::Plane: p.surface = cz::PlaneSurface{kL}; break;
    case Kind::Sphere: p.surface = cz::SphereSurface{kL}; break;
    case Kind::Cylinder: p.surface = cz::CylinderSurface{kL}; break;
    case Kind::Bezier: {
        cz::BezierSurface b;
        const double d[4][4] = {{1.2, 1.0, 1.0, 1.2}, {1.0, 0.8, 0.8, 1.0},
                                {1.0, 0.8, 0.8, 1.0}, {1.2, 1.0, 1.0, 1.2}};
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) b.depths[size_t(j)][size_t(i)] = kL * d[j][i];
        b.halfA = kHalfA, b.halfB = kHalfB;
        p.surface = b;
        break;
    }
    }
    if (general) {
        p.n = {1.0, 0.0, -1.0, -1.0};
        p.C = {Vec2(0, 0), Vec2(0.3, 0), Vec2(0.9, 0.4), Vec2(1.8, 1.0)};
    }
    return p;
}

// Eye points spread over the field of view and the depth range (a fixed LCG).
std::vector<Vec3> eyePoints() {
    std::vector<Vec3> pts;
    uint64_t state = 0x9E3779B97F4A7C15ull;
    auto next = [&] {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return double(state >> 11) / double(1ull << 53);
    };
    for (int k = 0; k < kPoints; ++k) {
        const double z = 2.0 + 18.0 * next();
        const double a = (2.0 * next() - 1.0) * 0.9 * kHalfA, b = (2.0 * next() - 1.0) * 0.9 * kHalfB;
        pts.emplace_back(z * std::tan(a), z * std::tan(b), z);
    }
    return pts;
}

// Every benchmark has the same counters (the CSV reporter needs that):
// `valid_fraction` is the share of finite images (forward), of inverses found
// (inverse), of points where det J > 0 (detJ).
void perCall(benchmark::State& state, long valid) {
    state.SetItemsProcessed(int64_t(state.iterations()) * kPoints);
    state.counters["ns_per_call"] = benchmark::Counter(
        kPoints, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
    state.counters["valid_fraction"] = double(valid) / double(state.iterations() * kPoints);
}

void forward(benchmark::State& state, Kind kind, bool general) {
    const cz::Projection p = makeProjection(kind, general);
    const std::vector<Vec3> pts = eyePoints();
    long valid = 0;
    for (auto _ : state)
        for (const Vec3& q : pts) {
            Vec2 X = p.forward(q);
            valid += cz::isFinite(X);
            benchmark::DoNotOptimize(X);
        }
    perCall(state, valid);
}

void inverse(benchmark::State& state, Kind kind, bool general) {
    const cz::Projection p = makeProjection(kind, general);
    const std::vector<Vec3> pts = eyePoints();
    std::vector<Vec2> X;
    for (const Vec3& q : pts) X.push_back(p.forward(q));
    long ok = 0;
    for (auto _ : state)
        for (int k = 0; k < kPoints; ++k) {
            cz::Inverse inv = p.inverse(X[size_t(k)], pts[size_t(k)].z);
            ok += inv.ok();
            benchmark::DoNotOptimize(inv);
        }
    perCall(state, ok);
}

void detJ(benchmark::State& state, Kind kind, bool general) {
    const cz::Projection p = makeProjection(kind, general);
    const std::vector<Vec3> pts = eyePoints();
    std::vector<Vec2> s;
    for (const Vec3& q : pts) s.push_back(p.skew(q));
    long valid = 0;
    for (auto _ : state)
        for (int k = 0; k < kPoints; ++k) {
            double d = p.detJ(s[size_t(k)], pts[size_t(k)].z);
            valid += d > 0.0;
            benchmark::DoNotOptimize(d);
        }
    perCall(state, valid);
}

}  // namespace

#define CZ_PROJECTION_BENCH(fn)                                                  \
    BENCHMARK_CAPTURE(fn, plane_central, Kind::Plane, false);                    \
    BENCHMARK_CAPTURE(fn, plane_general, Kind::Plane, true);                     \
    BENCHMARK_CAPTURE(fn, sphere_central, Kind::Sphere, false);                  \
    BENCHMARK_CAPTURE(fn, sphere_general, Kind::Sphere, true);                   \
    BENCHMARK_CAPTURE(fn, cylinder_central, Kind::Cylinder, false);              \
    BENCHMARK_CAPTURE(fn, cylinder_general, Kind::Cylinder, true);               \
    BENCHMARK_CAPTURE(fn, bezier_central, Kind::Bezier, false);                  \
    BENCHMARK_CAPTURE(fn, bezier_general, Kind::Bezier, true)

CZ_PROJECTION_BENCH(forward);
CZ_PROJECTION_BENCH(inverse);
CZ_PROJECTION_BENCH(detJ);
