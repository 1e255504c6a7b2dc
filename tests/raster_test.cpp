// Unit tests of the forward mapping (docs/projection.md): the tessellator is crack-free and
// meets tol, a perspective sphere has its analytic silhouette, near_clip cuts
// geometry open, what lies beyond a fold is dropped, the image does not depend on
// the thread count, `cezanne raster` writes the render's channels, and a --tol
// too small for the image is refused from its estimate before any tessellation.
#include "cezanne/common/error.h"
#include "cezanne/image/exr.h"
#include "cezanne/raster/raster.h"
#include "cezanne/raster/tessellate.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>

using namespace cz;

namespace {

struct Drawn {
    Scene scene;
    ResolvedScene rs;
    Image image;
    RasterStats stats;
};

std::unique_ptr<Drawn> raster(const std::string& toml, double tol = 0.05, int tileSize = 16) {
    auto d = std::make_unique<Drawn>();
    d->scene = parseScene(toml, "test.toml", ".");
    d->rs = resolveScene(d->scene);
    const EmbreeScene scene(d->rs);
    RasterSettings settings;
    settings.tol = tol;
    settings.quiet = true;
    settings.tileSize = tileSize;
    d->image = rasterImage(d->rs, scene, settings, &d->stats);
    return d;
}

Image trace(const Drawn& d, double tol = 0.05) {
    const EmbreeScene scene(d.rs);
    RenderSettings settings;
    settings.ray.tol = tol;
    settings.quiet = true;
    return renderImage(d.rs, scene, settings, nullptr);
}

std::string header(int w, int h, const std::string& camera) {
    return "[image]\nwidth = " + std::to_string(w) + "\nheight = " + std::to_string(h) +
           "\n[camera]\n" + camera + "\n";
}

// A projection that bends rays (inverse perspective) for the tessellator tests.
struct BentMap {
    Projection proj;
    ScreenMap map;
    BentMap() {
        proj.n = {1.0, 1.0, 1.0, 1.0};
        proj.surface = PlaneSurface{5.0};
        proj.zNear = 3.5, proj.zFar = 6.5;
        map.projection = &proj;
        map.window = Window{-2.0, 2.0, -1.5, 1.5};
        map.width = 64, map.height = 48;
    }
};

BaseMesh icosphereBase(const Vec3& c, double r, bool exactSphere) {
    const TriangleMesh ico = makeIcosphere(c, r, 1);
    BaseMesh b;
    b.positions = ico.positions;
    b.normals = ico.normals;
    b.triangles = ico.triangles;
    if (exactSphere) b.sphere = Sphere{c, r};
    return b;
}

// Largest midpoint error of the drawn edges, recomputed from scratch.
double worstEdgeError(const Tessellation& t, const ScreenMap& map,
                      const std::optional<Sphere>& sphere) {
    double worst = 0.0;
    for (const RasterTriangle& tri : t.triangles)
        for (int k = 0; k < 3; ++k) {
            const RasterVertex& a = t.vertices[tri.v[size_t(k)]];
            const RasterVertex& b = t.vertices[tri.v[size_t((k + 1) % 3)]];
            Vec3 m = 0.5 * (a.p + b.p);
            if (sphere) m = sphere->center + sphere->radius * glm::normalize(m - sphere->center);
            worst = std::max(worst, glm::length(map.pixel(m) - 0.5 * (a.x + b.x)));
        }
    return worst;
}

// Eye depth where the pinhole ray through pixel (i, j) meets sphere (c, r) in eye
// space: the near root, or the far one (seen from inside).
double sphereDepth(const ResolvedScene& rs, int i, int j, const Vec3& c, double r, bool far) {
    const Vec2 X = rs.window.screenPoint(i + 0.5, j + 0.5, rs.width, rs.height);
    const Vec3 dir = glm::normalize(Vec3(X.x, X.y, rs.camera.lookAtDepth));
    const double along = glm::dot(c, dir);
    const double h = std::sqrt(r * r - (glm::dot(c, c) - along * along));
    return (far ? along + h : along - h) * dir.z;
}

}  // namespace

// A closed mesh stays closed: after adaptive splitting every edge is shared by
// exactly two triangles (no T-junction anywhere), and every drawn edge meets tol.
TEST(Raster, TessellationOfAClosedMeshIsCrackFreeAndMeetsTol) {
    const BentMap bent;
    for (const bool exact : {false, true}) {
        const BaseMesh base = icosphereBase(Vec3(0.4, -0.2, 5.0), 1.2, exact);
        TessellationSettings set;
        set.tol = 0.05;
        const Tessellation t = tessellate(base, bent.map, set);
        EXPECT_GT(t.triangles.size(), base.triangles.size() * 4) << "exact " << exact;
        EXPECT_TRUE(t.offSheet.empty());
        std::map<std::pair<uint32_t, uint32_t>, int> uses;
        for (const RasterTriangle& tri : t.triangles)
            for (int k = 0; k < 3; ++k) {
                const uint32_t a = tri.v[size_t(k)], b = tri.v[size_t((k + 1) % 3)];
                ++uses[{std::min(a, b), std::max(a, b)}];
            }
        int bad = 0;
        for (const auto& [edge, n] : uses) bad += n != 2;
        EXPECT_EQ(bad, 0) << "exact " << exact << ": edges not shared by two triangles";
        EXPECT_LE(worstEdgeError(t, bent.map, base.sphere), set.tol) << "exact " << exact;
    }
}

// Two triangles that share an edge only by position (separate vertex ids, as on
// a mesh's UV seam) split it into the same chain of points.
TEST(Raster, SharedEdgeIsSplitIdenticallyFromBothSides) {
    const BentMap bent;
    BaseMesh base;
    const Vec3 a(-1.5, -1.0, 4.0), b(1.5, 1.0, 6.0), c(1.5, -1.0, 5.0), d(-1.5, 1.0, 5.0);
    base.positions = {a, b, c, b, a, d};
    base.triangles = {{0, 1, 2}, {3, 4, 5}};
    TessellationSettings set;
    set.tol = 0.02;
    const Tessellation t = tessellate(base, bent.map, set);
    // Vertices on segment a-b used by the triangles of each side.
    std::set<std::array<double, 3>> side[2];
    for (const RasterTriangle& tri : t.triangles)
        for (uint32_t v : tri.v) {
            const Vec3 p = t.vertices[v].p;
            const double along = glm::dot(p - a, b - a) / glm::dot(b - a, b - a);
            if (glm::length(a + along * (b - a) - p) < 1e-12)
                side[tri.base].insert({p.x, p.y, p.z});
        }
    EXPECT_GT(side[0].size(), 8u);
    EXPECT_EQ(side[0], side[1]);
}

// The perspective preset shows a sphere's pinhole silhouette: pixels whose id
// disagrees with the analytic ray-sphere test lie next to the silhouette.
TEST(Raster, PerspectiveSphereHasAnalyticSilhouette) {
    const int W = 96, H = 72;
    auto d = raster(header(W, H, "eye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40") +
                        "[[object]]\nshape = \"sphere\"\ncenter = [0.6, 0.3, -5]\nradius = 1.1\n",
                    0.02);
    const Window& win = d->rs.window;
    const double L = d->rs.camera.lookAtDepth;
    const Vec3 c(0.6, 0.3, 5.0);  // eye space
    auto analytic = [&](int i, int j) {
        const Vec2 X = win.screenPoint(i + 0.5, j + 0.5, W, H);
        const Vec3 dir = glm::normalize(Vec3(X.x, X.y, L));
        return glm::length(c - glm::dot(c, dir) * dir) < 1.1;
    };
    int hits = 0, mismatches = 0;
    for (int j = 0; j < H; ++j)
        for (int i = 0; i < W; ++i) {
            const bool exact = analytic(i, j);
            hits += exact;
            if ((d->image.at(i, j).objectId == 0.0f) == exact) continue;
            ++mismatches;
            bool nearEdge = false;
            for (int dj = -1; dj <= 1; ++dj)
                for (int di = -1; di <= 1; ++di)
                    nearEdge |= analytic(std::clamp(i + di, 0, W - 1),
                                         std::clamp(j + dj, 0, H - 1)) != exact;
            EXPECT_TRUE(nearEdge) << "pixel " << i << "," << j;
        }
    EXPECT_GT(hits, 500);
    EXPECT_LT(mismatches, 10);
    // Depth is that of the exact sphere (the raster puts its points back onto it),
    // except next to the silhouette where the pixel's ray grazes it.
    double worst = 0.0;
    for (int j = 1; j < H - 1; ++j)
        for (int i = 1; i < W - 1; ++i) {
            bool inside = true;
            for (int dj = -1; dj <= 1; ++dj)
                for (int di = -1; di <= 1; ++di) inside &= analytic(i + di, j + dj);
            if (!inside || d->image.at(i, j).objectId != 0.0f) continue;
            const double exact = sphereDepth(d->rs, i, j, c, 1.1, false);
            worst = std::max(worst, std::abs(d->image.at(i, j).z - exact) / exact);
        }
    EXPECT_LT(worst, 1e-4);
    const Vec2 at = win.imagePoint(Vec2(0.6 * L / 5.0, 0.3 * L / 5.0), W, H);
    const Pixel& p = d->image.at(int(at.x), int(at.y));
    EXPECT_EQ(p.residual, 0.0f);
    EXPECT_GT(p.nz, 0.9f);  // world normal faces the eye at +z
}

// Geometry at or before near_clip is cut away in eye space: a sphere cut through
// its center shows its inside (docs/projection.md: objects are surfaces), nothing is drawn
// nearer than near_clip, and the tracer, which clips alike, agrees.
TEST(Raster, NearClipCutsGeometryOpen) {
    const int W = 64, H = 48;
    auto d =
        raster(header(W, H, "eye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40\nnear_clip = 5.0") +
                   "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -5]\nradius = 1.2\n"
                   "[[object]]\nshape = \"box\"\nmin = [-3, -2, -8]\nmax = [-1.5, -1, -3]\n",
               0.05);
    ASSERT_DOUBLE_EQ(d->rs.nearClip, 5.0);
    float nearest = INFINITY;
    int boxHits = 0;
    for (const Pixel& p : d->image.pixels) {
        if (p.objectId >= 0) nearest = std::min(nearest, p.z);
        boxHits += p.objectId == 1.0f;
    }
    EXPECT_GE(nearest, 5.0f);
    EXPECT_GT(boxHits, 20);
    const Pixel& center = d->image.at(W / 2, H / 2);
    EXPECT_EQ(center.objectId, 0.0f);
    const double far = sphereDepth(d->rs, W / 2, H / 2, Vec3(0.0, 0.0, 5.0), 1.2, true);
    EXPECT_NEAR(center.z, far, 1e-4 * far);  // the far side, seen from inside
    const Image traced = trace(*d);
    int mismatch = 0;
    for (size_t k = 0; k < traced.pixels.size(); ++k)
        mismatch += traced.pixels[k].objectId != d->image.pixels[k].objectId;
    EXPECT_LE(mismatch, int(0.02 * W * H));
}

// A cylinder surface with n = -2 folds 45 degrees off axis (docs/projection.md). The parts of
// the scene beyond the fold are dropped, flagged, and what is drawn lies on the
// principal sheet.
TEST(Raster, GeometryBeyondAFoldIsDropped) {
    const int W = 64, H = 48;
    auto d = raster(header(W, H, "eye = [0, 1.2, 4]\nlook_at = [0, 0.6, 0]\nfov = 100") +
                        "[[object]]\nshape = \"plane\"\ncenter = [0, 0, 0]\nsize = [12, 12]\n"
                        "[[object]]\nshape = \"box\"\nmin = [-4.2, 0, -0.3]\nmax = [-3.6, 2, 0.3]\n"
                        "repeat = { count = [5, 1, 1], step = [1.8, 0, 0] }\n"
                        "[[projection]]\nn = -2\nsurface = { kind = \"cylinder\" }\n",
                    0.05);
    EXPECT_GT(d->stats.offSheetTriangles, 0);
    EXPECT_GT(d->stats.foldPixels, 0);
    const Projection& proj = d->rs.projections[0].model;
    int hits = 0, onSheet = 0;
    for (const Pixel& p : d->image.pixels) {
        if (p.objectId < 0) continue;
        ++hits;
        onSheet += proj.onPrincipalSheet(d->rs.camera.toEye(Vec3(p.px, p.py, p.pz)));
    }
    EXPECT_GT(hits, W * H / 4);
    EXPECT_GE(onSheet, hits - hits / 100);
}

// Each object is drawn with its own projection; a higher layer is drawn over a
// lower one whatever the depths (docs/fitting.md), as in the tracer.
TEST(Raster, HigherLayerIsDrawnOverNearerGeometry) {
    const int W = 64, H = 48;
    auto d =
        raster(header(W, H, "eye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40") +
                   "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -4]\nradius = 0.8\n"
                   "projection = \"front\"\n"
                   "[[object]]\nshape = \"box\"\nmin = [-0.4, -0.4, -9]\nmax = [0.4, 0.4, -8]\n"
                   "projection = \"over\"\n"
                   "[[projection]]\nname = \"front\"\npreset = \"perspective\"\n"
                   "[[projection]]\nname = \"over\"\npreset = \"orthographic\"\nlayer = 1\n"
                   "fit = false\n",
               0.05);
    const Pixel& center = d->image.at(W / 2, H / 2);
    EXPECT_EQ(center.objectId, 1.0f);
    EXPECT_EQ(center.projectionId, 1.0f);
    EXPECT_NEAR(center.z, 8.0, 1e-4);
    int sphere = 0;
    for (const Pixel& p : d->image.pixels) sphere += p.objectId == 0.0f;
    EXPECT_GT(sphere, 50);  // around the box
    const Image traced = trace(*d);
    int mismatch = 0;
    for (size_t k = 0; k < traced.pixels.size(); ++k)
        mismatch += traced.pixels[k].objectId != d->image.pixels[k].objectId ||
                    traced.pixels[k].projectionId != d->image.pixels[k].projectionId;
    EXPECT_LE(mismatch, int(0.02 * W * H));
}

// The same image, bit for bit, at one and two threads (and other tile sizes).
TEST(Raster, DeterministicAcrossThreadCounts) {
    const std::string scene =
        "[image]\nwidth = 48\nheight = 36\nspp = 4\n[camera]\neye = [3, 2, 5]\n"
        "look_at = [0, 0.5, 0]\nfov = 50\n"
        "[[light]]\ntype = \"point\"\nposition = [4, 6, 3]\n"
        "[[object]]\nshape = \"plane\"\ncenter = [0, 0, 0]\nsize = [6, 6]\n"
        "[[object]]\nshape = \"sphere\"\ncenter = [0, 0.7, 0]\nradius = 0.7\n"
        "[[object]]\nshape = \"box\"\nmin = [-0.3, 0, -0.3]\nmax = [0.3, 0.6, 0.3]\n"
        "repeat = { count = [3, 1, 2], step = [1.2, 0, -1.2] }\n"
        "[[projection]]\npreset = \"spherical\"\nn = [1, 0, -1, -1]\n";
    std::unique_ptr<Drawn> one, two, small;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = raster(scene, 0.05);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        two = raster(scene, 0.05);
        small = raster(scene, 0.05, 5);
    }
    ASSERT_EQ(one->image.pixels.size(), two->image.pixels.size());
    EXPECT_EQ(std::memcmp(one->image.pixels.data(), two->image.pixels.data(),
                          one->image.pixels.size() * sizeof(Pixel)), 0);
    EXPECT_EQ(std::memcmp(one->image.pixels.data(), small->image.pixels.data(),
                          one->image.pixels.size() * sizeof(Pixel)), 0);
    EXPECT_EQ(one->stats.triangles, two->stats.triangles);
    std::set<float> ids;
    for (const Pixel& p : one->image.pixels) ids.insert(p.objectId);
    EXPECT_EQ(ids, (std::set<float>{-1.0f, 0.0f, 1.0f, 2.0f}));
}

// --gouraud lights the vertices: on a diffuse sphere without shadows it is close
// to per-pixel shading inside the silhouette, but not identical (at the
// silhouette, vertices beyond it are lit from their other side).
TEST(Raster, GouraudIsCloseToPerPixelShading) {
    const std::string scene =
        header(64, 48, "eye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40") +
        "[[light]]\ntype = \"directional\"\ndirection = [-1, -1, -1]\nshadows = false\n"
        "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -5]\nradius = 1.3\n";
    auto d = std::make_unique<Drawn>();
    d->scene = parseScene(scene, "test.toml", ".");
    d->rs = resolveScene(d->scene);
    const EmbreeScene es(d->rs);
    RasterSettings set;
    set.quiet = true;
    const Image pixel = rasterImage(d->rs, es, set, nullptr);
    set.gouraud = true;
    const Image gouraud = rasterImage(d->rs, es, set, nullptr);
    double worst = 0.0, sum = 0.0;
    int n = 0;
    for (int j = 1; j < pixel.height - 1; ++j)
        for (int i = 1; i < pixel.width - 1; ++i) {
            EXPECT_EQ(pixel.at(i, j).objectId, gouraud.at(i, j).objectId);
            bool inside = true;
            for (int dj = -1; dj <= 1; ++dj)
                for (int di = -1; di <= 1; ++di)
                    inside &= pixel.at(i + di, j + dj).objectId == 0.0f;
            if (!inside) continue;
            const double e = std::abs(pixel.at(i, j).r - gouraud.at(i, j).r);
            worst = std::max(worst, e), sum += e, ++n;
        }
    ASSERT_GT(n, 300);
    EXPECT_GT(sum, 0.0);
    EXPECT_LT(worst, 0.02);
}

// End to end: `cezanne raster` writes an EXR with the render's channels (no
// residual) and a PNG, and bad input exits with code 2.
TEST(Raster, CommandWritesTheRenderChannels) {
    const auto dir = std::filesystem::temp_directory_path() / "cz_raster_cli_test";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const auto scene = dir / "scene.toml";
    std::ofstream(scene) << header(40, 30, "eye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40") +
                                "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -5]\nradius = 1\n"
                                "repeat = { count = [2, 1, 1], step = [1.5, 0, 0] }\n";
    const auto out = dir / "out.exr";
    const std::string cmd = std::string(CZ_BINARY) + " raster " + scene.string() + " -o " +
                            out.string() + " --quiet --tol 0.1 > /dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    EXPECT_TRUE(std::filesystem::exists(dir / "out.png"));
    const LoadedRender r = readRender(out);
    EXPECT_EQ(r.image.width, 40);
    for (const char* ch :
         {"R", "A", "Z", "P.X", "N.Z", "objectId", "instanceId", "projectionId", "flags"})
        EXPECT_TRUE(r.has(ch)) << ch;
    EXPECT_FALSE(r.has("residual"));
    std::set<float> instances;
    for (const Pixel& p : r.image.pixels)
        if (p.objectId == 0.0f) instances.insert(p.instanceId);
    EXPECT_EQ(instances, (std::set<float>{0.0f, 1.0f}));

    const std::string bad = std::string(CZ_BINARY) + " raster " + (dir / "missing.toml").string() +
                            " --quiet > /dev/null 2>&1";
    const int status = std::system(bad.c_str());
    EXPECT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 2);
    std::filesystem::remove_all(dir);
}

namespace {

// A ball of 1 filling much of a small image, under inverse perspective: its edges
// bend, so the tessellation grows as --tol shrinks.
std::string ballScene(const std::string& limits = "") {
    return limits + header(16, 12, "eye = [0, 0, 5]\nlook_at = [0, 0, 0]") +
           "[[projection]]\npreset = \"inverse\"\n[[object]]\nshape = \"sphere\"\n";
}

}  // namespace

TEST(RasterLimits, TheEstimateFollowsTheTessellation) {
    // It errs high (splits come in powers of 4 per root), never far low.
    for (const double tol : {0.05, 0.0125, 0.003}) {
        const auto d = raster(ballScene(), tol);
        EXPECT_GE(d->stats.estimatedTriangles, 0.9 * double(d->stats.triangles)) << tol;
        EXPECT_LE(d->stats.estimatedTriangles, 5.0 * double(d->stats.triangles + d->stats.culledTriangles)) << tol;
    }
}

TEST(RasterLimits, TheEstimateSeesTheSplitsThatAreCulled) {
    // The eye inside a sphere: triangles beside and behind the view wrap far off
    // the image, their edges' errors run to thousands of pixels, and the splits
    // made there are culled. Extrapolated from the unsplit triangles the estimate
    // was about 1.8e10 at tol 0.005 (so that tol was refused); split as the
    // tessellation splits, it follows what is made.
    const std::string scene = header(48, 36, "eye = [0, 0, 0]\nlook_at = [0, 0, -5]") +
                              "[[projection]]\npreset = \"perspective\"\n[[object]]\nshape = \"sphere\"\n"
                              "center = [0, 0, 0]\nradius = 3\n";
    for (const double tol : {0.05, 0.005}) {
        const auto d = raster(scene, tol);
        EXPECT_GE(d->stats.estimatedTriangles, 0.3 * double(d->stats.triangles)) << tol;
        EXPECT_LE(d->stats.estimatedTriangles, 5.0 * double(d->stats.triangles + d->stats.culledTriangles)) << tol;
    }
}

TEST(RasterLimits, TheThesisStreetUnderAcceleratedPerspectiveIsDrawn) {
    // Figure 5-2c (n = -2): the road runs past the eye, and extrapolated from its
    // unsplit triangles the estimate was 2e11 triangles, so the default tol was
    // refused. At a quarter of its size, drawn, and the estimate near the count.
    const std::filesystem::path path = std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "thesis" / "5-2c.toml";
    std::ifstream in(path);
    std::string toml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (const auto& [from, to] : {std::pair<std::string, std::string>{"width = 640", "width = 160"},
                                   {"height = 400", "height = 100"}, {"spp = 4", "spp = 1"}}) {
        const size_t at = toml.find(from);
        ASSERT_NE(at, std::string::npos) << from;
        toml.replace(at, from.size(), to);
    }
    Drawn d;
    d.scene = parseScene(toml, path.string(), path.parent_path().string());
    d.rs = resolveScene(d.scene);
    const EmbreeScene scene(d.rs);
    RasterSettings settings;
    settings.quiet = true;
    ASSERT_NO_THROW(d.image = rasterImage(d.rs, scene, settings, &d.stats));
    EXPECT_GT(d.stats.triangles, 1000);
    EXPECT_LE(d.stats.estimatedTriangles, 4.0 * double(d.stats.triangles + d.stats.culledTriangles));
}

TEST(RasterLimits, ATolTenTimesOverTheBudgetIsRefused) {
    // The ball at tol 1e-5 would make about a million triangles where its 16 x 12
    // image allows 1e5: refused from the estimate, not tessellated.
    EXPECT_THROW(raster(ballScene(), 1e-5), InputError);
}

TEST(RasterLimits, ATinyTolIsRefusedBeforeTessellating) {
    try {
        raster(ballScene(), 1e-9);
        ADD_FAILURE() << "accepted --tol 1e-9";
    } catch (const InputError& e) {
        const std::string what = e.what();
        EXPECT_EQ(what.rfind("--tol 1e-09: its tessellation would make about ", 0), 0u) << what;
        EXPECT_NE(what.find("allowed for a 16 x 12 image (max_triangles_per_pixel = 16"), std::string::npos) << what;
        // The bound it names is a tolerance that passes.
        const size_t at = what.find("expected --tol >= ");
        ASSERT_NE(at, std::string::npos) << what;
        const double least = std::strtod(what.c_str() + at + 18, nullptr);
        EXPECT_GT(least, 1e-9);
        EXPECT_NO_THROW(raster(ballScene(), least));
    }
}

TEST(RasterLimits, LimitsTableRaisesTheTriangleBudget) {
    // Refused at 3 triangles a pixel, drawn at 2000 (2000 x 192 pixels, times the
    // settled estimate's margin of 4: refused from about 1.5e6 estimated).
    // The refusal is reckoned with the scene's value, not the default 16.
    const double tol = 1e-9;
    try {
        (void)raster(ballScene("[limits]\nmax_triangles_per_pixel = 3\n"), tol);
        ADD_FAILURE() << "tol " << tol << " accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("(max_triangles_per_pixel = 3 "), std::string::npos) << e.what();
    }
    // A raised budget draws what it estimates past the default's 16 a pixel.
    const auto d = raster(ballScene("[limits]\nmax_triangles_per_pixel = 2000\n"), 7e-5);
    EXPECT_GT(d->stats.estimatedTriangles, 100000 + 16 * 16 * 12);
    EXPECT_GT(d->stats.triangles, 16 * 16 * 12);
}
