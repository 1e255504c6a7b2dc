// End-to-end tests of the warped-ray tracer on tiny scenes: analytic silhouettes,
// one chord for straight rays, residuals within tol, scale invariance,
// determinism across thread counts, and every shipped scene free of NaN.
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"
#include "cezanne/trace/sampler.h"
#include "cezanne/trace/tile_plan.h"
#include "render_toml.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <array>
#include <filesystem>
#include <cstring>

using namespace cz;

namespace {

using Rendered = RenderedToml;

std::unique_ptr<Rendered> render(const std::string& toml, double tol = 0.05, bool planTiles = true,
                                 bool chordStreams = true, bool occupancy = true) {
    RenderSettings settings;
    settings.ray.tol = tol;
    settings.planTiles = planTiles;
    settings.chordStreams = chordStreams;
    settings.occupancy = occupancy;
    return renderToml(toml, settings);
}

std::string sphereScene(const std::string& projection, int w = 64, int h = 48) {
    return "[image]\nwidth = " + std::to_string(w) + "\nheight = " + std::to_string(h) +
           "\n[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40\n"
           "[[object]]\nshape = \"sphere\"\ncenter = [0.6, 0.3, -5]\nradius = 1.1\n"
           "[[object]]\nshape = \"box\"\nmin = [-3, -2, -9]\nmax = [-1, 0, -7]\n"
           "[[projection]]\n" + projection + "\n";
}

bool anyNaN(const Image& img) {
    for (const Pixel& p : img.pixels) {
        const float* f = &p.r;
        for (int c = 0; c < kPixelChannels; ++c)
            if (std::isnan(f[c])) return true;
    }
    return false;
}

}  // namespace

// The perspective preset shows a sphere's pinhole silhouette: every pixel whose
// id disagrees with the analytic ray-sphere test lies within one pixel of the
// analytic silhouette, and the residual is within tol.
TEST(Trace, PerspectiveSphereHasAnalyticSilhouette) {
    const int W = 96, H = 72;
    auto r = render(sphereScene("preset = \"perspective\"", W, H));
    const Window& win = r->rs.window;
    const double d = r->rs.camera.lookAtDepth;
    const Vec3 c(0.6, 0.3, 5.0);  // eye space: z = depth
    auto analytic = [&](int i, int j) {
        const Vec2 X = win.screenPoint(i + 0.5, j + 0.5, W, H);
        const Vec3 dir = glm::normalize(Vec3(X.x, X.y, d));
        const double along = glm::dot(c, dir);
        return glm::length(c - along * dir) < 1.1;
    };
    int sphereHits = 0, mismatches = 0;
    for (int j = 0; j < H; ++j) {
        for (int i = 0; i < W; ++i) {
            const bool traced = r->image.at(i, j).objectId == 0.0f;
            const bool exact = analytic(i, j);
            sphereHits += exact;
            if (traced == exact) continue;
            ++mismatches;
            bool nearEdge = false;
            for (int dj = -1; dj <= 1; ++dj)
                for (int di = -1; di <= 1; ++di)
                    nearEdge |= analytic(std::clamp(i + di, 0, W - 1), std::clamp(j + dj, 0, H - 1)) != exact;
            EXPECT_TRUE(nearEdge) << "pixel " << i << "," << j;
        }
    }
    EXPECT_GT(sphereHits, 500);
    EXPECT_LT(mismatches, 20);
    EXPECT_LE(r->stats.residualMax, 0.05);
    EXPECT_EQ(r->stats.maxChords, 1);
    // Depth of the sphere's center pixel matches the analytic front point.
    const Vec2 Xc = win.imagePoint(Vec2(0.6 * d / 5.0, 0.3 * d / 5.0), W, H);
    const Pixel& pc = r->image.at(int(Xc.x), int(Xc.y));
    EXPECT_NEAR(pc.z, 5.0 - 1.1, 0.02);
}

// Straight warped rays cost exactly one chord per ray (docs/projection.md), or none where
// that chord misses the geometry's bounding box.
TEST(Trace, StraightRaysCostOneChord) {
    for (const std::string proj :
         {"preset = \"perspective\"", "preset = \"orthographic\"", "preset = \"oblique\"",
          "preset = \"spherical\"", "preset = \"cylindrical\"",
          "n = -1\nsurface = { kind = \"bezier\", depths = [[5,5,5,5],[5,4,4,5],[5,4,4,5],[5,5,5,5]] }",
          "n = -1\ncenter = [0.3, -0.2]", "n = 0\ncenter = [[0,0],[0.2,0],[0.4,0.1],[0.5,0.2]]"}) {
        auto r = render(sphereScene(proj));
        // One chord a ray, traced unless it lies in empty cells (Occupancy): every
        // hit's chord is traced, and no ray traces more than one.
        EXPECT_EQ(r->stats.maxChords, 1) << proj;
        EXPECT_GE(r->stats.chords, r->stats.hits) << proj;
        EXPECT_LE(r->stats.chords, r->stats.tracedRays) << proj;
        EXPECT_LE(r->stats.residualMax, 0.05) << proj;
        EXPECT_GT(r->stats.hits, 100) << proj;
        EXPECT_FALSE(anyNaN(r->image)) << proj;
    }
}

// Bent warped rays: more than one chord, and every hit refined to tol.
TEST(Trace, BentRaysAreRefinedToTol) {
    for (const std::string proj :
         {"preset = \"inverse\"", "preset = \"accelerated\"", "n = [1, 0, -1, -1]",
          "center = [[0,0],[0.2,0],[0.5,0.2],[0.9,0.3]]",
          "preset = \"spherical\"\nn = [1, 0, -1, -1]",
          "n = -1\ncenter = [1.5, 0.8]\nsurface = { kind = \"sphere\" }"}) {
        auto r = render(sphereScene(proj));
        EXPECT_FALSE(r->rs.projections[0].model.raysAreStraight()) << proj;
        EXPECT_LE(r->stats.residualMax, 0.05) << proj;
        EXPECT_EQ(r->stats.unrefinedPixels, 0) << proj;
        EXPECT_GT(r->stats.hits, 100) << proj;
        EXPECT_FALSE(anyNaN(r->image)) << proj;
    }
}

// Scaling the whole scene (camera, geometry, surface, window) by 1e-4 or 1e4
// leaves the picture's ids unchanged.
TEST(Trace, ScaleInvariance) {
    auto scaled = [](double k) {
        auto num = [&](double v) { return std::to_string(v * k); };
        return "[image]\nwidth = 64\nheight = 48\n[camera]\neye = [0, " + num(1) + ", " + num(6) +
               "]\nlook_at = [0, " + num(0.5) + ", 0]\nfov = 50\n"
               "[[object]]\nshape = \"sphere\"\ncenter = [" + num(0.5) + ", " + num(0.6) + ", 0]\nradius = " + num(0.6) +
               "\n[[object]]\nshape = \"plane\"\ncenter = [0, 0, 0]\nsize = [" + num(10) + ", " + num(10) + "]\n"
               "[[object]]\nshape = \"box\"\nmin = [" + num(-2) + ", 0, " + num(-2) + "]\nmax = [" + num(-1) + ", " + num(1) + ", " + num(-1) + "]\n"
               "[[projection]]\npreset = \"spherical\"\nn = [1, 0, -1, -1]\ncenter = [[0, 0], [0, 0], [" + num(0.1) + ", 0], [" + num(0.2) + ", 0]]\n";
    };
    auto ref = render(scaled(1.0));
    for (double k : {1e-4, 1e4}) {
        auto r = render(scaled(k));
        int differ = 0;
        for (size_t i = 0; i < ref->image.pixels.size(); ++i)
            differ += ref->image.pixels[i].objectId != r->image.pixels[i].objectId;
        EXPECT_LE(differ, 2) << "scale " << k;  // at most a rounding at a silhouette
        EXPECT_LE(r->stats.residualMax, 0.05);
    }
}

// The same scene gives the same image at 1 and 2 threads.
TEST(Trace, DeterministicAcrossThreads) {
  for (const std::string proj : {"n = [1, 0, -1, -1]\npreset = \"spherical\"", "n = [1, 0, -1, -1]"}) {
    const std::string toml = sphereScene(proj);
    std::unique_ptr<Rendered> a, b;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        a = render(toml);
    }
    {
        tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
        b = render(toml);
    }
    ASSERT_EQ(a->image.pixels.size(), b->image.pixels.size());
    EXPECT_EQ(0, std::memcmp(a->image.pixels.data(), b->image.pixels.data(),
                             a->image.pixels.size() * sizeof(Pixel))) << proj;
  }
}

// Every scene in scenes/ renders (small) with no NaN, and within tol where no
// fold is flagged.
TEST(Trace, ShippedScenesRenderClean) {
    const std::filesystem::path dir = std::filesystem::path(CZ_SOURCE_DIR) / "scenes";
    int count = 0;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
        if (entry.path().extension() != ".toml") continue;
        Scene scene = loadScene(entry.path());
        scene.image.width = 48;
        scene.image.height = 36;
        scene.image.spp = 1;
        ResolvedScene rs = resolveScene(scene);
        const EmbreeScene es(rs);
        RenderSettings settings;
        settings.quiet = true;
        RenderStats stats;
        const Image img = renderImage(rs, es, settings, &stats);
        EXPECT_FALSE(anyNaN(img)) << entry.path();
        EXPECT_GT(stats.hits, 0) << entry.path();
        if (stats.foldPixels == 0) {
            EXPECT_LE(stats.residualMax, 0.05) << entry.path();
        }
        ++count;
    }
    EXPECT_GE(count, 8);
}

// Skipping slabs with no geometry nearby (Embree point queries) changes nothing
// but the work: every pixel hits the same object copy, within tol, at the same
// depth to within what tol leaves free. (A chord goes on from where the chord
// traced before it ended, chordShift: where skipping drops that one, the chord
// that hits starts a few thousandths of a pixel off, and on the floor, seen
// nearly edge on, its hit moves by up to 3.0e-4 of the depth, at rows 16 and 22.)
TEST(Trace, ProximitySkippingChangesNoHit) {
    Scene scene = loadScene(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "default.toml");
    scene.image.width = 64;
    scene.image.height = 48;
    const ResolvedScene rs = resolveScene(scene);
    const EmbreeScene es(rs);
    const PixelMetric metric{rs.window, rs.width, rs.height};
    const WarpedRaySettings set;
    const auto range = es.subsetDepthRange(0);
    const auto b = es.subsetBounds(0);
    const EyeBox box{b[0], b[1]};
    long chordsWith = 0, chordsWithout = 0;
    int hits = 0;
    for (int j = 0; j < rs.height; ++j) {
        for (int i = 0; i < rs.width; ++i) {
            const Vec2 X = rs.window.screenPoint(i + 0.5, j + 0.5, rs.width, rs.height);
            auto intersect = [&](const Vec3& o, const Vec3& d, SegmentHit& h) {
                return es.intersect(0, o, d, 0.0f, 1.0f + set.chordOverlap, h);
            };
            auto near = [&](const Vec3& c, double r) { return es.anyWithin(0, c, r); };
            auto always = [](const Vec3&, double) { return true; };
            const double z0 = std::max(range[0], rs.nearClip);
            const WarpedRayHit a = traceWarpedRay(rs.projections[0].model, X, z0, range[1], box, metric, set, intersect, near);
            const WarpedRayHit c = traceWarpedRay(rs.projections[0].model, X, z0, range[1], box, metric, set, intersect, always);
            ASSERT_EQ(a.hit, c.hit) << i << "," << j;
            chordsWith += a.chords, chordsWithout += c.chords;
            if (!a.hit) continue;
            ++hits;
            EXPECT_EQ(a.segment.objectId, c.segment.objectId) << i << "," << j;
            EXPECT_EQ(a.segment.instanceId, c.segment.instanceId) << i << "," << j;
            EXPECT_NEAR(a.p.z, c.p.z, 1e-3 * c.p.z) << i << "," << j;
            EXPECT_LE(a.residual, set.tol) << i << "," << j;
            EXPECT_LE(c.residual, set.tol) << i << "," << j;
        }
    }
    EXPECT_GT(hits, 500);
    EXPECT_LT(chordsWith, chordsWithout);  // and it does skip work
}

// One subset's scene with what planTile and a walk take, and the 16x16 tiles
// of its picture (their pixel ranges and corner screen points, planTile's order).
struct PlanWorld {
    Scene scene;
    ResolvedScene rs;
    EmbreeScene es;
    const Projection& model;
    PixelMetric metric;
    WarpedRaySettings set;
    EyeBox box;
    double z0, z1;

    explicit PlanWorld(const std::string& toml)
        : scene(parseScene(toml, "test.toml", ".")), rs(resolveScene(scene)), es(rs),
          model(rs.projections[0].model), metric{rs.window, rs.width, rs.height},
          box{es.subsetBounds(0)[0], es.subsetBounds(0)[1]},
          z0(std::max(es.subsetDepthRange(0)[0], rs.nearClip)), z1(es.subsetDepthRange(0)[1]) {}

    template <class F>  // f(i0, i1, j0, j1, corners)
    void forEachTile(F&& f) const {
        for (int j0 = 0; j0 < rs.height; j0 += 16)
            for (int i0 = 0; i0 < rs.width; i0 += 16) {
                const int i1 = std::min(rs.width, i0 + 16), j1 = std::min(rs.height, j0 + 16);
                auto X = [&](int i, int j) { return rs.window.screenPoint(i, j, rs.width, rs.height); };
                f(i0, i1, j0, j1, std::array<Vec2, 4>{X(i0, j0), X(i1, j0), X(i0, j1), X(i1, j1)});
            }
    }
};

// A tile plan (planTile) on a plane surface is exact: every trusted slab's chord
// error is within tol for rays anywhere in the tile, and a walk over the plan
// finds the hit that the ray's own walk finds.
TEST(Trace, TilePlanMatchesPerRayWalks) {
    for (const std::string proj : {"preset = \"inverse\"", "n = [1, 0, -1, -1]\nskew = [0.2, 0.1, 1]",
                                   "center = [[0,0],[0.2,0],[0.5,0.2],[0.9,0.3]]", "preset = \"accelerated\""}) {
        const PlanWorld w(sphereScene(proj));
        const EmbreeScene& es = w.es;
        const Projection& model = w.model;
        const PixelMetric& metric = w.metric;
        const WarpedRaySettings& set = w.set;
        const EyeBox& box = w.box;
        ASSERT_TRUE(tilePlannable(model)) << proj;
        auto intersect = [&](const Vec3& o, const Vec3& d, SegmentHit& h) {
            return es.intersect(0, o, d, 0.0f, 1.0f + set.chordOverlap, h);
        };
        auto near = [&](const Vec3& c, double r) { return es.anyWithin(0, c, r); };
        std::vector<PlannedSlab> plan;
        uint32_t state = 12345u;
        auto uniform = [&] { return double((state = state * 1664525u + 1013904223u) >> 8) / double(1u << 24); };
        int trusted = 0, hits = 0, differ = 0, rays = 0;
        w.forEachTile([&](int i0, int i1, int j0, int j1, const std::array<Vec2, 4>& corners) {
            planTile(model, corners, w.z0, w.z1, box, metric, set, near, plan);
            for (size_t k = 1; k < plan.size(); ++k) ASSERT_LE(plan[k - 1].zb, plan[k].za) << proj;
            for (int r = 0; r < 24; ++r) {
                const Vec2 X = w.rs.window.screenPoint(i0 + uniform() * (i1 - i0), j0 + uniform() * (j1 - j0),
                                                       w.rs.width, w.rs.height);
                for (const PlannedSlab& s : plan) {
                    if (!s.trusted) continue;
                    ++trusted;
                    const Vec3 a = model.inverse(X, s.za).p, c = model.inverse(X, s.zb).p;
                    ASSERT_LE(metric.pixels(model.forward(0.5 * (a + c)) - X), set.tol * (1.0 + 1e-9)) << proj;
                }
                const WarpedRayHit planned = traceWarpedRay(model, X, plan, box, metric, set, intersect, near);
                const WarpedRayHit own = traceWarpedRay(model, X, w.z0, w.z1, box, metric, set, intersect, near);
                ++rays;
                EXPECT_LE(planned.residual, set.tol) << proj;
                EXPECT_EQ(planned.flags & kFlagNoInverse, own.flags & kFlagNoInverse) << proj;
                if (planned.hit != own.hit || (own.hit && planned.segment.objectId != own.segment.objectId)) {
                    ++differ;  // chords of different slabs may graze a silhouette differently
                    continue;
                }
                if (!own.hit) continue;
                ++hits;
                EXPECT_NEAR(planned.p.z, own.p.z, 1e-2 * own.p.z) << proj;  // both within tol of X
            }
        });
        EXPECT_GT(trusted, 100) << proj;
        EXPECT_GT(hits, 50) << proj;
        EXPECT_LE(differ, rays / 200 + 1) << proj;
    }
}

// Rendering with tile plans gives the picture of per-ray walks.
TEST(Trace, TilePlansKeepThePicture) {
    for (const std::string proj : {"preset = \"inverse\"", "n = [1, 0, -1, -1]", "preset = \"accelerated\""}) {
        auto a = render(sphereScene(proj, 96, 72), 0.05, true);
        auto b = render(sphereScene(proj, 96, 72), 0.05, false);
        int differ = 0;
        for (size_t i = 0; i < a->image.pixels.size(); ++i)
            differ += a->image.pixels[i].objectId != b->image.pixels[i].objectId;
        EXPECT_LE(differ, 4) << proj;
        EXPECT_LE(a->stats.residualMax, 0.05) << proj;
        EXPECT_EQ(a->stats.unrefinedPixels, 0) << proj;
        EXPECT_LE(a->stats.segments, b->stats.segments * 4) << proj;  // bundles prune less than rays
    }
}

// A tile whose straight rays all miss a subset's box skips that subset: the
// picture is the same, byte for byte, on a scene of four subsets.
TEST(Trace, SubsetCullingKeepsThePicture) {
    std::string toml =
        "[image]\nwidth = 96\nheight = 72\n[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 50\n";
    const char* where[4] = {"[-1.6, 1.0, -5]", "[1.6, 1.0, -5]", "[-1.6, -1.0, -6]", "[1.6, -1.0, -6]"};
    const char* proj[4] = {"preset = \"perspective\"", "preset = \"perspective\"\nfit = false",
                           "preset = \"orthographic\"\nfit = false", "preset = \"oblique\"\nfit = false"};
    for (int k = 0; k < 4; ++k) {
        toml += "[[object]]\nshape = \"sphere\"\ncenter = " + std::string(where[k]) + "\nradius = 0.5\n";
        if (k > 0) toml += "projection = \"p" + std::to_string(k) + "\"\n";
    }
    toml += "[[projection]]\npreset = \"perspective\"\n";
    for (int k = 1; k < 4; ++k) toml += "[[projection]]\nname = \"p" + std::to_string(k) + "\"\n" + proj[k] + "\n";
    auto a = render(toml, 0.05, true);
    auto b = render(toml, 0.05, false);
    ASSERT_EQ(a->image.pixels.size(), b->image.pixels.size());
    EXPECT_EQ(0, std::memcmp(a->image.pixels.data(), b->image.pixels.data(),
                             a->image.pixels.size() * sizeof(Pixel)));
    EXPECT_GT(a->stats.hits, 200);
    EXPECT_GT(a->stats.culledRays, a->stats.subsetRays / 4);  // most tiles see one or two subsets
    EXPECT_EQ(b->stats.culledRays, 0);
    EXPECT_EQ(a->stats.chords, b->stats.chords);  // culled rays had no chord to trace either
}

// The lean path (ChordStream) ends every ray as the walker would: the same
// picture, byte for byte, and the same chords, for straight rays on every
// surface (a Bezier one started from tile corners), bent rays over tile plans,
// bent rays on curved surfaces (walkers only), and with the plans off. Only the
// residual of a straight ray is worked out elsewhere (at its near end, by the
// lean path; at the hit, by the walker), so it agrees to rounding.
TEST(Trace, ChordStreamsKeepThePicture) {
    for (const std::string proj :
         {"preset = \"perspective\"", "preset = \"orthographic\"", "preset = \"oblique\"",
          "preset = \"spherical\"", "preset = \"cylindrical\"",
          "n = -1\nsurface = { kind = \"bezier\", depths = [[5,5,5,5],[5,4,4,5],[5,4,4,5],[5,5,5,5]] }",
          "preset = \"inverse\"", "preset = \"accelerated\"", "n = [1, 0, -1, -1]",
          "n = 0\ncenter = [[0,0],[0.2,0],[0.4,0.1],[0.5,0.2]]",
          "preset = \"inverse\"\nsurface = { kind = \"sphere\" }"}) {
        for (bool plans : {true, false}) {
            // On a curved surface a planned ray's chords are the plan's where
            // they check out, and the walker's own otherwise (CurvedPlansKeepThePicture).
            if (plans && proj.find("sphere") != std::string::npos) continue;
            auto a = render(sphereScene(proj, 80, 60), 0.05, plans, true);
            auto b = render(sphereScene(proj, 80, 60), 0.05, plans, false);
            ASSERT_EQ(a->image.pixels.size(), b->image.pixels.size());
            float residualDiff = 0.0f;
            for (size_t k = 0; k < a->image.pixels.size(); ++k) {
                residualDiff = std::max(residualDiff, std::abs(a->image.pixels[k].residual - b->image.pixels[k].residual));
                a->image.pixels[k].residual = b->image.pixels[k].residual;
            }
            EXPECT_LE(residualDiff, 1e-7f) << proj;
            EXPECT_EQ(0, std::memcmp(a->image.pixels.data(), b->image.pixels.data(),
                                     a->image.pixels.size() * sizeof(Pixel)))
                << proj << (plans ? " (plans)" : "");
            EXPECT_EQ(a->stats.chords, b->stats.chords) << proj;
            EXPECT_EQ(a->stats.segments, b->stats.segments) << proj;
            EXPECT_GT(a->stats.hits, 500) << proj;
        }
    }
}

// The occupancy grid drops chords through empty cells (never traced), and
// plan and walker slabs whose padded boxes lie in empty cells. A chord dropped
// cannot hit, so straight rays keep their picture byte for byte; bent rays'
// plans change where slabs are dropped, so their hits may move within tol.
TEST(Trace, OccupancyCullsWithoutChangingThePicture) {
    for (const std::string proj : {"preset = \"perspective\"", "preset = \"oblique\"", "preset = \"spherical\"",
                                   "preset = \"inverse\"", "n = [1, 0, -1, -1]",
                                   "preset = \"spherical\"\nn = [1, 0, -1, -1]"}) {
        const bool straight = proj.find("n =") == std::string::npos && proj.find("inverse") == std::string::npos;
        auto on = render(sphereScene(proj, 80, 60), 0.05, true, true, true);
        auto off = render(sphereScene(proj, 80, 60), 0.05, true, true, false);
        ASSERT_EQ(on->image.pixels.size(), off->image.pixels.size());
        EXPECT_GT(on->stats.hits, 500) << proj;
        if (straight) {
            EXPECT_EQ(0, std::memcmp(on->image.pixels.data(), off->image.pixels.data(),
                                     on->image.pixels.size() * sizeof(Pixel)))
                << proj;
            EXPECT_LE(on->stats.chords, off->stats.chords) << proj;
            continue;
        }
        EXPECT_LT(on->stats.chords, off->stats.chords * 3 / 4) << proj;  // bent rays: it culls
        int idDiff = 0;
        for (size_t k = 0; k < on->image.pixels.size(); ++k) {
            const Pixel& a = on->image.pixels[k];
            const Pixel& b = off->image.pixels[k];
            idDiff += a.objectId != b.objectId;
            if (a.objectId >= 0.0f) {
                EXPECT_LE(a.residual, 0.05f) << proj;
            }
            EXPECT_FALSE(std::isnan(a.z) || std::isnan(a.r) || std::isnan(a.residual)) << proj;
        }
        EXPECT_LE(idDiff, int(on->image.pixels.size() / 200)) << proj;  // silhouettes only
    }
}

// The test sphere scene under a projection, with what a test of its blocks'
// plans needs: its Embree scene and depth range, a box that drops nothing (every
// slab end is checked), a point query that finds geometry everywhere, and
// screen points.
struct SphereBlocks {
    int W, H;
    Scene scene;
    ResolvedScene rs = resolveScene(scene);
    EmbreeScene es{rs};
    const Projection& model = rs.projections[0].model;
    PixelMetric metric{rs.window, W, H};
    WarpedRaySettings set;
    std::array<double, 2> range = es.subsetDepthRange(0);
    EyeBox box;
    SphereBlocks(const std::string& projection, int w, int h)
        : W(w), H(h), scene(parseScene(sphereScene(projection, w, h), "test.toml", ".")) {}
    static bool near(const Vec3&, double) { return true; }
    Vec2 X(double i, double j) const { return rs.window.screenPoint(i, j, W, H); }
};

// A curved plan's pad (BundleEnd) bounds how far a ray's eye point at a slab end
// strays from the one interpolated from the bundle: ChordStream passes a slab
// without solving its ends where the padded guessed chord is clear, so a pad
// below the error could lose a hit. Every 16x16 block of the still life's view
// on the spherical preset's sphere with an n blend and with curved C, every
// slab end of its plan, 81 rays a block. (Measured over the bench scenes at
// 320x240: the pad is 3.5 to 69 times the largest error, least for n blend.)
TEST(Trace, CurvedPlanPadsBoundTheInterpolation) {
    for (const std::string proj : {"preset = \"spherical\"\nn = [1, 0, -1, -1]",
                                   "preset = \"spherical\"\ncenter = [[0,0],[0.3,0],[0.9,0.4],[1.8,1.0]]"}) {
        const SphereBlocks f(proj, 64, 48);
        double worst = 0.0;
        int ends = 0;
        for (int bj = 0; bj < f.H; bj += 16)
            for (int bi = 0; bi < f.W; bi += 16) {
                const std::array<Vec2, 4> corners{f.X(bi, bj), f.X(bi + 16, bj), f.X(bi, bj + 16), f.X(bi + 16, bj + 16)};
                std::vector<PlannedSlab> plan;
                if (!planTile(f.model, corners, std::max(f.range[0], f.rs.nearClip), f.range[1], f.box, f.metric, f.set, f.near, plan))
                    continue;
                for (const PlannedSlab& ps : plan)
                    for (const auto& [z, end] : {std::pair{ps.za, &ps.endA}, std::pair{ps.zb, &ps.endB}}) {
                        ++ends;
                        for (int a = 0; a <= 8; ++a)
                            for (int b = 0; b <= 8; ++b) {
                                const Vec2 uv(a / 8.0, b / 8.0);
                                const Inverse inv = f.model.inverse(f.X(bi + 16 * uv.x, bj + 16 * uv.y), z);
                                if (!inv.ok()) continue;
                                worst = std::max(worst, glm::length(bundleInterpolate(end->p, uv) - inv.p) / end->pad);
                            }
                    }
            }
        EXPECT_GT(ends, 20) << proj;
        EXPECT_LT(worst, 0.5) << proj;  // the pad at least twice the error
    }
}

// A certified curved slab (curvedSlabEnds) gives every ray of its block its
// chord and shift interpolated, with no test of its own: on a 17 x 17 grid of
// rays of each block, the interpolated ends land within the guess budget of X,
// the chord passes the chord test, and the chord traced (shifted) is within tol
// too. The planner's check is what keeps it so: on blocks of 32 and 64 pixels,
// where the bundle's chords hold but the interpolation between them is off,
// slabs are refused (without the check they would be certified, and the grid
// finds them off).
TEST(Trace, CertifiedSlabsInterpolateWithinTol) {
    const std::string bezier =
        "preset = \"perspective\"\nn = [1, 0, -1, -1]\ncenter = [[0,0],[0.3,0],[0.9,0.4],[1.8,1.0]]\n"
        "skew = [0.2, 0.1, 1]\nskew_pivot = 5\n"
        "surface = { kind = \"bezier\", depths = [[6,5,5,6],[5,4,4,5],[5,4,4,5],[6,5,5,6]] }";
    int certifiedSlabs = 0, refusedOff = 0;
    for (const std::string& proj : {std::string("preset = \"spherical\"\nn = [1, 0, -1, -1]"),
                                    std::string("preset = \"spherical\"\ncenter = [[0,0],[0.3,0],[0.9,0.4],[1.8,1.0]]"),
                                    bezier}) {
        const SphereBlocks f(proj, 128, 96);
        const double tol = f.set.tol;
        for (const int B : {16, 32, 64})
            for (int bj = 0; bj + B <= f.H; bj += B)
                for (int bi = 0; bi + B <= f.W; bi += B) {
                    const std::array<Vec2, 4> corners{f.X(bi, bj), f.X(bi + B, bj), f.X(bi, bj + B), f.X(bi + B, bj + B)};
                    std::vector<PlannedSlab> plan;
                    if (!planTile(f.model, corners, std::max(f.range[0], f.rs.nearClip), f.range[1], f.box, f.metric, f.set, f.near,
                                  plan))
                        continue;
                    for (const PlannedSlab& ps : plan) {
                        if (!ps.trusted) continue;
                        SlabEnds e;
                        curvedSlabEnds(f.model, ps, corners, true, e);
                        const bool certified = e.certified(f.model, f.metric, tol);
                        bool off = false;
                        for (int a = 0; a <= 16; ++a)
                            for (int b = 0; b <= 16; ++b) {
                                const Vec2 uv(a / 16.0, b / 16.0);
                                const BundleWeights w(uv);
                                const Vec2 x = f.X(bi + B * uv.x, bj + B * uv.y);
                                const Vec3 pa = bundleInterpolate(certified ? e.pa : ps.endA.p, w),
                                           pb = bundleInterpolate(certified ? e.pb : ps.endB.p, w);
                                const double ends = std::max(f.metric.pixels(f.model.forward(pa) - x),
                                                             f.metric.pixels(f.model.forward(pb) - x));
                                const double chord = chordError(f.model, pa, pb, x, f.metric, kInf);
                                double traced = 0.0;
                                if (certified)
                                    traced = chordError(f.model, pa + bundleInterpolate(e.shiftA, w),
                                                        pb + bundleInterpolate(e.shiftB, w), x, f.metric, kInf);
                                off |= ends > kGuessBudget * tol || chord > tol;
                                if (certified) {
                                    EXPECT_LE(ends, kGuessBudget * tol) << proj << " block " << bi << "," << bj << " at " << uv.x << "," << uv.y;
                                    EXPECT_LE(chord, tol) << proj << " block " << bi << "," << bj;
                                    EXPECT_LE(traced, tol) << proj << " block " << bi << "," << bj;
                                }
                            }
                        certifiedSlabs += certified;
                        refusedOff += !certified && off;
                    }
                }
    }
    EXPECT_GT(certifiedSlabs, 100);
    EXPECT_GT(refusedOff, 10);
}

// A plane slab's lean terms (planeSlabEnds) change nothing a ray of its
// block would do: on a 17 x 17 grid of rays of each 16x16 block, with the
// scene's box and occupied cells, a ray whose cell is clear (clearCells) has
// its own chord clear too (chordClear), and where the slab's shift test is
// decided once (sameShiftTest) the shift -(f mean) is chordShifts' own, bit
// for bit. Inverse and an n blend, each with a skew.
TEST(Trace, PlaneSlabTermsMatchTheRaysOwn) {
    int clearRays = 0, shiftRays = 0;
    for (const std::string proj : {"preset = \"inverse\"\nskew = [0.2, 0.1, 1]\nskew_pivot = 5",
                                   "n = [1, 0, -1, -1]\nskew = [0.1, -0.2, 1]\nskew_pivot = 4"}) {
        const int W = 128, H = 96;
        const Scene scene = parseScene(sphereScene(proj, W, H), "test.toml", ".");
        const ResolvedScene rs = resolveScene(scene);
        const EmbreeScene es(rs);
        const Projection& model = rs.projections[0].model;
        ASSERT_TRUE(std::holds_alternative<PlaneSurface>(model.surface));
        const PixelMetric metric{rs.window, W, H};
        const WarpedRaySettings set;
        const auto range = es.subsetDepthRange(0);
        const auto bb = es.subsetBounds(0);
        const EyeBox box{bb[0], bb[1], &es.subsetCells(0)};
        auto near = [&](const Vec3& c, double r) { return es.anyWithin(0, c, r); };
        auto X = [&](double i, double j) { return rs.window.screenPoint(i, j, W, H); };
        constexpr int S = SlabEnds::kClearCells;
        for (int bj = 0; bj < H; bj += 16)
            for (int bi = 0; bi < W; bi += 16) {
                const std::array<Vec2, 4> corners{X(bi, bj), X(bi + 16, bj), X(bi, bj + 16), X(bi + 16, bj + 16)};
                std::vector<PlannedSlab> plan;
                ASSERT_TRUE(planTile(model, corners, std::max(range[0], rs.nearClip), range[1], box, metric, set,
                                     near, plan));
                std::vector<SlabEnds> ends(plan.size());
                for (size_t k = 0; k < plan.size(); ++k)
                    planeSlabEnds(model, plan[k], corners, metric, box, k ? &ends[k - 1] : nullptr, ends[k]);
                for (const SlabEnds& e : ends)
                    for (int a = 0; a <= 16; ++a)
                        for (int b = 0; b <= 16; ++b) {
                            const double u = a / 16.0, v = b / 16.0;
                            const Vec2 x = X(bi + 16 * u, bj + 16 * v);
                            const Vec3 pa = model.planeInverse(e.ta, x, e.za), pb = model.planeInverse(e.tb, x, e.zb);
                            const int cell = std::min(int(u * S), S - 1) + S * std::min(int(v * S), S - 1);
                            if (e.clearCells >> cell & 1u) {
                                ++clearRays;
                                EXPECT_TRUE(chordClear(box, pa, pb)) << proj << " block " << bi << "," << bj;
                            }
                            if (!e.sameShiftTest) continue;
                            ++shiftRays;
                            const Vec2 m = (1.0 - v) * ((1.0 - u) * e.mean[0] + u * e.mean[1]) +
                                           v * ((1.0 - u) * e.mean[2] + u * e.mean[3]);
                            auto J = [&](int end, const Vec3&) {
                                const Projection::PlaneTerms& t = end ? e.tb : e.ta;
                                return Mat2(t.identity ? 1.0 : t.g);
                            };
                            const ChordShifts own = chordShifts(pa, pb, m, J);
                            EXPECT_EQ(own.a, Vec3(-(e.fa * m.x), -(e.fa * m.y), 0.0)) << proj;
                            EXPECT_EQ(own.b, Vec3(-(e.fb * m.x), -(e.fb * m.y), 0.0)) << proj;
                        }
            }
    }
    EXPECT_GT(clearRays, 10000);
    EXPECT_GT(shiftRays, 10000);
}

// The plan bundle's interpolation (bundleInterpolate) reproduces every
// biquadratic in (u, v) from its values at the bundle's nine points.
TEST(Trace, BundleInterpolationIsBiquadratic) {
    const std::array<Vec2, kBundle> at{Vec2(0, 0), Vec2(1, 0), Vec2(0, 1), Vec2(1, 1), Vec2(0.5, 0.5),
                                       Vec2(0.5, 0), Vec2(0, 0.5), Vec2(1, 0.5), Vec2(0.5, 1)};
    auto f = [](const Vec2& q) {
        const double u = q.x, v = q.y;
        return 1.0 + 2.0 * u - 3.0 * v + 4.0 * u * v + 5.0 * u * u - 6.0 * v * v + 7.0 * u * u * v -
               8.0 * u * v * v + 9.0 * u * u * v * v;
    };
    std::array<double, kBundle> values;
    for (size_t k = 0; k < kBundle; ++k) values[k] = f(at[k]);
    for (double u : {0.0, 0.13, 0.5, 0.77, 1.0})
        for (double v : {0.0, 0.31, 0.5, 0.9, 1.0})
            EXPECT_NEAR(bundleInterpolate(values, Vec2(u, v)), f(Vec2(u, v)), 1e-12) << u << " " << v;
}

// The residual channel is the hit's own reprojection |T(P) - X| (docs/projection.md), on
// every path: straight rays report it from their near end (T is constant along
// them), bent ones at the hit. Recomputed here from the P channel (float), at
// the pixel's sample (spp 1).
TEST(Trace, ResidualChannelIsTheHitsReprojection) {
    const std::string bezier = "surface = { kind = \"bezier\", depths = [[5,6,6,5],[5,3,3,5],[5,3,3,5],[5,6,6,5]] }";
    for (const std::string& proj : std::vector<std::string>{
             "preset = \"perspective\"", "preset = \"oblique\"", "preset = \"spherical\"", "n = -1\n" + bezier,
             "preset = \"inverse\"", "preset = \"spherical\"\nn = [1, 0, -1, -1]"}) {
        const int W = 64, H = 48;
        auto r = render(sphereScene(proj, W, H));
        const ResolvedProjection& rp = r->rs.projections[0];
        const PixelMetric metric{r->rs.window, W, H};
        int hits = 0;
        double worst = 0.0, largest = 0.0;
        for (int j = 0; j < H; ++j)
            for (int i = 0; i < W; ++i) {
                const Pixel& px = r->image.at(i, j);
                if (px.objectId < 0.0f) continue;
                ++hits;
                const Vec2 o = samplePosition(0, 1, uint32_t(j * W + i), 0);
                const Vec2 X = rp.placement.invert(r->rs.window.screenPoint(i + o.x, j + o.y, W, H));
                const Vec3 p = r->rs.camera.toEye(Vec3(px.px, px.py, px.pz));
                const double measured = metric.pixels(rp.model.forward(p) - X);
                worst = std::max(worst, std::abs(measured - double(px.residual)));
                largest = std::max(largest, double(px.residual));
            }
        EXPECT_GT(hits, W * H / 4) << proj;
        EXPECT_LE(worst, 2e-4) << proj;
        EXPECT_LE(largest, 0.05) << proj;
    }
}

// On a curved surface a block's plan is a guide (tilePlannable): each ray guesses
// its ends from the surface depths the plan's bundle saw, and checks them and
// its chords. The picture is the walkers' own to within tol: the same objects
// but at silhouettes, depths within a small fraction, every residual within
// tol; and the plans are used (few rays walk).
TEST(Trace, CurvedPlansKeepThePicture) {
    const std::string bezier = "surface = { kind = \"bezier\", depths = [[5,6,6,5],[5,3,3,5],[5,3,3,5],[5,6,6,5]] }";
    for (const std::string& proj : std::vector<std::string>{
             "preset = \"inverse\"\nsurface = { kind = \"sphere\" }", "preset = \"spherical\"\nn = [1, 0, -1, -1]",
          "preset = \"spherical\"\ncenter = [[0, 0], [0.1, 0], [0.2, 0.05], [0.3, 0.1]]",
          "preset = \"cylindrical\"\ncenter = [[0, 0], [0.3, 0], [0.6, 0.2], [0.9, 0.4]]", "n = [1, 0, -1, -1]\n" + bezier}) {
        const int W = 160, H = 120;
        auto a = render(sphereScene(proj, W, H), 0.05, true);
        auto b = render(sphereScene(proj, W, H), 0.05, false);
        EXPECT_GT(b->stats.maxChords, 1) << proj << ": bent rays";
        EXPECT_LT(a->stats.walkedRays, a->stats.subsetRays / 20) << proj;
        for (const auto* r : {a.get(), b.get()}) {
            EXPECT_LE(r->stats.residualMax, 0.05) << proj;
            EXPECT_EQ(r->stats.unrefinedPixels, 0) << proj;
            EXPECT_FALSE(anyNaN(r->image)) << proj;
        }
        auto id = [&](const Image& im, int i, int j) {
            return im.at(std::clamp(i, 0, W - 1), std::clamp(j, 0, H - 1)).objectId;
        };
        int mismatches = 0, inner = 0, same = 0;
        double depthErr = 0.0;
        for (int j = 0; j < H; ++j)
            for (int i = 0; i < W; ++i) {
                const Pixel &pa = a->image.at(i, j), &pb = b->image.at(i, j);
                if (pa.objectId != pb.objectId) {
                    ++mismatches;
                    bool edge = false;  // the walkers' picture changes id next to it
                    for (int dj = -1; dj <= 1; ++dj)
                        for (int di = -1; di <= 1; ++di) edge |= id(b->image, i + di, j + dj) != pb.objectId;
                    inner += !edge;
                    continue;
                }
                if (pa.objectId < 0.0f || std::isnan(pa.objectId) || pb.z == 0.0f) continue;
                ++same;
                depthErr += std::abs(pa.z - pb.z) / pb.z;
            }
        EXPECT_GT(same, W * H / 4) << proj;
        EXPECT_EQ(inner, 0) << proj;
        EXPECT_LE(mismatches, W * H / 100) << proj;
        EXPECT_LE(depthErr / std::max(same, 1), 1e-3) << proj;
    }
}

// A warped ray's image can bend one way and then the other within a slab (an
// inflection: an n blend on a sphere), so that a chord is within tol at its
// midpoint and several tol off between. The default scene (a sphere, n from +1
// to -1) at tol 0.05 then lost 7 hits of a tol-0.002 reference at 160x120 when
// only midpoints were tested; with the quarter points (kChordChecks), 1.
TEST(Trace, InflectedChordsKeepTheirHits) {
    Scene scene = loadScene(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "default.toml");
    scene.image.width = 160;
    scene.image.height = 120;
    scene.image.spp = 1;
    const ResolvedScene rs = resolveScene(scene);
    const EmbreeScene es(rs);
    RenderSettings settings;
    settings.quiet = true;
    settings.ray.tol = 0.002;
    const Image ref = renderImage(rs, es, settings, nullptr);
    settings.ray.tol = 0.05;
    const Image img = renderImage(rs, es, settings, nullptr);
    long refHits = 0, lost = 0, gained = 0;
    for (size_t k = 0; k < ref.pixels.size(); ++k) {
        const bool a = ref.pixels[k].objectId >= 0, b = img.pixels[k].objectId >= 0;
        refHits += a, lost += a && !b, gained += b && !a;
    }
    EXPECT_GT(refHits, 5000);
    EXPECT_LE(lost, 3) << "of " << refHits;
    EXPECT_LE(gained, 3) << "of " << refHits;
}

// Straight rays on a Bezier surface start from near ends interpolated in each
// tile's grid of solved inverses, kept only within a quarter of tol of X: on a
// straight ray every point of the chord lands where its near end does, so no
// hit's residual exceeds tol / 4 (at any tol).
TEST(Trace, BezierGridKeepsResidualsWithinAQuarterOfTol) {
    const std::string proj =
        "n = -1\nsurface = { kind = \"bezier\", depths = [[5,6,6,5],[5,3,3,5],[5,3,3,5],[5,6,6,5]] }";
    for (double tol : {0.2, 0.05, 0.01}) {
        auto r = render(sphereScene(proj, 96, 72), tol);
        EXPECT_GT(r->stats.hits, 1500) << tol;
        EXPECT_LE(r->stats.residualMax, 0.25 * tol + 1e-4) << tol;
        // Interpolated ends were kept where the grid is fine enough (solved ones
        // land within ~1e-12 px); at 96x72 a cell's error exceeds 0.01 / 4 px.
        if (tol >= 0.05) {
            EXPECT_GT(r->stats.residualMean, 1e-7) << tol;
        }
        EXPECT_EQ(r->stats.unrefinedPixels, 0) << tol;
        EXPECT_EQ(r->stats.maxChords, 1) << tol;
    }
}

// A point of the geometry that a point query found answers for the smaller balls
// that still hold it (planTile's witness): the plans are the same as with a
// query for every ball, and fewer queries are made.
TEST(Trace, PlanWitnessesKeepThePlans) {
    for (const std::string proj : {"preset = \"inverse\"", "n = [1, 0, -1, -1]", "preset = \"accelerated\""}) {
        const PlanWorld w(sphereScene(proj, 96, 72));
        const EmbreeScene& es = w.es;
        long plain = 0, witnessed = 0, witnessesGiven = 0;
        auto nearPlain = [&](const Vec3& c, double r) { ++plain; return es.anyWithin(0, c, r); };
        auto nearWitness = [&](const Vec3& c, double r, Vec3* w) {
            ++witnessed;
            const bool found = es.anyWithin(0, c, r, w);
            if (found && w) {
                ++witnessesGiven;
                EXPECT_LE(glm::length(*w - c), r * (1.0 + 1e-9)) << proj;  // the witness is in the ball
            }
            return found;
        };
        std::vector<PlannedSlab> a, c;
        w.forEachTile([&](int, int, int, int, const std::array<Vec2, 4>& corners) {
            planTile(w.model, corners, w.z0, w.z1, w.box, w.metric, w.set, nearPlain, a);
            planTile(w.model, corners, w.z0, w.z1, w.box, w.metric, w.set, nearWitness, c);
            ASSERT_EQ(a.size(), c.size()) << proj;
            for (size_t k = 0; k < a.size(); ++k) {
                EXPECT_EQ(a[k].za, c[k].za) << proj;
                EXPECT_EQ(a[k].zb, c[k].zb) << proj;
                EXPECT_EQ(a[k].trusted, c[k].trusted) << proj;
            }
        });
        EXPECT_GT(witnessesGiven, 10) << proj;
        EXPECT_LT(witnessed, plain) << proj;
    }
}
