// The tracer kernel's shared pieces: the one chord test (quarter points where the
// midpoint holds), the one hit-acceptance test, and the hit-loss counts.
#include "cezanne/bench/hit_loss.h"
#include "cezanne/scene/parse.h"
#include "cezanne/trace/plan_cache.h"
#include "cezanne/trace/render.h"
#include "cezanne/trace/warped_ray.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace cz;

namespace {

// A 100 x 100 pixel window over [-1, 1]^2: 50 pixels a screen unit.
PixelMetric metric100() { return PixelMetric(Window{-1.0, 1.0, -1.0, 1.0}, 100, 100); }

}  // namespace

// A sphere and a box under a bent projection on a curved surface (tile plans).
static const char* kBentScene = R"([image]
width = 64
height = 48
[camera]
eye = [0, 0, 0]
look_at = [0, 0, -5]
fov = 40
[[object]]
shape = "sphere"
center = [0.6, 0.3, -5]
radius = 1.1
[[object]]
shape = "box"
min = [-3, -2, -9]
max = [-1, 0, -7]
[[projection]]
preset = "spherical"
n = [1, 0, -1, -1]
)";

static bool sameBytes(const Image& a, const Image& b) {
    return a.pixels.size() == b.pixels.size() &&
           std::memcmp(a.pixels.data(), b.pixels.data(), a.pixels.size() * sizeof(Pixel)) == 0;
}

// An image that bends one way and then the other (an inflection): its midpoint
// lands on X and its quarter points do not. The midpoint alone passes it; the
// chord test, with the quarter points, does not, unless told the chord cannot
// reach the geometry (`all` false).
TEST(Kernel, ChordTestChecksTheQuarterPointsWhereTheMidpointHolds) {
    const PixelMetric m = metric100();
    const Vec3 a(0.0, 0.0, 1.0), b(0.0, 0.0, 2.0);
    const Vec2 X(0.0);
    // T(p) off X by sin(2 pi f) pixels along x, f the fraction along the chord.
    int calls = 0;
    auto forwardAt = [&](size_t c, const Vec3& p) {
        ++calls;
        const double f = p.z - 1.0;
        EXPECT_DOUBLE_EQ(f, kChordChecks[c]);
        return Vec2(std::sin(2.0 * M_PI * f) / 50.0, 0.0);
    };
    EXPECT_GT(chordError(a, b, X, m, 0.05, forwardAt), 0.05);
    EXPECT_EQ(calls, 2);  // stops at the first point over tol
    calls = 0;
    EXPECT_LE(chordError(a, b, X, m, 0.05, forwardAt, false), 0.05);
    EXPECT_EQ(calls, 1);
    // Within tol everywhere: every check point measured.
    calls = 0;
    auto near = [&](size_t, const Vec3& p) {
        ++calls;
        return Vec2(0.01 * std::sin(2.0 * M_PI * (p.z - 1.0)) / 50.0, 0.0);
    };
    EXPECT_NEAR(chordError(a, b, X, m, 0.05, near), 0.01, 1e-12);
    EXPECT_EQ(calls, int(kChordChecks.size()));
    // The depths it measures at are the chord's own.
    const auto z = chordCheckDepths(1.0, 2.0);
    for (size_t c = 0; c < z.size(); ++c) EXPECT_DOUBLE_EQ(z[c], 1.0 + kChordChecks[c]);
}

// The acceptance test: the hit point on the chord, its residual through T, a
// known residual used as given, and NaN never accepted.
TEST(Kernel, HitTestAcceptsWithinTolOnly) {
    const PixelMetric m = metric100();
    Projection proj;  // perspective: T(p) = (x, y) / z
    const Vec3 a(0.1, 0.0, 1.0), b(0.2, 0.0, 2.0);
    const HitTest t = testHit(proj, m, Vec2(0.1, 0.0), a, b, 0.5f, 0.05);
    EXPECT_NEAR(t.p.x, 0.15, 1e-12);
    EXPECT_NEAR(t.p.z, 1.5, 1e-12);
    EXPECT_NEAR(t.residual, 0.0, 1e-9);
    EXPECT_TRUE(t.accepted);
    const HitTest off = testHit(proj, m, Vec2(0.102, 0.0), a, b, 0.5f, 0.05);  // 0.1 px off
    EXPECT_NEAR(off.residual, 0.1, 1e-9);
    EXPECT_FALSE(off.accepted);
    EXPECT_TRUE(testHit(proj, m, Vec2(0.102, 0.0), a, b, 0.5f, 0.05, 0.01).accepted);  // known residual
    EXPECT_FALSE(testHit(proj, m, Vec2(std::nan(""), 0.0), a, b, 0.5f, 0.05).accepted);
}

// Lost and gained hits, interior (every in-image neighbour the same object in
// the reference) and at silhouettes.
TEST(Kernel, HitLossCountsLostAndGainedByNeighbourhood) {
    Image ref(5, 5), img(5, 5);
    for (int j = 0; j < 5; ++j)
        for (int i = 0; i < 4; ++i) ref.pixels[size_t(j * 5 + i)].objectId = 0;  // column 4 misses
    for (auto& p : ref.pixels) p.instanceId = p.objectId >= 0 ? 0.0f : -1.0f;
    img = ref;
    img.pixels[size_t(2 * 5 + 1)].objectId = -1;  // interior loss
    img.pixels[size_t(0 * 5 + 3)].objectId = -1;  // silhouette loss (next to column 4)
    img.pixels[size_t(4 * 5 + 4)].objectId = 0;   // silhouette gain
    img.pixels[size_t(4 * 5 + 4)].instanceId = 0;
    img.pixels[size_t(4 * 5 + 0)].instanceId = 1;  // another copy: another object
    const HitLoss h = compareHits(img, ref);
    EXPECT_EQ(h.refHits, 20);
    EXPECT_EQ(h.hits, 19);
    EXPECT_EQ(h.lostInterior, 1);
    EXPECT_EQ(h.lostSilhouette, 1);
    EXPECT_EQ(h.gainedInterior, 0);
    EXPECT_EQ(h.gainedSilhouette, 1);
    EXPECT_EQ(h.otherInterior, 1);  // (0, 4): its in-image neighbours are all object 0
    EXPECT_EQ(h.otherSilhouette, 0);
}

// Tile plans kept across renders: the second render takes every tile's plans
// from the cache and draws the same bytes as a render without it; a change of
// tol (or of the projection) drops them and plans afresh.
TEST(Kernel, PlanCacheReusesPlansWhileTheProjectionStays) {
    const Scene scene = parseScene(kBentScene, "bent.toml", ".");
    ResolvedScene rs = resolveScene(scene);
    const EmbreeScene embree(rs);
    RenderSettings set;
    set.quiet = true;
    const Image plain = renderImage(rs, embree, set, nullptr);
    PlanCache cache;
    set.planCache = &cache;
    const int tiles = tileGrid(rs, set).count();
    const Image first = renderImage(rs, embree, set, nullptr);
    EXPECT_EQ(cache.plannedTiles(), size_t(tiles));
    EXPECT_EQ(cache.reusedTiles(), 0);
    const Image second = renderImage(rs, embree, set, nullptr);
    EXPECT_EQ(cache.reusedTiles(), tiles);
    EXPECT_TRUE(sameBytes(plain, first));
    EXPECT_TRUE(sameBytes(plain, second));
    // Another tol: other plans.
    set.ray.tol = 0.2;
    const Image coarse = renderImage(rs, embree, set, nullptr);
    EXPECT_EQ(cache.reusedTiles(), 0);
    set.planCache = nullptr;
    EXPECT_TRUE(sameBytes(coarse, renderImage(rs, embree, set, nullptr)));
    // Another projection (n), same everything else: replanned too.
    set.planCache = &cache;
    set.ray.tol = 0.05;
    renderImage(rs, embree, set, nullptr);
    rs.projections[0].model.n[0] = 0.5;
    const Image other = renderImage(rs, embree, set, nullptr);
    EXPECT_EQ(cache.reusedTiles(), 0);
    set.planCache = nullptr;
    EXPECT_TRUE(sameBytes(other, renderImage(rs, embree, set, nullptr)));
    cache.clear();
    EXPECT_EQ(cache.plannedTiles(), 0u);
}
