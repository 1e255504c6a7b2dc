// cezanne's mip-map: levels that keep the image's mean, texel-exact bilinear
// samples with periodic wrap, anisotropic filtering along the footprint's major
// axis, and agreement with OpenImageIO's TextureSystem on a grazing floor's footprints.
#include "cezanne/image/exr.h"
#include "cezanne/image/oiio_plugin.h"
#include "cezanne/texture/mipmap.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include <unistd.h>

using namespace cz;

namespace {

std::vector<float> randomRgb(int w, int h, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<float> rgb(size_t(w) * size_t(h) * 3);
    for (float& v : rgb) v = u(rng);
    return rgb;
}

Vec3 levelMean(const MipMap& m, int level) {
    Vec3 sum(0.0);
    for (int y = 0; y < m.height(level); ++y)
        for (int x = 0; x < m.width(level); ++x) sum += m.texel(level, x, y);
    return sum / double(m.width(level) * m.height(level));
}

// Stripes across u: texel column x is 1 where (x / 4) is odd, else 0.
MipMap stripes(int size) {
    std::vector<float> rgb(size_t(size) * size_t(size) * 3);
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
            for (int c = 0; c < 3; ++c) rgb[(size_t(y) * size + x) * 3 + c] = float((x / 4) % 2);
    return MipMap(size, size, rgb);
}

}  // namespace

// Odd sizes round down (37 x 20 -> 18 x 10 -> ... -> 1 x 1) and each level, a box
// resampling by area, keeps the mean of the image.
TEST(MipMap, LevelsHalveAndKeepTheMean) {
    const MipMap m(37, 20, randomRgb(37, 20, 3));
    const int w[] = {37, 18, 9, 4, 2, 1}, h[] = {20, 10, 5, 2, 1, 1};
    ASSERT_EQ(m.levels(), 6);
    const Vec3 mean = levelMean(m, 0);
    for (int l = 0; l < m.levels(); ++l) {
        EXPECT_EQ(m.width(l), w[l]);
        EXPECT_EQ(m.height(l), h[l]);
        EXPECT_NEAR(glm::length(levelMean(m, l) - mean), 0.0, 1e-5) << "level " << l;
    }
}

// A lookup without a footprint at a texel's centre is that texel, one period away
// too (u right, v up: row 0 is the top of the image).
TEST(MipMap, PointLookupIsTheTexelAndWraps) {
    const int W = 16, H = 8;
    const std::vector<float> rgb = randomRgb(W, H, 5);
    const MipMap m(W, H, rgb);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const Vec2 uv((x + 0.5) / W, 1.0 - (y + 0.5) / H);
            const Vec3 want(rgb[(size_t(y) * W + x) * 3], rgb[(size_t(y) * W + x) * 3 + 1], rgb[(size_t(y) * W + x) * 3 + 2]);
            EXPECT_NEAR(glm::length(m.filtered(uv, Vec2(0.0), Vec2(0.0)) - want), 0.0, 1e-6);
            EXPECT_NEAR(glm::length(m.filtered(uv + Vec2(3.0, -2.0), Vec2(0.0), Vec2(0.0)) - want), 0.0, 1e-5);
        }
    // Half-way between two texels: their mean, across the seam too.
    const Vec3 a = m.texel(0, W - 1, 0), b = m.texel(0, 0, 0);
    EXPECT_NEAR(glm::length(m.filtered(Vec2(0.0, 1.0 - 0.5 / H), Vec2(0.0), Vec2(0.0)) - 0.5 * (a + b)), 0.0, 1e-6);
}

// A footprint 8 texels long across the stripes (4 texels wide) averages them out; one
// as long along them, a texel across, keeps them: the probes follow the major
// axis, the level follows the minor one.
TEST(MipMap, AnisotropicAlongTheMajorAxis) {
    const int N = 64;
    const MipMap m = stripes(N);
    double acrossLo = 1e9, acrossHi = -1e9, alongLo = 1e9, alongHi = -1e9;
    for (int k = 0; k < 32; ++k) {
        const Vec2 uv((k + 0.5) / N, 0.37);
        const double across = m.filtered(uv, Vec2(8.0 / N, 0.0), Vec2(0.0, 1.0 / N)).x;
        const double along = m.filtered(uv, Vec2(0.0, 8.0 / N), Vec2(1.0 / N, 0.0)).x;
        acrossLo = std::min(acrossLo, across), acrossHi = std::max(acrossHi, across);
        alongLo = std::min(alongLo, along), alongHi = std::max(alongHi, along);
    }
    EXPECT_LT(acrossHi - acrossLo, 0.2);
    EXPECT_NEAR(0.5 * (acrossHi + acrossLo), 0.5, 0.1);
    EXPECT_GT(alongHi - alongLo, 0.7);
}

// On the footprints of a floor seen at a grazing angle (isotropic near the eye,
// stretched far from it), cezanne's lookups stay near OpenImageIO's TextureSystem
// (bilinear probes, at most 8, the same wrap and orientation).
TEST(MipMap, AgreesWithOpenImageIO) {
    const auto dir = std::filesystem::temp_directory_path() / ("cz-mipmap-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const auto path = dir / "noise.png";
    {
        // Smooth noise: a sum of a few periodic waves.
        const int N = 128;
        Image img(N, N);
        for (int y = 0; y < N; ++y)
            for (int x = 0; x < N; ++x) {
                const double u = 2.0 * kPi * x / N, v = 2.0 * kPi * y / N;
                Pixel& p = img.at(x, y);
                p.r = float(0.5 + 0.25 * std::sin(3 * u) + 0.2 * std::cos(7 * v + u));
                p.g = float(0.5 + 0.3 * std::sin(11 * u + 5 * v));
                p.b = float(0.5 + 0.2 * std::cos(2 * u - 9 * v));
                p.a = 1.0f;
            }
        writePng(path, img);
    }
    const OiioApi& api = oiio();
    TextureImage image;
    std::string error;
    void* handle = nullptr;
    ASSERT_TRUE(api.textureImage(path.string(), 0.0, true, &image, &error)) << error;
    ASSERT_TRUE(api.textureOpen(path.string(), 0.0, &handle, &error)) << error;
    const MipMap m(image.width, image.height, image.rgb);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    double diff = 0.0, spread = 0.0;
    const int n = 2000;
    for (int k = 0; k < n; ++k) {
        // A footprint of 0.5 to 16 texels across, stretched up to 8 times, turned.
        const double width = std::exp2(-1.0 + 5.0 * u(rng)) / image.width, stretch = 1.0 + 7.0 * u(rng);
        const double angle = 2.0 * kPi * u(rng);
        const Vec2 major = width * stretch * Vec2(std::cos(angle), std::sin(angle));
        const Vec2 minor = width * Vec2(-std::sin(angle), std::cos(angle));
        const Vec2 uv(u(rng), u(rng));
        const Vec3 mine = m.filtered(uv, major, minor);
        float rgb[3];
        api.textureLookup(handle, float(uv.x), float(1.0 - uv.y), float(major.x), float(-major.y), float(minor.x),
                          float(-minor.y), rgb);
        const Vec3 theirs(rgb[0], rgb[1], rgb[2]);
        const Vec3 point = m.filtered(uv, Vec2(0.0), Vec2(0.0));
        diff += glm::length(mine - theirs);
        spread += glm::length(point - theirs);
    }
    diff /= n, spread /= n;
    // Near OIIO, and much nearer than an unfiltered lookup is.
    EXPECT_LT(diff, 0.03);
    EXPECT_LT(diff, 0.4 * spread);
}
