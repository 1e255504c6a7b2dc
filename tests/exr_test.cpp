// Render outputs (docs/outputs.md): EXR round trip, the sRGB PNG, same bytes every time, no NaN
// in files, atomic writes, and readRender's refusals.
#include "cezanne/common/error.h"
#include "cezanne/image/exr.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

// A fresh folder per test, removed afterwards.
class ExrTest : public ::testing::Test {
protected:
    fs::path dir;
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir = fs::temp_directory_path() /
              ("cz_exr_" + std::to_string(::getpid()) + "_" + info->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    std::vector<std::string> listing() const {
        std::vector<std::string> names;
        for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename());
        std::sort(names.begin(), names.end());
        return names;
    }
};

// Every channel gets a distinct value per pixel so a swapped channel shows.
cz::Image testImage(int w = 64, int h = 48) {
    cz::Image img(w, h);
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) {
            float* v = reinterpret_cast<float*>(&img.at(i, j));
            for (int c = 0; c < cz::kPixelChannels; ++c)
                v[c] = float(c) * 1000.0f + float(j * w + i) * 0.25f + 0.125f;
            if ((i + j) % 7 == 0) img.at(i, j).z = INFINITY;
        }
    return img;
}

cz::RenderMetadata testMeta() {
    cz::RenderMetadata m;
    m.scene = "scenes/ball.toml";
    m.window = {-1.0f, 1.0f, -0.75f, 0.75f};
    m.depthRange = {2.0f, 30.0f};
    m.extra = {{"cezanne:spp", "4"}, {"cezanne:version", "0.1"}};
    return m;
}

std::string readBytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

}  // namespace

TEST_F(ExrTest, RoundTripsEveryChannelAndAttribute) {
    const cz::Image img = testImage();
    const cz::RenderMetadata meta = testMeta();
    cz::writeRender(dir / "out.exr", img, meta);
    ASSERT_TRUE(fs::exists(dir / "out.exr"));
    ASSERT_TRUE(fs::exists(dir / "out.png"));

    const cz::LoadedRender back = cz::readRender(dir / "out.exr");
    ASSERT_EQ(back.image.width, 64);
    ASSERT_EQ(back.image.height, 48);
    for (int c = 0; c < cz::kPixelChannels; ++c) EXPECT_TRUE(back.present[c]) << c;
    EXPECT_TRUE(back.has("residual"));
    EXPECT_FALSE(back.has("nonsense"));
    for (size_t i = 0; i < img.pixels.size(); ++i) {
        const float* a = reinterpret_cast<const float*>(&img.pixels[i]);
        const float* b = reinterpret_cast<const float*>(&back.image.pixels[i]);
        for (int c = 0; c < cz::kPixelChannels; ++c)
            ASSERT_EQ(a[c], b[c]) << "pixel " << i << " channel " << cz::kChannelNames[c];
    }
    EXPECT_EQ(back.meta.scene, meta.scene);
    EXPECT_EQ(back.meta.window, meta.window);
    EXPECT_EQ(back.meta.depthRange, meta.depthRange);
    EXPECT_TRUE(back.meta.hasResidual);
    auto extra = back.meta.extra;
    std::sort(extra.begin(), extra.end());
    EXPECT_EQ(extra, meta.extra);

    // The file itself: one part, float, zip, channels in kChannelNames' set, the
    // attributes as float arrays.
    auto in = OIIO::ImageInput::open((dir / "out.exr").string());
    ASSERT_TRUE(in);
    EXPECT_STREQ(in->format_name(), "openexr");
    const OIIO::ImageSpec& spec = in->spec();
    EXPECT_EQ(spec.nchannels, 16);
    EXPECT_EQ(spec.format, OIIO::TypeDesc::FLOAT);
    EXPECT_EQ(spec.get_string_attribute("compression"), "zip");
    EXPECT_FALSE(in->seek_subimage(1, 0));
    const OIIO::ParamValue* win = spec.find_attribute("cezanne:window");
    ASSERT_NE(win, nullptr);
    EXPECT_EQ(win->type().basetype, OIIO::TypeDesc::FLOAT);
    EXPECT_EQ(win->type().basevalues(), 4u);
    const OIIO::ParamValue* dr = spec.find_attribute("cezanne:depthRange");
    ASSERT_NE(dr, nullptr);
    EXPECT_EQ(dr->type().basetype, OIIO::TypeDesc::FLOAT);
    EXPECT_EQ(dr->type().basevalues(), 2u);
    EXPECT_EQ(spec.find_attribute("DateTime"), nullptr);  // no time stamp
}

TEST_F(ExrTest, LeavesResidualOutWhenAsked) {
    cz::RenderMetadata meta = testMeta();
    meta.hasResidual = false;
    cz::writeRender(dir / "r.exr", testImage(), meta);
    const cz::LoadedRender back = cz::readRender(dir / "r.exr");
    EXPECT_FALSE(back.has("residual"));
    EXPECT_TRUE(back.has("flags"));
    EXPECT_FALSE(back.meta.hasResidual);
    EXPECT_EQ(back.image.at(0, 0).residual, 0.0f);  // Pixel's default
    auto in = OIIO::ImageInput::open((dir / "r.exr").string());
    ASSERT_TRUE(in);
    EXPECT_EQ(in->spec().nchannels, 15);
}

TEST_F(ExrTest, PngIsSrgbEncoded) {
    cz::Image img(8, 4);
    for (auto& p : img.pixels) p.r = p.g = p.b = 0.214f;  // linear mid-grey
    img.at(1, 0).r = 1.0f;                               // white-ish, clamps
    img.at(2, 0).g = 7.0f;
    img.at(3, 0).b = -1.0f;
    img.at(4, 0).r = 0.002f;                              // the linear toe
    cz::writeRender(dir / "g.exr", img, testMeta());

    auto in = OIIO::ImageInput::open((dir / "g.png").string());
    ASSERT_TRUE(in);
    EXPECT_STREQ(in->format_name(), "png");
    ASSERT_EQ(in->spec().nchannels, 3);
    std::vector<unsigned char> px(8 * 4 * 3);
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
    EXPECT_NEAR(int(px[0]), 128, 1);
    EXPECT_EQ(px[1 * 3 + 0], 255);
    EXPECT_EQ(px[2 * 3 + 1], 255);
    EXPECT_EQ(px[3 * 3 + 2], 0);
    EXPECT_EQ(px[4 * 3 + 0], int(std::lround(0.002 * 12.92 * 255)));
    EXPECT_EQ(px[8 * 3 + 0], px[0]);  // second row, same grey

    EXPECT_FLOAT_EQ(cz::linearToSrgb(0.0f), 0.0f);
    EXPECT_FLOAT_EQ(cz::linearToSrgb(1.0f), 1.0f);
    EXPECT_NEAR(cz::linearToSrgb(0.5f), 0.735357f, 1e-5);
    EXPECT_EQ(cz::linearToSrgb(NAN), 0.0f);
}

TEST_F(ExrTest, WritePngAlone) {
    cz::Image img(4, 2);
    img.at(3, 1).r = 1.0f;
    cz::writePng(dir / "sub" / "alone.png", img);
    ASSERT_EQ(listing(), std::vector<std::string>{"sub"});
    auto in = OIIO::ImageInput::open((dir / "sub" / "alone.png").string());
    ASSERT_TRUE(in);
    std::vector<unsigned char> px(4 * 2 * 3);
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
    EXPECT_EQ(px[(1 * 4 + 3) * 3], 255);
    EXPECT_EQ(px[0], 0);
}

TEST_F(ExrTest, SameImageGivesSameBytes) {
    const cz::Image img = testImage();
    cz::writeRender(dir / "a.exr", img, testMeta());
    cz::writeRender(dir / "b.exr", img, testMeta());
    const std::string a = readBytes(dir / "a.exr"), b = readBytes(dir / "b.exr");
    ASSERT_GT(a.size(), 1000u);
    EXPECT_EQ(a, b);
    EXPECT_EQ(readBytes(dir / "a.png"), readBytes(dir / "b.png"));
    // Overwriting an existing output gives the same bytes again.
    cz::writeRender(dir / "a.exr", img, testMeta());
    EXPECT_EQ(readBytes(dir / "a.exr"), b);
    EXPECT_EQ(listing(), (std::vector<std::string>{"a.exr", "a.png", "b.exr", "b.png"}));
}

TEST_F(ExrTest, NoNanReachesTheFile) {
    cz::Image img = testImage(16, 8);
    for (auto& p : img.pixels) {
        p.r = NAN;
        p.z = NAN;
        p.nx = NAN;
        p.residual = NAN;
    }
    cz::writeRender(dir / "n.exr", img, testMeta());
    // Read with OIIO directly, not through readRender, so nothing in between could hide it.
    auto in = OIIO::ImageInput::open((dir / "n.exr").string());
    ASSERT_TRUE(in);
    const int nch = in->spec().nchannels;
    std::vector<float> data(size_t(16 * 8 * nch));
    ASSERT_TRUE(in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, data.data()));
    for (float v : data) ASSERT_FALSE(std::isnan(v));
    const auto& names = in->spec().channelnames;
    const size_t zc = size_t(std::find(names.begin(), names.end(), "Z") - names.begin());
    const size_t rc = size_t(std::find(names.begin(), names.end(), "R") - names.begin());
    ASSERT_LT(zc, names.size());
    EXPECT_EQ(data[zc], INFINITY);
    EXPECT_EQ(data[rc], 0.0f);
}

TEST_F(ExrTest, CreatesMissingFolders) {
    cz::writeRender(dir / "x" / "y" / "deep.exr", testImage(8, 8), testMeta());
    EXPECT_TRUE(fs::exists(dir / "x" / "y" / "deep.exr"));
    EXPECT_TRUE(fs::exists(dir / "x" / "y" / "deep.png"));
    EXPECT_EQ(fs::directory_iterator(dir / "x" / "y") != fs::directory_iterator(), true);
    EXPECT_EQ(std::distance(fs::directory_iterator(dir / "x" / "y"), fs::directory_iterator()), 2);
}

TEST_F(ExrTest, FailedWriteLeavesNothing) {
    { std::ofstream(dir / "plain") << "a regular file\n"; }
    EXPECT_THROW(cz::writeRender(dir / "plain" / "out.exr", testImage(8, 8), testMeta()),
                 cz::RenderError);
    EXPECT_THROW(cz::writePng(dir / "plain" / "out.png", testImage(8, 8)), cz::RenderError);
    EXPECT_EQ(listing(), std::vector<std::string>{"plain"});

    // The rename fails (a folder sits where the EXR goes): both temporaries go.
    fs::create_directories(dir / "busy.exr" / "keep");
    EXPECT_THROW(cz::writeRender(dir / "busy.exr", testImage(8, 8), testMeta()),
                 cz::RenderError);
    EXPECT_EQ(listing(), (std::vector<std::string>{"busy.exr", "plain"}));

    // A folder where the PNG goes: found before anything is renamed, nothing written.
    fs::create_directories(dir / "half.png" / "keep");
    EXPECT_THROW(cz::writeRender(dir / "half.exr", testImage(8, 8), testMeta()),
                 cz::RenderError);
    EXPECT_EQ(listing(), (std::vector<std::string>{"busy.exr", "half.png", "plain"}));

    cz::Image broken(8, 8);
    broken.pixels.resize(3);
    EXPECT_THROW(cz::writeRender(dir / "b.exr", broken, testMeta()), cz::RenderError);
    EXPECT_EQ(listing(), (std::vector<std::string>{"busy.exr", "half.png", "plain"}));
}

TEST_F(ExrTest, RefusesToOverwriteTheScene) {
    { std::ofstream(dir / "scene.exr") << "[camera]\n"; }
    cz::RenderMetadata meta = testMeta();
    meta.scene = (dir / "scene.exr").string();
    EXPECT_THROW(cz::writeRender(dir / "scene.exr", testImage(8, 8), meta), cz::InputError);
    EXPECT_EQ(readBytes(dir / "scene.exr"), "[camera]\n");
    EXPECT_THROW(cz::writeRender(dir / "out.png", testImage(8, 8), testMeta()), cz::InputError);
    EXPECT_EQ(listing(), std::vector<std::string>{"scene.exr"});
}

TEST_F(ExrTest, ReadRejectsBadFiles) {
    auto expectInputError = [](const fs::path& p, const std::string& needle) {
        try {
            cz::readRender(p);
            ADD_FAILURE() << "no error for " << p;
        } catch (const cz::InputError& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
            EXPECT_NE(msg.find(needle), std::string::npos) << msg;
        }
    };
    expectInputError(dir / "missing.exr", "no such file");
    { std::ofstream(dir / "text.exr") << "this is not an image\n"; }
    expectInputError(dir / "text.exr", "not an OpenEXR");
    cz::writePng(dir / "real.png", testImage(8, 8));
    fs::rename(dir / "real.png", dir / "fake.exr");
    expectInputError(dir / "fake.exr", "png");
    expectInputError(dir, "not a regular file");

    // An EXR without B.
    OIIO::ImageSpec spec(4, 4, 2, OIIO::TypeDesc::FLOAT);
    spec.channelnames = {"R", "G"};
    auto out = OIIO::ImageOutput::create("openexr");
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open((dir / "rg.exr").string(), spec));
    std::vector<float> zeros(4 * 4 * 2, 0.0f);
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, zeros.data()));
    ASSERT_TRUE(out->close());
    expectInputError(dir / "rg.exr", "'B' missing");

    // Truncated EXR: a cut-off cezanne file.
    cz::writeRender(dir / "whole.exr", testImage(), testMeta());
    const std::string bytes = readBytes(dir / "whole.exr");
    { std::ofstream(dir / "cut.exr", std::ios::binary) << bytes.substr(0, bytes.size() / 2); }
    EXPECT_THROW(cz::readRender(dir / "cut.exr"), cz::InputError);
}

TEST_F(ExrTest, ReadsAForeignRgbExr) {
    OIIO::ImageSpec spec(4, 2, 3, OIIO::TypeDesc::HALF);
    auto out = OIIO::ImageOutput::create("openexr");
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open((dir / "rgb.exr").string(), spec));
    std::vector<float> v(4 * 2 * 3, 0.5f);
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, v.data()));
    ASSERT_TRUE(out->close());
    const cz::LoadedRender r = cz::readRender(dir / "rgb.exr");
    EXPECT_TRUE(r.has("R") && r.has("G") && r.has("B"));
    EXPECT_FALSE(r.has("Z"));
    EXPECT_FALSE(r.has("objectId"));
    EXPECT_EQ(r.image.at(3, 1).g, 0.5f);
    EXPECT_EQ(r.image.at(3, 1).z, INFINITY);
    EXPECT_EQ(r.image.at(3, 1).objectId, -1.0f);
    EXPECT_TRUE(r.meta.scene.empty());
    EXPECT_EQ(r.meta.window, (std::array<float, 4>{}));
}
