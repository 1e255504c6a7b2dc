// compare (docs/outputs.md): metrics on identical and hand-made image pairs, bad input, the
// thresholds, the JSON, the diff picture and the exit codes of `cezanne compare`.
#include "cezanne/common/error.h"
#include "cezanne/image/compare.h"
#include "cezanne/image/exr.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

constexpr int W = 64, H = 48;

cz::LoadedRender loaded(const cz::Image& img, bool residual = true) {
    cz::LoadedRender r;
    r.image = img;
    r.present.fill(true);
    r.present[14] = residual;
    r.meta.hasResidual = residual;
    return r;
}

// A: one object (id 0, instance 0) on x in [8, 40), y in [8, 40), Z = 4, grey 0.5.
cz::Image baseImage() {
    cz::Image img(W, H);
    for (int j = 0; j < H; ++j)
        for (int i = 0; i < W; ++i) {
            cz::Pixel& p = img.at(i, j);
            p.r = p.g = p.b = 0.5f;
            p.residual = 9.0f;  // background residual must not count
            if (i >= 8 && i < 40 && j >= 8 && j < 40) {
                p.z = 4.0f;
                p.objectId = 0;
                p.instanceId = 0;
                p.residual = 0.1f;
            }
        }
    return img;
}

// B: A with a 7x7 block of instance 1 at [20, 27)^2 (49 mismatched, of which the
// inner 3x3 lies two pixels from any boundary), the object one column wider (32
// mismatched, all at the silhouette), and depth off by 1e-3 on rows 30 and 31.
cz::Image shiftedImage() {
    cz::Image img = baseImage();
    for (int j = 20; j < 27; ++j)
        for (int i = 20; i < 27; ++i) img.at(i, j).instanceId = 1;
    for (int j = 8; j < 40; ++j) {
        cz::Pixel& p = img.at(40, j);
        p.z = 4.0f;
        p.objectId = 0;
        p.instanceId = 0;
    }
    for (int j = 30; j < 32; ++j)
        for (int i = 8; i < 40; ++i) img.at(i, j).z = 4.004f;
    return img;
}

class CompareTest : public ::testing::Test {
protected:
    fs::path dir;
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir = fs::temp_directory_path() /
              ("cz_compare_" + std::to_string(::getpid()) + "_" + info->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    // Runs `cezanne compare ARGS`, stdout to out.txt; returns the exit code.
    int cli(const std::string& args) {
        const std::string cmd = std::string(CZ_BINARY) + " compare " + args + " > " +
                                (dir / "out.txt").string() + " 2> " + (dir / "err.txt").string();
        const int status = std::system(cmd.c_str());
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    std::string text(const std::string& name) const {
        std::ifstream f(dir / name);
        return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
    }
};

}  // namespace

TEST_F(CompareTest, IdenticalImagesAgree) {
    const cz::LoadedRender a = loaded(shiftedImage());
    const cz::CompareResult r = cz::compareRenders(a, a, 1);
    EXPECT_EQ(r.width, W);
    EXPECT_EQ(r.height, H);
    EXPECT_EQ(r.idMismatchPixels, 0u);
    EXPECT_EQ(r.idMismatch, 0.0);
    EXPECT_EQ(r.idMismatchNearSilhouette, 0.0);
    EXPECT_EQ(r.depthRelErr.max, 0.0);
    EXPECT_EQ(r.depthRelErr.mean, 0.0);
    EXPECT_EQ(r.depthRelErr.count, size_t(32 * 33));
    EXPECT_EQ(r.colorRmse, 0.0);
    EXPECT_TRUE(std::isinf(r.psnr) && r.psnr > 0);
    const std::string json = cz::compareJson(r, {});
    EXPECT_NE(json.find("\"psnr\": null"), std::string::npos) << json;
    EXPECT_NE(json.find("\"pass\": true"), std::string::npos) << json;
}

TEST_F(CompareTest, KnownDifferences) {
    const cz::LoadedRender a = loaded(baseImage());
    const cz::LoadedRender b = loaded(shiftedImage(), false);
    const cz::CompareResult r = cz::compareRenders(a, b, 2);

    EXPECT_EQ(r.idMismatchPixels, 81u);
    EXPECT_DOUBLE_EQ(r.idMismatch, 81.0 / (W * H));
    EXPECT_EQ(r.idMismatchNearSilhouettePixels, 72u);
    EXPECT_DOUBLE_EQ(r.idMismatchNearSilhouette, 72.0 / 81.0);

    // 32 x 32 object pixels less the 49 of the block agree; 64 of them are off.
    const double e = (double(4.004f) - 4.0) / 4.0;
    EXPECT_EQ(r.depthRelErr.count, 975u);
    EXPECT_NEAR(r.depthRelErr.max, e, 1e-12);
    EXPECT_NEAR(r.depthRelErr.mean, 64.0 * e / 975.0, 1e-12);

    EXPECT_EQ(r.colorRmse, 0.0);  // same colour everywhere
    ASSERT_TRUE(r.residualA.has_value());
    EXPECT_FALSE(r.residualB.has_value());
    EXPECT_EQ(r.residualA->count, 1024u);
    EXPECT_NEAR(r.residualA->max, 0.1, 1e-7);
    EXPECT_NEAR(r.residualA->mean, 0.1, 1e-7);

    // Swapped, the depth error is relative to the other Z.
    const cz::CompareResult s = cz::compareRenders(b, a, 0);
    EXPECT_EQ(s.idMismatchPixels, 81u);
    EXPECT_NEAR(s.depthRelErr.max, (double(4.004f) - 4.0) / double(4.004f), 1e-12);
}

TEST_F(CompareTest, ColourRmseAndPsnr) {
    cz::Image ia = baseImage(), ib = baseImage();
    ib.at(0, 0).r = 0.8f;
    ib.at(5, 5).b = 0.1f;
    const cz::CompareResult r = cz::compareRenders(loaded(ia), loaded(ib));
    const double d1 = double(0.8f) - 0.5, d2 = 0.5 - double(0.1f);
    const double rmse = std::sqrt((d1 * d1 + d2 * d2) / (3.0 * W * H));
    EXPECT_NEAR(r.colorRmse, rmse, 1e-6 * rmse);
    EXPECT_NEAR(r.psnr, 20.0 * std::log10(1.0 / rmse), 1e-4);
    EXPECT_EQ(r.idMismatchPixels, 0u);
}

TEST_F(CompareTest, BadInput) {
    const cz::LoadedRender a = loaded(baseImage());
    const cz::LoadedRender small = loaded(cz::Image(32, 48));
    try {
        cz::compareRenders(a, small, 0, "a.exr", "small.exr");
        ADD_FAILURE() << "sizes differ but no error";
    } catch (const cz::InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("small.exr"), std::string::npos) << msg;
        EXPECT_NE(msg.find("32 x 48"), std::string::npos) << msg;
    }

    cz::LoadedRender noIds = loaded(baseImage());
    noIds.present[11] = false;  // objectId
    noIds.present[4] = false;   // Z
    try {
        cz::compareRenders(a, noIds, 0, "a.exr", "rgb.exr");
        ADD_FAILURE() << "channels missing but no error";
    } catch (const cz::InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("rgb.exr"), std::string::npos) << msg;
        EXPECT_NE(msg.find("objectId"), std::string::npos) << msg;
        EXPECT_NE(msg.find("Z"), std::string::npos) << msg;
        EXPECT_EQ(msg.find("instanceId,"), std::string::npos) << msg;  // that one is there
    }
}

TEST_F(CompareTest, Thresholds) {
    const cz::CompareResult r =
        cz::compareRenders(loaded(baseImage()), loaded(shiftedImage()));
    EXPECT_TRUE(cz::failedThresholds(r, {}).empty());
    cz::CompareThresholds t;
    t.idMismatch = 0.05;   // 81 / 3072 = 0.026
    t.depthRel = 2e-3;     // max is 1e-3
    t.rmse = 0.0;
    EXPECT_TRUE(cz::failedThresholds(r, t).empty());
    t.idMismatch = 0.02;
    t.depthRel = 5e-4;
    const auto f = cz::failedThresholds(r, t);
    ASSERT_EQ(f.size(), 2u);
    EXPECT_EQ(f[0].rfind("id_mismatch ", 0), 0u) << f[0];
    EXPECT_EQ(f[1].rfind("depth_rel_err.max ", 0), 0u) << f[1];
    const std::string json = cz::compareJson(r, f);
    EXPECT_NE(json.find("\"pass\": false"), std::string::npos) << json;
    EXPECT_NE(json.find("\"id_mismatch_pixels\": 81"), std::string::npos) << json;
    EXPECT_NE(json.find("\"residual_a\": {"), std::string::npos) << json;
}

TEST_F(CompareTest, DiffPicture) {
    const cz::LoadedRender a = loaded(baseImage());
    const cz::LoadedRender b = loaded(shiftedImage());
    cz::writePng(dir / "diff.png", cz::compareDiffImage(a, b));
    auto in = OIIO::ImageInput::open((dir / "diff.png").string());
    ASSERT_TRUE(in);
    std::vector<unsigned char> px(size_t(W * H * 3));
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
    auto rgb = [&](int i, int j) {
        const size_t k = (size_t(j) * W + i) * 3;
        return std::array<int, 3>{px[k], px[k + 1], px[k + 2]};
    };
    EXPECT_EQ(rgb(23, 23), (std::array<int, 3>{255, 0, 255}));  // block: ids differ
    EXPECT_EQ(rgb(40, 10), (std::array<int, 3>{255, 0, 255}));  // silhouette moved
    EXPECT_EQ(rgb(1, 1), (std::array<int, 3>{48, 48, 48}));     // background
    EXPECT_EQ(rgb(10, 10), (std::array<int, 3>{0, 0, 0}));      // same depth
    // 1e-3 is three quarters up the log scale from 1e-6 to 1e-2: red, half green.
    const auto hot = rgb(10, 30);
    EXPECT_EQ(hot[0], 255);
    EXPECT_NEAR(hot[1], 127, 2);
    EXPECT_EQ(hot[2], 0);
}

TEST_F(CompareTest, CommandExitCodes) {
    cz::RenderMetadata meta;
    meta.scene = "test.toml";
    cz::writeRender(dir / "a.exr", baseImage(), meta);
    cz::writeRender(dir / "b.exr", shiftedImage(), meta);
    const std::string a = (dir / "a.exr").string(), b = (dir / "b.exr").string();

    // Each run of the executable costs most of a second (it loads OIIO's plugins), so
    // the cases are few and each checks several things.
    EXPECT_EQ(cli(a + " " + b), 0) << text("err.txt");
    EXPECT_NE(text("out.txt").find("81 pixels"), std::string::npos) << text("out.txt");

    EXPECT_EQ(cli(a + " " + b + " --json --fail-id-mismatch 0.01"), 1) << text("err.txt");
    const std::string json = text("out.txt");
    EXPECT_EQ(json.front(), '{');
    for (const char* key : {"\"width\": 64", "\"height\": 48", "\"id_mismatch\"",
                            "\"id_mismatch_near_silhouette\"", "\"depth_rel_err\": {\"mean\"",
                            "\"color_rmse\"", "\"psnr\"", "\"residual_a\"", "\"residual_b\"",
                            "\"pass\": false", "\"id_mismatch_pixels\": 81"})
        EXPECT_NE(json.find(key), std::string::npos) << key << " in " << json;

    const fs::path diff = dir / "d" / "diff.png";
    EXPECT_EQ(cli(a + " " + b + " --fail-id-mismatch 0.05 --fail-depth-rel 0.01 --fail-rmse 0" +
                  " --quiet --diff " + diff.string()),
              0) << text("err.txt");
    EXPECT_TRUE(fs::exists(diff));
    EXPECT_EQ(text("out.txt"), "");  // --quiet
    EXPECT_EQ(cli(a + " " + b + " --fail-depth-rel 1e-4"), 1);

    // Bad input: a missing file, another size, a bad argument, a diff onto an input.
    EXPECT_EQ(cli(a + " " + (dir / "missing.exr").string()), 2);
    EXPECT_NE(text("err.txt").find("missing.exr"), std::string::npos) << text("err.txt");
    cz::writeRender(dir / "small.exr", cz::Image(8, 8), meta);
    EXPECT_EQ(cli(a + " " + (dir / "small.exr").string()), 2);
    EXPECT_EQ(cli(a + " " + b + " --fail-rmse nope"), 2);
    EXPECT_EQ(cli(a + " " + b + " --diff " + a), 2);
    EXPECT_TRUE(cz::readRender(a).image.width == W);  // the input is untouched
}
