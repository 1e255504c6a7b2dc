// The validation suite (docs/projection.md): the forward mapping and the ray tracer must
// draw the same picture. Every scene under scenes/validation/ is ray-traced and
// rasterized at tol 0.02 px and compared with compareRenders:
//   - id mismatch <= 0.5 %, and >= 95 % of the mismatched pixels near a silhouette;
//   - where the ids agree, depth relative error <= 1e-3, unless the two depths are
//     within what the screen tolerance allows there (see depthCheck): a hit may
//     land up to tol pixels from the pixel center in either renderer, and where a
//     ray grazes a surface tol pixels are a large step in depth;
//   - closed meshes (an icosphere and a torus, written as OBJ here) under the
//     spherical and inverse presets show no background pixel inside them;
//   - a fold (cylinder surface, n = -2, wide field of view) agrees on the ids
//     under the principal-sheet rule.
// DISABLED_Table prints the figures of the report (with timings, which never go
// into asserted tests): run with --gtest_also_run_disabled_tests.
#include "cezanne/composite/fit.h"
#include "cezanne/image/compare.h"
#include "cezanne/raster/raster.h"
#include "cezanne/raster/tessellate.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>

using namespace cz;

namespace {

constexpr double kTol = 0.02;              // pixels, both renderers
constexpr double kMaxIdMismatch = 0.005;   // fraction of all pixels
constexpr double kMinNearSilhouette = 0.95;
constexpr double kMaxDepthRel = 1e-3;

const std::filesystem::path kScenes =
    std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "validation";

struct Both {
    Scene scene;
    ResolvedScene rs;
    Image traced, rastered;
    RenderStats renderStats;
    RasterStats rasterStats;
};

std::unique_ptr<Both> renderBoth(Scene scene, double tol = kTol, double rasterTol = -1.0) {
    auto b = std::make_unique<Both>();
    b->scene = std::move(scene);
    b->rs = resolveScene(b->scene);
    const EmbreeScene es(b->rs);
    fitProjections(b->rs, es);
    RenderSettings rset;
    rset.ray.tol = tol;
    rset.quiet = true;
    rset.seed = b->scene.image.seed;
    b->traced = renderImage(b->rs, es, rset, &b->renderStats);
    RasterSettings aset;
    aset.tol = rasterTol > 0.0 ? rasterTol : tol;
    aset.quiet = true;
    aset.seed = b->scene.image.seed;
    b->rastered = rasterImage(b->rs, es, aset, &b->rasterStats);
    return b;
}

LoadedRender loaded(const Image& image, bool residual) {
    LoadedRender r;
    r.image = image;
    r.present.fill(true);
    r.present[14] = residual;  // kChannelNames[14] == "residual"
    r.meta.hasResidual = residual;
    return r;
}

CompareResult compare(const Both& b) {
    return compareRenders(loaded(b.traced, true), loaded(b.rastered, false), 1, "render", "raster");
}

bool sameId(const Pixel& a, const Pixel& b) {
    return a.objectId == b.objectId && a.instanceId == b.instanceId;
}

// The raster's own reprojection error at pixel (i, j): |T(P) - X| in pixels.
double rasterResidualAt(const ResolvedScene& rs, const Image& img, int i, int j) {
    const Pixel& p = img.at(i, j);
    const ResolvedProjection& rp = rs.projections[size_t(p.projectionId)];
    const Vec3 eye = rs.camera.toEye(Vec3(p.px, p.py, p.pz));
    const Vec2 x =
        rs.window.imagePoint(rp.placement.apply(rp.model.forward(eye)), img.width, img.height);
    return glm::length(x - Vec2(i + 0.5, j + 0.5));
}

ErrorStats rasterResidual(const ResolvedScene& rs, const Image& img) {
    ErrorStats e;
    double sum = 0.0;
    for (int j = 0; j < img.height; ++j)
        for (int i = 0; i < img.width; ++i) {
            if (img.at(i, j).objectId < 0) continue;
            const double r = rasterResidualAt(rs, img, i, j);
            e.max = std::max(e.max, r), sum += r, ++e.count;
        }
    e.mean = e.count ? sum / double(e.count) : 0.0;
    return e;
}

// Depth where the ids agree. A pixel passes when the relative error is within
// kMaxDepthRel, or when both hits are within the screen tolerance: the tracer's
// residual and the raster's reprojection |T(P) - X| both <= tol. Then both are
// points of the same object that land within tol pixels of the pixel center,
// and their depths differ only because the warped ray grazes the surface there,
// where tol pixels on the screen are a long way in depth. (Measured with an
// exact crossing of the warped ray, see the report; neither renderer is wrong.)
struct DepthCheck {
    int agreeing = 0;
    double rawMax = 0.0;     // max relative error, all agreeing pixels
    int overBound = 0;       // pixels above kMaxDepthRel
    int unexplained = 0;     // of those, a hit beyond tol
};

DepthCheck depthCheck(const Both& b, double tol) {
    DepthCheck c;
    const Image &a = b.traced, &r = b.rastered;
    const double within = tol * 1.001 + 1e-4;  // P is stored in floats
    for (int j = 0; j < a.height; ++j)
        for (int i = 0; i < a.width; ++i) {
            const Pixel &pa = a.at(i, j), &pb = r.at(i, j);
            if (pa.objectId < 0 || !sameId(pa, pb)) continue;
            ++c.agreeing;
            const double rel = std::abs(double(pa.z) - double(pb.z)) / pa.z;
            c.rawMax = std::max(c.rawMax, rel);
            if (rel <= kMaxDepthRel) continue;
            ++c.overBound;
            const double ra = pa.residual, rb = rasterResidualAt(b.rs, r, i, j);
            if (ra <= within && rb <= within) continue;
            ++c.unexplained;
            ADD_FAILURE() << "depth at pixel " << i << "," << j << ": render " << pa.z
                          << " (residual " << ra << " px), raster " << pb.z << " (residual " << rb
                          << " px), object " << pa.objectId;
        }
    return c;
}

const char* const kCases[] = {"perspective", "orthographic", "inverse", "accelerated",
                              "oblique", "spherical", "cylindrical", "bezier-concave",
                              "bezier-convex", "curved-c", "sphere-curved-c", "n-blend", "skew-pivot", "mesh"};

class Validation : public ::testing::TestWithParam<const char*> {};

}  // namespace

TEST_P(Validation, RasterAgreesWithTracer) {
    auto b = renderBoth(loadScene(kScenes / (std::string(GetParam()) + ".toml")));
    const CompareResult r = compare(*b);
    EXPECT_LE(r.idMismatch, kMaxIdMismatch);
    if (r.idMismatchPixels > 0) {
        EXPECT_GE(r.idMismatchNearSilhouette, kMinNearSilhouette);
    }
    const DepthCheck d = depthCheck(*b, kTol);
    EXPECT_EQ(d.unexplained, 0);
    // The tolerance clause is for the few pixels where a ray grazes a surface; a
    // bias in either renderer's depth would push many more over the bound.
    EXPECT_LE(d.overBound, std::max(2, d.agreeing / 20)) << "of " << d.agreeing;
    EXPECT_GT(d.agreeing, b->rs.width * b->rs.height / 8);
    EXPECT_EQ(r.depthRelErr.count, size_t(d.agreeing));
    // The scenes are fold-free: nothing was dropped off the principal sheet.
    EXPECT_EQ(b->rasterStats.offSheetTriangles, 0);
    EXPECT_EQ(b->renderStats.foldPixels, 0);
}

INSTANTIATE_TEST_SUITE_P(Scenes, Validation, ::testing::ValuesIn(kCases),
                         [](const auto& info) {
                             std::string n = info.param;
                             for (char& c : n)
                                 if (c == '-') c = '_';
                             return n;
                         });

namespace {

void writeObj(const std::filesystem::path& file, const TriangleMesh& mesh) {
    std::ofstream out(file);
    for (const Vec3& p : mesh.positions) out << "v " << p.x << ' ' << p.y << ' ' << p.z << '\n';
    for (const auto& t : mesh.triangles)
        out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
}

// A torus about the y axis: `major` around, `minor` across; closed, shared vertices.
TriangleMesh makeTorus(double major, double minor, int around, int across) {
    TriangleMesh m;
    for (int i = 0; i < around; ++i)
        for (int j = 0; j < across; ++j) {
            const double u = 2.0 * kPi * i / around, v = 2.0 * kPi * j / across;
            const double r = major + minor * std::cos(v);
            m.positions.push_back({r * std::cos(u), minor * std::sin(v), r * std::sin(u)});
        }
    auto id = [&](int i, int j) { return uint32_t((i % around) * across + (j % across)); };
    for (int i = 0; i < around; ++i)
        for (int j = 0; j < across; ++j) {
            m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    return m;
}

struct ClosedCase {
    const char* mesh;
    const char* preset;
};

void PrintTo(const ClosedCase& c, std::ostream* os) { *os << c.mesh << " under " << c.preset; }

class ClosedMesh : public ::testing::TestWithParam<ClosedCase> {};

}  // namespace

// No background pixel inside a closed mesh: wherever the tracer sees the mesh at
// a pixel and at all 8 of its neighbours, the raster covers all 16 samples of the
// pixel (16 per pixel, so that a crack has many more chances to show). For the
// icosphere also without the tracer: every background pixel of the raster is
// connected to the image border through background pixels.
TEST_P(ClosedMesh, ShowsNoBackgroundInside) {
    const ClosedCase c = GetParam();
    const auto dir = std::filesystem::temp_directory_path() /
                     ("cz_validation_" + std::string(c.mesh) + "_" + c.preset);
    std::filesystem::create_directories(dir);
    const bool sphere = std::string(c.mesh) == "icosphere";
    writeObj(dir / "mesh.obj",
             sphere ? makeIcosphere(Vec3(0.0), 1.0, 2) : makeTorus(1.0, 0.4, 40, 20));
    const std::string toml =
        "[image]\nwidth = 120\nheight = 90\nspp = 16\n[camera]\neye = [0.4, 1.6, 3.6]\n"
        "look_at = [0, 0, 0]\nfov = 45\n[[object]]\nshape = \"mesh\"\nfile = \"mesh.obj\"\n"
        "rotate = [1, 0, 0, 20]\n[[projection]]\npreset = \"" + std::string(c.preset) + "\"\n";
    auto b = renderBoth(parseScene(toml, "closed.toml", dir));
    const int W = b->rs.width, H = b->rs.height;
    int inside = 0, holes = 0;
    for (int j = 1; j < H - 1; ++j)
        for (int i = 1; i < W - 1; ++i) {
            bool all = true;
            for (int dj = -1; dj <= 1; ++dj)
                for (int di = -1; di <= 1; ++di)
                    all &= b->traced.at(i + di, j + dj).objectId == 0.0f;
            if (!all) continue;
            ++inside;
            if (b->rastered.at(i, j).objectId != 0.0f || b->rastered.at(i, j).a != 1.0f) {
                ++holes;
                ADD_FAILURE() << "hole at pixel " << i << "," << j;
            }
        }
    EXPECT_GT(inside, W * H / 10);
    EXPECT_EQ(holes, 0);
    if (sphere) {
        std::vector<char> reached(size_t(W) * H, 0);
        std::vector<std::pair<int, int>> stack;
        auto visit = [&](int i, int j) {
            if (i < 0 || j < 0 || i >= W || j >= H) return;
            char& r = reached[size_t(j) * W + i];
            if (r || b->rastered.at(i, j).objectId >= 0) return;
            r = 1;
            stack.push_back({i, j});
        };
        for (int i = 0; i < W; ++i) visit(i, 0), visit(i, H - 1);
        for (int j = 0; j < H; ++j) visit(0, j), visit(W - 1, j);
        while (!stack.empty()) {
            const auto [i, j] = stack.back();
            stack.pop_back();
            visit(i + 1, j), visit(i - 1, j), visit(i, j + 1), visit(i, j - 1);
        }
        int enclosed = 0;
        for (int j = 0; j < H; ++j)
            for (int i = 0; i < W; ++i)
                enclosed += b->rastered.at(i, j).objectId < 0 && !reached[size_t(j) * W + i];
        EXPECT_EQ(enclosed, 0);
    }
    std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Meshes, ClosedMesh,
                         ::testing::Values(ClosedCase{"icosphere", "spherical"},
                                           ClosedCase{"icosphere", "inverse"},
                                           ClosedCase{"torus", "spherical"},
                                           ClosedCase{"torus", "inverse"}),
                         [](const auto& info) {
                             return std::string(info.param.mesh) + "_" + info.param.preset;
                         });

// A fold: both renderers draw only the principal sheet, so they agree on the ids.
TEST(ValidationFold, AgreesUnderThePrincipalSheetRule) {
    auto b = renderBoth(loadScene(kScenes / "fold.toml"));
    EXPECT_GT(b->rasterStats.offSheetTriangles, 0);  // there is something beyond the fold
    EXPECT_GT(b->renderStats.foldPixels, 0);
    const CompareResult r = compare(*b);
    EXPECT_LE(r.idMismatch, kMaxIdMismatch);
    if (r.idMismatchPixels > 0) {
        EXPECT_GE(r.idMismatchNearSilhouette, kMinNearSilhouette);
    }
    EXPECT_GT(r.depthRelErr.count, size_t(b->rs.width * b->rs.height / 4));
    EXPECT_EQ(depthCheck(*b, kTol).unexplained, 0);
}

// The figures of the report: the validation table, and the error against tol for
// one scene. Timings: run alone, on an otherwise idle machine.
TEST(ValidationReport, DISABLED_Table) {
    std::printf("%-15s %9s %6s %9s %9s %5s %8s %9s %9s %9s\n", "case", "id_mism", "near",
                "depth_max", "depth_mean", "over", "tris", "raster_s", "render_s", "resid_ras");
    std::vector<std::string> names(std::begin(kCases), std::end(kCases));
    names.push_back("fold");
    for (const std::string& name : names) {
        auto b = renderBoth(loadScene(kScenes / (name + ".toml")));
        const CompareResult r = compare(*b);
        const DepthCheck d = depthCheck(*b, kTol);
        const ErrorStats res = rasterResidual(b->rs, b->rastered);
        std::printf("%-15s %9.5f %6.3f %9.2e %9.2e %5d %8ld %9.4f %9.4f %9.4f\n", name.c_str(),
                    r.idMismatch, r.idMismatchPixels ? r.idMismatchNearSilhouette : 1.0,
                    r.depthRelErr.max, r.depthRelErr.mean, d.overBound, b->rasterStats.triangles,
                    b->rasterStats.seconds, b->renderStats.seconds, res.max);
    }

    // Error against tol on one scene with bent rays, at 320x240, against a
    // ray-traced reference at a very fine tol.
    const std::string scene = "n-blend";
    auto sweepScene = [&] {
        Scene sc = loadScene(kScenes / (scene + ".toml"));
        sc.image.width = 320, sc.image.height = 240;
        return sc;
    };
    auto ref = renderBoth(sweepScene(), 0.001);
    std::printf("\nscene %s at 320x240, reference: render at tol 0.001\n", scene.c_str());
    std::printf("%-6s | %9s %9s %9s %9s %8s %9s | %9s %9s %9s %9s %8s %9s\n", "tol", "ras_idm",
                "ras_dmean", "ras_dmax", "ras_resid", "tris", "ras_s", "ren_idm", "ren_dmean",
                "ren_dmax", "ren_resid", "chord/px", "ren_s");
    for (const double tol : {1.0, 0.3, 0.1, 0.03}) {
        auto b = renderBoth(sweepScene(), tol);
        const auto refLoaded = loaded(ref->traced, true);
        const CompareResult ra = compareRenders(refLoaded, loaded(b->rastered, false), 1);
        const CompareResult rt = compareRenders(refLoaded, loaded(b->traced, true), 1);
        const ErrorStats res = rasterResidual(b->rs, b->rastered);
        std::printf(
            "%-6.2f | %9.5f %9.2e %9.2e %9.4f %8ld %9.4f | %9.5f %9.2e %9.2e %9.4f %8.3f %9.4f\n",
            tol, ra.idMismatch, ra.depthRelErr.mean, ra.depthRelErr.max, res.max,
            b->rasterStats.triangles, b->rasterStats.seconds, rt.idMismatch, rt.depthRelErr.mean,
            rt.depthRelErr.max, b->renderStats.residualMax,
            double(b->renderStats.chords) / double(b->renderStats.pixels), b->renderStats.seconds);
    }
}
