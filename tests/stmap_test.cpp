// STMaps: a perspective plate warped through the map matches the direct render of
// the projection (RMSE, id agreement); the map of perspective is the identity;
// `cezanne stmap` refuses projections whose pixels have no single plate position.
#include "cezanne/cli/scene_setup.h"
#include "cezanne/composite/stmap.h"
#include "cezanne/image/exr.h"
#include "cezanne/scene/parse.h"
#include "cezanne/trace/render.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

using namespace cz;
namespace fs = std::filesystem;

namespace {

Scene validationScene(const std::string& name) {
    return loadScene(fs::path(CZ_SOURCE_DIR) / "scenes" / "validation" / (name + ".toml"));
}

Image renderOf(Scene scene, int spp) {
    scene.image.spp = spp;
    auto loaded = resolveLoaded(std::move(scene), {});
    RenderSettings settings;
    settings.quiet = true;
    RenderStats stats;
    return renderImage(loaded->resolved, *loaded->embree, settings, &stats);
}

// The perspective plate a map refers to: the scene's camera, the perspective
// preset, the plate's size and fov.
Image plateOf(Scene scene, const PlateDesc& plate, int spp) {
    scene.image.width = plate.width;
    scene.image.height = plate.height;
    scene.camera.fov = plate.renderFov;
    ProjectionDesc persp;
    persp.name = scene.projections[0].name;
    persp.preset = "perspective";
    persp.loc = scene.projections[0].loc;
    scene.projections[0] = persp;
    return renderOf(std::move(scene), spp);
}

Stmap mapOf(const Scene& scene, const StmapSettings& settings) {
    auto loaded = resolveLoaded(scene, {});
    return makeStmap(loaded->resolved, settings);
}

struct WarpScore {
    double rmse = 0;       // over R, G, B of the mapped pixels
    double idAgree = 0;    // share of mapped pixels whose (objectId, instanceId) match
    long pixels = 0;       // mapped pixels (A = 1, inside the plate)
};

// Warps `plate` through `map` (bilinear colour, nearest ids, Nuke's convention)
// and scores it against `direct`.
WarpScore warpAndScore(const Image& plate, const Image& map, const Image& direct) {
    WarpScore w;
    double sum = 0;
    long agree = 0;
    for (int j = 0; j < map.height; ++j)
        for (int i = 0; i < map.width; ++i) {
            const Pixel& m = map.at(i, j);
            if (m.a != 1.0f) continue;
            const double x = m.r * plate.width, y = (1.0 - m.g) * plate.height;  // from the top
            if (!(x >= 0.5 && y >= 0.5 && x <= plate.width - 0.5 && y <= plate.height - 0.5)) continue;
            const int i0 = std::min(int(x - 0.5), plate.width - 2), j0 = std::min(int(y - 0.5), plate.height - 2);
            const double fx = x - 0.5 - i0, fy = y - 0.5 - j0;
            const Pixel* q[4] = {&plate.at(i0, j0), &plate.at(i0 + 1, j0), &plate.at(i0, j0 + 1),
                                 &plate.at(i0 + 1, j0 + 1)};
            const double wts[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
            const Pixel& d = direct.at(i, j);
            const float Pixel::*ch[3] = {&Pixel::r, &Pixel::g, &Pixel::b};
            for (auto c : ch) {
                double v = 0;
                for (int k = 0; k < 4; ++k) v += wts[k] * (q[k]->*c);
                sum += (v - d.*c) * (v - d.*c);
            }
            const Pixel& nn = plate.at(std::min(int(x), plate.width - 1), std::min(int(y), plate.height - 1));
            if (nn.objectId == d.objectId && nn.instanceId == d.instanceId) ++agree;
            ++w.pixels;
        }
    if (w.pixels) {
        w.rmse = std::sqrt(sum / (3.0 * w.pixels));
        w.idAgree = double(agree) / w.pixels;
    }
    return w;
}

struct WarpCase {
    const char* scene;
    double overscan;
    bool pivotAtEye = false;  // skew_pivot = 0: a skewed perspective whose rays meet at the eye
};

}  // namespace

// The map of the perspective preset to a plate of the scene's own fov is the
// identity: pixel (i, j) looks at ((i + 0.5) / W, 1 - (j + 0.5) / H), and back.
// Landscape and portrait (the fov spans the shorter axis).
TEST(Stmap, PerspectiveIsTheIdentity) {
    for (const auto& [w, h] : {std::pair{96, 72}, std::pair{50, 80}}) {
        Scene scene = validationScene("perspective");
        scene.image.width = w;
        scene.image.height = h;
        const Stmap map = mapOf(scene, {});
        ASSERT_EQ(map.plate.width, w);
        ASSERT_EQ(map.plate.height, h);
        double worst = 0;
        for (const Image* img : {&map.forward, &map.inverse})
            for (int j = 0; j < img->height; ++j)
                for (int i = 0; i < img->width; ++i) {
                    const Pixel& p = img->at(i, j);
                    ASSERT_EQ(p.a, 1.0f);
                    worst = std::max({worst, std::abs(p.r - (i + 0.5) / img->width),
                                      std::abs(p.g - (1.0 - (j + 0.5) / img->height))});
                }
        EXPECT_LT(worst, 1e-6) << w << "x" << h;
    }
}

// A plate with overscan 2 sees the same directions at half the normalised offset
// from its center.
TEST(Stmap, OverscanHalvesTheOffsets) {
    const Scene scene = validationScene("perspective");
    StmapSettings s;
    s.overscan = 2.0;
    const Stmap map = mapOf(scene, s);
    EXPECT_EQ(map.plate.width, 2 * map.forward.width);
    for (int j = 0; j < map.forward.height; j += 7)
        for (int i = 0; i < map.forward.width; i += 5) {
            const Pixel& p = map.forward.at(i, j);
            EXPECT_NEAR(p.r - 0.5, 0.5 * ((i + 0.5) / map.forward.width - 0.5), 1e-6);
            EXPECT_NEAR(p.g - 0.5, 0.5 * (0.5 - (j + 0.5) / map.forward.height), 1e-6);
        }
}

// The forward map and the inverse compose to the identity where both are defined.
TEST(Stmap, InverseUndoesTheMap) {
    const Scene scene = validationScene("spherical");
    StmapSettings s;
    s.overscan = 1.5;
    const Stmap map = mapOf(scene, s);
    const Image& inv = map.inverse;
    double worst = 0;
    long n = 0;
    for (int j = 2; j < map.forward.height - 2; ++j)
        for (int i = 2; i < map.forward.width - 2; ++i) {
            const Pixel& p = map.forward.at(i, j);
            if (p.a != 1.0f) continue;
            // Bilinear lookup of the inverse at the plate position.
            const double x = p.r * inv.width - 0.5, y = (1.0 - p.g) * inv.height - 0.5;
            const int i0 = int(std::floor(x)), j0 = int(std::floor(y));
            if (i0 < 0 || j0 < 0 || i0 + 1 >= inv.width || j0 + 1 >= inv.height) continue;
            const double fx = x - i0, fy = y - j0;
            double back[2] = {0, 0};
            for (int k = 0; k < 4; ++k) {
                const Pixel& q = inv.at(i0 + (k & 1), j0 + (k >> 1));
                const double w = ((k & 1) ? fx : 1 - fx) * ((k >> 1) ? fy : 1 - fy);
                back[0] += w * q.r;
                back[1] += w * q.g;
            }
            worst = std::max({worst, std::abs(back[0] - (i + 0.5) / map.forward.width) * map.forward.width,
                              std::abs(back[1] - (1.0 - (j + 0.5) / map.forward.height)) * map.forward.height});
            ++n;
        }
    EXPECT_GT(n, 1000);
    EXPECT_LT(worst, 0.05) << "pixels";  // bilinear interpolation of a smooth map
}

// The warp test: the perspective plate, warped through the map, against the direct
// render of the projection. A map for the wrong plate fov must score far worse.
TEST(Stmap, WarpedPlateMatchesDirectRender) {
    const WarpCase cases[] = {{"spherical", 1.5}, {"cylindrical", 1.5}, {"skew-pivot", 2.0, true}};
    for (const WarpCase& c : cases) {
        Scene scene = validationScene(c.scene);
        if (c.pivotAtEye) scene.projections[0].skewPivot = 0.0;
        scene.image.width = 192;
        scene.image.height = 144;
        StmapSettings s;
        s.overscan = c.overscan;
        const Stmap map = mapOf(scene, s);
        const int spp = 4;
        const Image direct = renderOf(scene, spp);
        const Image plate = plateOf(scene, map.plate, spp);
        const WarpScore w = warpAndScore(plate, map.forward, direct);
        std::printf("[stmap] %s %dx%d, plate %dx%d fov %.4g (overscan %.3g), %d spp: RMSE %.4f, "
                    "id agreement %.4f over %ld pixels (%ld without a ray)\n",
                    c.scene, direct.width, direct.height, map.plate.width, map.plate.height,
                    map.plate.renderFov, c.overscan, spp, w.rmse, w.idAgree, w.pixels,
                    map.forwardUndefined);
        EXPECT_GT(w.pixels, long(0.9 * direct.width * direct.height)) << c.scene;
        EXPECT_LT(w.rmse, 0.03) << c.scene;
        EXPECT_GT(w.idAgree, 0.97) << c.scene;

        // The same plate through a map made for a plate of 10% more fov.
        StmapSettings wrong = s;
        wrong.plateFov = scene.camera.fov * 1.1;
        const Stmap off = mapOf(scene, wrong);
        const WarpScore bad = warpAndScore(plate, off.forward, direct);
        std::printf("[stmap] %s through a map for a 10%% wider plate fov: RMSE %.4f, id agreement "
                    "%.4f\n", c.scene, bad.rmse, bad.idAgree);
        EXPECT_GT(bad.rmse, 2.0 * w.rmse) << c.scene;
        EXPECT_LT(bad.idAgree, w.idAgree - 0.02) << c.scene;
    }
}

TEST(Stmap, RaysMeetAtEyeOnlyForCentralProjections) {
    for (const char* yes : {"perspective", "spherical", "cylindrical"}) {
        auto loaded = resolveLoaded(validationScene(yes), {});
        EXPECT_TRUE(raysMeetAtEye(loaded->resolved.projections[0].model)) << yes;
    }
    for (const char* no : {"orthographic", "oblique", "n-blend", "skew-pivot", "accelerated",
                           "inverse", "curved-c", "bezier-convex"}) {
        auto loaded = resolveLoaded(validationScene(no), {});
        EXPECT_FALSE(raysMeetAtEye(loaded->resolved.projections[0].model)) << no;
    }
}

namespace {

struct CliRun {
    int status = 0;
    std::string err;
};

CliRun runStmap(const std::string& args) {
    const fs::path errFile = fs::temp_directory_path() / ("cz_stmap_err_" + std::to_string(::getpid()));
    const std::string cmd = std::string(CZ_BINARY) + " stmap " + args + " --quiet 2> " + errFile.string();
    CliRun r;
    const int status = std::system(cmd.c_str());
    r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    std::ifstream in(errFile);
    std::ostringstream s;
    s << in.rdbuf();
    r.err = s.str();
    fs::remove(errFile);
    return r;
}

}  // namespace

// Bending rays and straight rays that miss the eye: exit 2, one line, no file.
TEST(Stmap, CliRefusesWhereNoSingleMapExists) {
    const fs::path dir = fs::temp_directory_path() / ("cz_stmap_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const std::string src = std::string(CZ_SOURCE_DIR) + "/scenes/validation/";
    struct Case {
        const char* scene;
        const char* says;
    } cases[] = {{"n-blend", "warped rays bend"},
                 {"orthographic", "parallel"},
                 {"skew-pivot", "skew pivots"}};
    for (const Case& c : cases) {
        const fs::path out = dir / (std::string(c.scene) + ".exr");
        const CliRun r = runStmap(src + c.scene + ".toml -o " + out.string());
        EXPECT_EQ(r.status, 2) << c.scene;
        EXPECT_EQ(r.err.rfind("cezanne: error: ", 0), 0u) << r.err;
        EXPECT_NE(r.err.find(c.says), std::string::npos) << r.err;
        EXPECT_NE(r.err.find("no single 2D map"), std::string::npos) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        EXPECT_FALSE(fs::exists(out)) << c.scene;
    }
    const CliRun bad = runStmap(src + "spherical.toml --overscan 0.5 -o " + (dir / "x.exr").string());
    EXPECT_EQ(bad.status, 2);
    EXPECT_NE(bad.err.find("--overscan"), std::string::npos) << bad.err;
    fs::remove_all(dir);
}

// The CLI writes the map and its inverse, 32-bit float, with the plate in the header.
TEST(Stmap, CliWritesMapAndInverse) {
    const fs::path dir = fs::temp_directory_path() / ("cz_stmap_w_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const fs::path out = dir / "map.exr";
    const CliRun r = runStmap(std::string(CZ_SOURCE_DIR) +
                              "/scenes/validation/spherical.toml --overscan 1.25 --width 80 "
                              "--height 60 -o " + out.string());
    ASSERT_EQ(r.status, 0) << r.err;
    const LoadedRender map = readRender(out);
    const LoadedRender inv = readRender(dir / "map.inverse.exr");
    EXPECT_EQ(map.image.width, 80);
    EXPECT_EQ(inv.image.width, 100);
    EXPECT_EQ(inv.image.height, 75);
    // The same numbers as the library's map.
    Scene scene = validationScene("spherical");
    scene.image.width = 80;
    scene.image.height = 60;
    StmapSettings s;
    s.overscan = 1.25;
    const Stmap lib = mapOf(scene, s);
    for (size_t k = 0; k < lib.forward.pixels.size(); ++k) {
        ASSERT_EQ(map.image.pixels[k].r, lib.forward.pixels[k].r);
        ASSERT_EQ(map.image.pixels[k].g, lib.forward.pixels[k].g);
    }
    bool found = false;
    for (const auto& [k, v] : map.meta.extra)
        if (k == "cezanne:stmap:plateSize") found = (v == "100 75");
    EXPECT_TRUE(found);
    fs::remove_all(dir);
}
