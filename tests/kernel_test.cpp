// The tracer kernel's shared pieces: the one chord test (quarter points where the
// midpoint holds) and the chord's shift, the one hit-acceptance test, and the
// hit-loss counts.
#include "cezanne/bench/bare_embree.h"
#include "cezanne/bench/bench_scenes.h"
#include "cezanne/bench/hit_loss.h"
#include "cezanne/bench/measure.h"
#include "cezanne/scene/parse.h"
#include "cezanne/trace/plan_cache.h"
#include "cezanne/trace/render.h"
#include "cezanne/trace/tile_plan.h"
#include "cezanne/trace/warped_ray.h"

#include <gtest/gtest.h>

#include <fstream>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <utility>
#include <vector>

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

// The default scene's projection (a sphere surface, n from 0.8 to -1) at
// 160x120, and its warped rays' curve points (the chord tests below).
struct DefaultRays {
    ResolvedScene rs;
    PixelMetric metric;
    DefaultRays() {
        Scene scene = loadScene(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "default.toml");
        scene.image.width = 160;
        scene.image.height = 120;
        rs = resolveScene(scene);
        metric = PixelMetric(rs.window, rs.width, rs.height);
    }
    const Projection& proj() const { return rs.projections[0].model; }
    Vec2 X(int i, int j) const { return rs.window.screenPoint(i + 0.5, j + 0.5, rs.width, rs.height); }
};

// The chord's shift centres its error: a chord between two points of a curve
// lands off X on one side all along (inside the bend); shifted by chordShift,
// at 33 points along it, its mean error is under a tenth of what it was and
// its largest error at most 0.7 of what it was (2/3 for a parabola).
TEST(Kernel, ChordShiftCentresTheChordsError) {
    const DefaultRays d;
    const Projection& proj = d.proj();
    int chords = 0;
    for (int j = 5; j < 120; j += 22)
        for (int i = 3; i < 160; i += 31)
            for (const double za : {4.0, 8.0, 12.0}) {
                const Vec2 X = d.X(i, j);
                const double zb = za * 1.05;
                const Inverse ia = proj.inverse(X, za), ib = proj.inverse(X, zb);
                if (!ia.ok() || !ib.ok()) continue;
                const Vec3 a = ia.p, b = ib.p;
                Vec2 mean(kInf);
                const double err = chordError(proj, a, b, X, d.metric, kInf, true, &mean);
                ASSERT_TRUE(isFinite(mean));
                if (err < 1e-4) continue;  // too straight to tell
                const ChordShifts s = chordShifts(proj, X, a, b, mean);
                Vec2 before(0.0), after(0.0);
                double maxBefore = 0.0, maxAfter = 0.0;
                for (int k = 0; k <= 32; ++k) {
                    const double t = k / 32.0;
                    const Vec2 e0 = proj.forward(a + t * (b - a)) - X;
                    const Vec2 e1 = proj.forward((a + s.a) + t * ((b + s.b) - (a + s.a))) - X;
                    before += e0 / 33.0, after += e1 / 33.0;
                    maxBefore = std::max(maxBefore, d.metric.pixels(e0));
                    maxAfter = std::max(maxAfter, d.metric.pixels(e1));
                }
                EXPECT_LT(d.metric.pixels(after), 0.1 * d.metric.pixels(before)) << i << "," << j << " z " << za;
                EXPECT_LE(maxAfter, 0.7 * maxBefore) << i << "," << j << " z " << za;
                ++chords;
            }
    EXPECT_GT(chords, 50);
}

// The lean path's Jacobian from a depth's terms is the projection's own, to the
// bit (the chord shift takes either).
TEST(Kernel, JacobianAtIsTheJacobian) {
    const DefaultRays d;
    const Projection& proj = d.proj();
    for (const double z : {3.0, 7.5, 12.0})
        for (int k = 0; k < 9; ++k) {
            const Vec2 s(-1.5 + 0.4 * k, 0.7 - 0.2 * k);
            const Mat2 a = proj.jacobianAt(proj.depthTerms(z), s), b = proj.jacobian(s, z);
            for (int c = 0; c < 2; ++c)
                for (int r = 0; r < 2; ++r) EXPECT_EQ(a[c][r], b[c][r]) << z << " " << k;
        }
}

// On a point of a curve, g read off the half-line gives the same Jacobian to
// within the point's own miss: here exact inverses, so to rounding; and one
// that misses by 1e-4 of |X - C| moves J by no more than about that.
TEST(Kernel, JacobianOnCurveIsTheJacobian) {
    const DefaultRays d;
    const Projection& proj = d.proj();
    int compared = 0;
    for (const double z : {3.0, 7.5, 12.0})
        for (int k = 0; k < 9; ++k) {
            const Vec2 X(-0.8 + 0.2 * k, 0.5 - 0.12 * k);
            const Inverse inv = proj.inverse(X, z);
            if (!inv.ok()) continue;
            const Projection::DepthTerms t = proj.depthTerms(z);
            const Mat2 a = proj.jacobianOnCurve(t, X, inv.s), b = proj.jacobianAt(t, inv.s);
            const Mat2 off = proj.jacobianOnCurve(t, t.c + (1.0 + 1e-4) * (X - t.c), inv.s);
            const Mat2 at = proj.jacobianOnCurve(X, inv.s, z);  // without the terms: the same bits
            const double scale = std::abs(b[0][0]) + std::abs(b[1][1]);
            for (int c = 0; c < 2; ++c)
                for (int r = 0; r < 2; ++r) {
                    EXPECT_NEAR(a[c][r], b[c][r], 1e-10 * scale) << z << " " << k;
                    EXPECT_NEAR(off[c][r], b[c][r], 2e-4 * scale) << z << " " << k;
                    EXPECT_EQ(at[c][r], a[c][r]) << z << " " << k;
                }
            ++compared;
        }
    EXPECT_GT(compared, 20);
}

// Shifted chords join: where a walk's chord goes on from the one it traced
// last (the same depth), it starts where that one ended, so that no surface
// slips between them (6 interior floor pixels of the default scene at 640x480
// were lost when each chord took its own shift at both ends).
TEST(Kernel, ShiftedChordsJoin) {
    const DefaultRays d;
    WarpedRaySettings set;
    EyeBox box;  // no bounds: every chord is traced
    long joins = 0;
    for (int j = 2; j < 120; j += 13)
        for (int i = 1; i < 160; i += 17) {
            const Vec2 X = d.X(i, j);
            std::vector<std::pair<Vec3, Vec3>> segs;
            auto intersect = [&](const Vec3& org, const Vec3& dir, SegmentHit&) {
                segs.push_back({org, org + dir});
                return false;
            };
            auto near = [](const Vec3&, double) { return true; };
            traceWarpedRay(d.proj(), X, 2.0, 20.0, box, d.metric, set, intersect, near);
            for (size_t k = 1; k < segs.size(); ++k) {
                if (segs[k].first.z != segs[k - 1].second.z) continue;
                ++joins;
                EXPECT_EQ(segs[k].first.x, segs[k - 1].second.x) << i << "," << j << " chord " << k;
                EXPECT_EQ(segs[k].first.y, segs[k - 1].second.y) << i << "," << j << " chord " << k;
            }
        }
    EXPECT_GT(joins, 500);
}

// No bias at silhouettes: against a tol-0.002 reference, the default tol loses
// no interior hit and no more silhouette pixels than it gains. Unshifted chords
// lost 3 silhouette pixels and gained none on the inverse scene (its hyperbolas'
// chords all land outward, so the floor's far edges drew inward) and 1 to 0 on
// the concave Bezier surface.
TEST(Kernel, SilhouettesLoseNoMoreThanTheyGain) {
    for (const char* name : {"inverse.toml", "bezier-concave.toml"}) {
        RenderSettings set;
        const HitLoss h =
            hitLoss(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "validation" / name, 0, 0, set, 0.002);
        EXPECT_GT(h.refHits, 1000) << name;
        EXPECT_EQ(h.lostInterior, 0) << name;
        EXPECT_LE(h.lostSilhouette, h.gainedSilhouette) << name;
    }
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

// Straight rays on a plane: a tile planning marks as chordsMeet (its near ends
// in the box across the view) holds no ray whose chord is clear of the box, so
// traceStraight may skip the test; and a ray whose own near end lies so
// (insideAcross) is not clear either. The scene's objects leave tiles of both
// kinds, and rays clear of the box.
TEST(Kernel, ChordsThatMeetTheBoxAreNotClearOfIt) {
    static const char* kScene = R"([image]
width = 96
height = 64
[camera]
eye = [0, 0, 0]
look_at = [0, 0, -5]
fov = 50
[[object]]
shape = "sphere"
center = [0.4, 0.2, -6]
radius = 1.5
[[object]]
shape = "box"
min = [-2.5, -1.5, -8]
max = [-0.5, 0.5, -7]
)";
    const Scene scene = parseScene(kScene, "meet.toml", ".");
    const ResolvedScene rs = resolveScene(scene);
    const EmbreeScene embree(rs);
    RenderSettings set;
    set.quiet = true;
    const RenderContext ctx(rs, embree, set);
    const Projection& proj = rs.projections[0].model;
    const double z0 = ctx.ranges[0][0], z1 = ctx.ranges[0][1];
    int meetTiles = 0, otherTiles = 0;
    long clearRays = 0, insideRays = 0;
    TilePlans plans;
    std::vector<Sample> samples;
    for (int tile = 0; tile < ctx.grid.count(); ++tile) {
        const TileRect t{ctx.grid.x0(tile), ctx.grid.x0(tile) + ctx.grid.tileWidth(tile), ctx.grid.y0(tile),
                         ctx.grid.y0(tile) + ctx.grid.tileHeight(tile)};
        planTileShares(ctx, t, plans);
        if (plans.share[0] == Share::Culled) continue;
        const bool meet = plans.chordsMeet[0];
        (meet ? meetTiles : otherTiles)++;
        const NearEnds nearEnds(ctx, plans, 0);
        ASSERT_TRUE(nearEnds.plane());
        tileSamples(ctx, t, samples);
        for (const Sample& sm : samples) {
            const Inverse a = nearEnds(sm.X, sm.inTile);
            ASSERT_TRUE(a.ok());
            const Vec3 b = proj.alongStraightRayScaled(a, proj.straightScale(z0, z1), z1).p;
            const bool clear = chordClear(ctx.bounds[0], a.p, b);
            clearRays += clear;
            if (meet) {
                EXPECT_FALSE(clear) << "tile " << tile;
            }
            if (insideAcross(ctx.bounds[0], a.p, a.p)) {
                ++insideRays;
                EXPECT_FALSE(clear) << "tile " << tile;
            }
        }
    }
    EXPECT_GT(meetTiles, 0);
    EXPECT_GT(otherTiles, 0);
    EXPECT_GT(clearRays, 0);
    EXPECT_GT(insideRays, 0);
}

// The bench's bare loop that writes the G-buffer writes what the tracer's
// visibility render writes, pixel for pixel: the honest limit it stands for.
TEST(Kernel, BareGBufferLoopWritesWhatTheRenderWrites) {
    auto w = BenchWorld::make(makeBenchScene("still-life", 160, 120));
    RenderSettings set;
    set.ray.tol = 0.05;
    set.shade = false;
    set.quiet = true;
    const Image vis = renderImage(w->rs, *w->embree, set, nullptr);
    const auto range = w->embree->subsetDepthRange(0);
    Image bare;
    const BareTrace t =
        traceBareGBuffer(w->rs, *w->embree, std::max(range[0], w->rs.nearClip), range[1], bare);
    ASSERT_EQ(bare.pixels.size(), vis.pixels.size());
    long hits = 0, same = 0;
    for (size_t k = 0; k < vis.pixels.size(); ++k) {
        const Pixel &a = vis.pixels[k], &b = bare.pixels[k];
        if (a.objectId != b.objectId || a.instanceId != b.instanceId) continue;
        ++same;
        EXPECT_EQ(a.a, b.a);
        EXPECT_EQ(a.r, b.r);
        if (a.objectId < 0) continue;
        ++hits;
        EXPECT_NEAR(a.z, b.z, 1e-4 * std::abs(a.z));
        EXPECT_NEAR(a.px, b.px, 1e-3) << k;
        EXPECT_NEAR(a.nx, b.nx, 1e-4) << k;
        EXPECT_NEAR(a.ny, b.ny, 1e-4) << k;
        EXPECT_NEAR(a.nz, b.nz, 1e-4) << k;
        EXPECT_LT(b.residual, 1e-6);
        EXPECT_EQ(a.projectionId, b.projectionId);
    }
    EXPECT_GT(hits, long(vis.pixels.size()) / 2);
    EXPECT_GE(t.hits, hits);
    EXPECT_GE(double(same), 0.999 * double(vis.pixels.size()));
}

// The fold scene at its own size (96x72): a cylinder with n = -2, where the
// curves of the rays off its axis end at a fold before the far depth.
// (The resolved scene keeps pointers into the scene.)
struct FoldScene {
    Scene scene = loadScene(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "validation" / "fold.toml");
    ResolvedScene rs = resolveScene(scene);
    // At `scale` times its own size.
    explicit FoldScene(int scale = 1) {
        if (scale == 1) return;
        scene.image.width *= scale, scene.image.height *= scale;
        rs = resolveScene(scene);
    }
};

// The fold scene with what the tests of its cut blocks share: its Embree scene,
// depth range and box, the point query, and screen points.
struct FoldBlocks {
    struct Near {
        const EmbreeScene* es;
        bool operator()(const Vec3& c, double r) const { return es->anyWithin(0, c, r); }
    };
    FoldScene fold;
    EmbreeScene es{fold.rs};
    const Projection& model = fold.rs.projections[0].model;
    int W = fold.rs.width, H = fold.rs.height;
    PixelMetric metric{fold.rs.window, W, H};
    WarpedRaySettings set;
    double z0 = std::max(es.subsetDepthRange(0)[0], fold.rs.nearClip), z1 = es.subsetDepthRange(0)[1];
    EyeBox box{es.subsetBounds(0)[0], es.subsetBounds(0)[1], &es.subsetCells(0)};
    Near near{&es};
    Vec2 X(double i, double j) const { return fold.rs.window.screenPoint(i, j, W, H); }
    // The corners of the 16-pixel block at (bi, bj), in planTile's order.
    std::array<Vec2, 4> corners(int bi, int bj) const {
        return {X(bi, bj), X(bi + 16, bj), X(bi, bj + 16), X(bi + 16, bj + 16)};
    }
};

// A block whose bundle meets a fold gets a plan up to the nearest fold end its
// bundle sees (planTile's walkFrom), where it used to get none: trusted slabs
// only, all short of walkFrom, and every ray of the block still has its curve
// there, so that it can walk on from it.
TEST(Kernel, FoldBlocksArePlannedUpToTheNearestFoldEnd) {
    const FoldBlocks f;
    ASSERT_TRUE(f.model.curvesMonotone());
    int cut = 0, slabs = 0;
    for (int bj = 0; bj < f.H; bj += 16)
        for (int bi = 0; bi < f.W; bi += 16) {
            const auto corners = f.corners(bi, bj);
            std::vector<PlannedSlab> plan, walked;
            double walkFrom = 0.0;
            ASSERT_TRUE(planTile(f.model, corners, f.z0, f.z1, f.box, f.metric, f.set, f.near, plan, &walkFrom));
            if (!(walkFrom < f.z1)) continue;
            ++cut;
            // Without walkFrom a fold block gets no plan (its rays walk from f.z0).
            EXPECT_FALSE(planTile(f.model, corners, f.z0, f.z1, f.box, f.metric, f.set, f.near, walked));
            EXPECT_GT(walkFrom, f.z0);
            for (const PlannedSlab& ps : plan) {
                EXPECT_TRUE(ps.trusted);
                EXPECT_LE(ps.zb, walkFrom);
                ++slabs;
            }
            for (int a = 0; a <= 8; ++a)
                for (int c = 0; c <= 8; ++c)
                    EXPECT_TRUE(f.model.inverse(f.X(bi + 2 * a, bj + 2 * c), walkFrom).ok()) << bi << "," << bj;
        }
    EXPECT_GE(cut, 24);  // of the 30 blocks (all 30 now)
    EXPECT_GT(slabs, 0);
}

// A planned fold block flags the pixels the walk flags, and draws the same
// objects: the fold scene rendered with plans against every ray walking on its
// own (planTiles off). The lean chords are not the walk's, so a silhouette
// pixel or two may differ.
TEST(Kernel, FoldPlansFlagThePixelsTheWalkFlags) {
    const FoldScene fold;
    const ResolvedScene& rs = fold.rs;
    const EmbreeScene es(rs);
    RenderSettings set;
    set.quiet = true;
    RenderStats planned, walked;
    const Image a = renderImage(rs, es, set, &planned);
    set.planTiles = false;
    const Image w = renderImage(rs, es, set, &walked);
    ASSERT_EQ(a.pixels.size(), w.pixels.size());
    EXPECT_GT(walked.foldPixels, 1000);
    EXPECT_EQ(planned.foldPixels, walked.foldPixels);
    EXPECT_LT(planned.walkedRays, walked.walkedRays);
    int flagDiff = 0, idDiff = 0;
    for (size_t k = 0; k < a.pixels.size(); ++k) {
        flagDiff += (int(a.pixels[k].flags) & kFlagFold) != (int(w.pixels[k].flags) & kFlagFold);
        idDiff += a.pixels[k].objectId != w.pixels[k].objectId;
    }
    EXPECT_EQ(flagDiff, 0);
    EXPECT_LE(idDiff, 3);
    for (const Pixel& px : a.pixels) ASSERT_FALSE(std::isnan(px.z) || std::isnan(px.r)) << "NaN";
}

// At twice its size, where some lean rays cannot take a slab before the plan's
// cut and walk on from that slab: every pixel the walk hits whose 8 neighbours
// show the same object is hit in the planned render too (a ray that walked on
// from before the cut was once ended by the block's test of the tails past it:
// 2 such pixels lost).
TEST(Kernel, FoldPlansLoseNoInteriorHit) {
    const FoldScene fold(2);
    const ResolvedScene& rs = fold.rs;
    const EmbreeScene es(rs);
    RenderSettings set;
    set.quiet = true;
    const Image a = renderImage(rs, es, set, nullptr);
    set.planTiles = false;
    const Image w = renderImage(rs, es, set, nullptr);
    const int W = rs.width, H = rs.height;
    int interior = 0, lost = 0;
    for (int j = 1; j + 1 < H; ++j)
        for (int i = 1; i + 1 < W; ++i) {
            const auto id = w.pixels[size_t(j) * W + i].objectId;
            bool same = id >= 0;
            for (int dj = -1; dj <= 1 && same; ++dj)
                for (int di = -1; di <= 1; ++di) same &= w.pixels[size_t(j + dj) * W + i + di].objectId == id;
            if (!same) continue;
            ++interior;
            lost += a.pixels[size_t(j) * W + i].objectId < 0;
        }
    EXPECT_GT(interior, 1000);
    EXPECT_EQ(lost, 0);
}

// A ray picked up past a plan cut at a fold whose walk foldTailClear says ends
// at once gets from the walk just that: a miss flagged as a fold, no chord.
// Every ray of the fold scene's cut blocks, picked up at its block's walkFrom.
TEST(Kernel, FoldTailClearIsTheWalksOwnEnd) {
    const FoldBlocks f;
    auto intersect = [&](const Vec3& o, const Vec3& d, SegmentHit& h) {
        return f.es.intersect(0, o, d, 0.0f, 1.0f + f.set.chordOverlap, h);
    };
    int clear = 0, walked = 0;
    for (int bj = 0; bj < f.H; bj += 16)
        for (int bi = 0; bi < f.W; bi += 16) {
            const auto corners = f.corners(bi, bj);
            std::vector<PlannedSlab> plan;
            double walkFrom = f.z1;
            if (!planTile(f.model, corners, f.z0, f.z1, f.box, f.metric, f.set, f.near, plan, &walkFrom) || !(walkFrom < f.z1)) continue;
            for (int j = bj; j < std::min(bj + 16, f.H); ++j)
                for (int i = bi; i < std::min(bi + 16, f.W); ++i) {
                    const Vec2 x = f.X(i + 0.5, j + 0.5);
                    const WarpedRayHit h = traceWarpedRay(f.model, x, walkFrom, f.z1, f.box, f.metric, f.set, intersect, f.near);
                    if (!foldTailClear(f.model, x, walkFrom, f.z1, f.box)) {
                        ++walked;
                        continue;
                    }
                    ++clear;
                    EXPECT_FALSE(h.hit) << i << "," << j;
                    EXPECT_EQ(h.flags, unsigned(kFlagFold)) << i << "," << j;
                    EXPECT_EQ(h.chords, 0) << i << "," << j;
                }
        }
    EXPECT_GT(clear, 1000);
    EXPECT_GT(walked, 0);
}

// On a surface whose curves are not monotone (the fold scene's cylinder made a
// Bezier patch) the box of a tail's ends does not hold the tail, and the walker
// does not test it; so foldTailClear, the walk's first steps, says no walk
// ends at once there, for every ray, though many such tails fold in empty
// space (a lean ray that could not take a slab walks on through it on any
// curved surface).
TEST(Kernel, FoldTailClearNeedsMonotoneCurves) {
    std::ifstream in(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "validation" / "fold.toml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string cylinder = "surface = { kind = \"cylinder\" }";
    ASSERT_NE(text.find(cylinder), std::string::npos);
    text.replace(text.find(cylinder), cylinder.size(),
                 "surface = { kind = \"bezier\", depths = [[1,6,6,1],[1,6,6,1],[1,6,6,1],[1,6,6,1]] }");
    const Scene scene = parseScene(text, "fold-bezier.toml", ".");
    const ResolvedScene rs = resolveScene(scene);
    const EmbreeScene es(rs);
    const Projection& model = rs.projections[0].model;
    ASSERT_FALSE(model.curvesMonotone());
    const auto range = es.subsetDepthRange(0);
    const double z0 = std::max(range[0], rs.nearClip), z1 = range[1];
    const auto b = es.subsetBounds(0);
    const EyeBox box{b[0], b[1], &es.subsetCells(0)};
    int folding = 0;
    for (int j = 0; j < rs.height; j += 2)
        for (int i = 0; i < rs.width; i += 2) {
            const Vec2 x = rs.window.screenPoint(i + 0.5, j + 0.5, rs.width, rs.height);
            // From the last of 64 depths before the curve folds, where the
            // fold's end is near enough for foldDepth's Newton.
            double za = std::numeric_limits<double>::quiet_NaN();
            for (int k = 0; k <= 64; ++k) {
                const double z = z0 * std::pow(z1 / z0, k / 64.0);
                const Inverse q = model.inverse(x, z);
                if (q.status == InverseStatus::Fold) break;
                if (q.ok()) za = z;
            }
            if (!std::isfinite(za)) continue;
            const Inverse a = model.inverse(x, za);
            folding += std::isfinite(foldProbeNear(model, x, a.s, za, z1));
            EXPECT_FALSE(foldTailClear(model, x, za, z1, box)) << i << "," << j;
        }
    EXPECT_GT(folding, 100);
}

// The box of a cut block's tails (foldTailsBox) holds every tail that
// foldTailClear would test: for every ray of the fold scene's cut blocks whose
// curve folds before the far depth, its points at walkFrom and at the near
// probe exist and lie in the box. Where the box is clear (foldTailsClear),
// each such ray's own test agrees that its walk ends at once.
TEST(Kernel, FoldTailsBoxHoldsEveryTail) {
    const FoldBlocks f;
    int boxes = 0, clearBlocks = 0, tails = 0, cleared = 0;
    for (int bj = 0; bj < f.H; bj += 16)
        for (int bi = 0; bi < f.W; bi += 16) {
            const auto corners = f.corners(bi, bj);
            std::vector<PlannedSlab> plan;
            double walkFrom = f.z1;
            if (!planTile(f.model, corners, f.z0, f.z1, f.box, f.metric, f.set, f.near, plan, &walkFrom) || !(walkFrom < f.z1)) continue;
            Vec3 lo, hi;
            if (!foldTailsBox(f.model, corners, walkFrom, f.z1, lo, hi)) continue;
            ++boxes;
            const bool clear = foldTailsClear(f.model, corners, walkFrom, f.z1, f.box);
            clearBlocks += clear;
            for (int j = 0; j <= 32; ++j)
                for (int i = 0; i <= 32; ++i) {
                    const Vec2 x = f.X(bi + 0.5 * i, bj + 0.5 * j);
                    const double zg = foldProbeNear(f.model, x, x, walkFrom, f.z1);
                    if (!std::isfinite(zg)) continue;
                    ++tails;
                    const Inverse a = f.model.inverse(x, walkFrom), g = f.model.inverse(x, zg);
                    ASSERT_TRUE(a.ok() && g.ok()) << bi << "," << bj << ": " << i << "," << j;
                    for (const Vec3& q : {a.p, g.p})
                        EXPECT_TRUE(q.x >= lo.x && q.y >= lo.y && q.z >= lo.z && q.x <= hi.x && q.y <= hi.y && q.z <= hi.z)
                            << bi << "," << bj << ": " << i << "," << j;
                    if (clear) {
                        ++cleared;
                        EXPECT_TRUE(foldTailClear(f.model, x, walkFrom, f.z1, f.box)) << bi << "," << bj << ": " << i << "," << j;
                    }
                }
        }
    EXPECT_GE(boxes, 20);
    EXPECT_GT(clearBlocks, 0);
    EXPECT_GT(tails, 10000);
    EXPECT_GT(cleared, 1000);
}
