// Lighting and the pixel filter (docs/lighting.md): area lights' penumbrae grow with
// their size and shrink to a point light's shadow, shadow rays stay within their
// budget, ambient occlusion darkens a corner, an environment lights a white sphere
// as the analytic integral says, the filters' offsets follow their densities and
// soften an edge with the radius, and all of it is the same at 1 and 2 threads;
// shadow streams return (mixed octants on a dirty stack, and the light scenes in
// the order that once stalled a coherent stream) under a watchdog.
#include "cezanne/common/error.h"
#include "cezanne/image/exr.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"
#include "cezanne/trace/sampler.h"
#include "render_toml.h"
#include "cezanne/trace/shade.h"
#include "test_dir.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>

using namespace cz;

namespace {

using Rendered = RenderedToml;

std::unique_ptr<Rendered> render(const std::string& toml, const std::filesystem::path& dir = ".",
                                 bool planTiles = true) {
    RenderSettings settings;
    settings.planTiles = planTiles;
    return renderToml(toml, settings, dir);
}

double lum(const Pixel& p) { return (double(p.r) + p.g + p.b) / 3.0; }

// A floor at y = 0 seen from straight above (orthographic, 16 pixels a world
// unit), a wall 1 high along x = 0, lit from above the left side by `light`: the
// wall's shadow edge falls at x = 1, and its penumbra spans half the light's width.
std::string shadowScene(const std::string& light, int spp = 16) {
    return "[image]\nwidth = 96\nheight = 8\nspp = " + std::to_string(spp) +
           "\n[camera]\neye = [0, 10, 0]\nlook_at = [0, 0, 0]\nup = [0, 0, -1]\nfov = 40\n"
           "[[projection]]\npreset = \"orthographic\"\nwindow = [-3, 3, -0.25, 0.25]\n"
           "[[object]]\nshape = \"box\"\nmin = [-8, -0.1, -4]\nmax = [8, 0, 4]\n"
           "[[object]]\nshape = \"box\"\nmin = [-0.05, 0, -4]\nmax = [0, 1, 4]\n" + light;
}

std::string rectLight(double size, int samples = 16, const std::string& extra = "") {
    return "[[light]]\ntype = \"rect\"\nposition = [-2, 3, 0]\ndirection = [0, -1, 0]\nup = [0, 0, -1]\nsize = [" +
           std::to_string(size) + ", " + std::to_string(size) + "]\nsamples = " + std::to_string(samples) + "\n" + extra;
}

// Pixels of the middle row where the light is partly hidden: the shadowed render
// over the same light without shadows is strictly between 5% and 95%.
int penumbraWidth(const std::string& light) {
    const auto lit = render(shadowScene(light)), open = render(shadowScene(light + "shadows = false\n"));
    const int j = lit->image.height / 2;
    int n = 0, dark = 0;
    for (int i = 0; i < lit->image.width; ++i) {
        const double v = lum(lit->image.at(i, j)) / lum(open->image.at(i, j));
        if (v > 0.05 && v < 0.95) ++n;
        if (v < 0.05) ++dark;
    }
    EXPECT_GT(dark, 4) << "no umbra";
    return n;
}

}  // namespace

TEST(AreaLight, PenumbraGrowsWithSize) {
    const int small = penumbraWidth(rectLight(0.5));
    const int large = penumbraWidth(rectLight(1.5));
    const int point = penumbraWidth("[[light]]\nposition = [-2, 3, 0]\n");
    EXPECT_LE(point, 1);
    EXPECT_NEAR(small, 0.5 / 2 * 16, 2.5);
    EXPECT_NEAR(large, 1.5 / 2 * 16, 3);
    EXPECT_GT(large, 2 * small);
}

TEST(AreaLight, TinyLightIsThePointLight) {
    const auto area = render(shadowScene(rectLight(1e-4)));
    const auto point = render(shadowScene("[[light]]\nposition = [-2, 3, 0]\n"));
    double worst = 0.0;
    for (size_t k = 0; k < area->image.pixels.size(); ++k)
        worst = std::max(worst, std::abs(lum(area->image.pixels[k]) - lum(point->image.pixels[k])));
    EXPECT_LT(worst, 1e-3);
}

TEST(AreaLight, DiskAndSphereLightsCastSoftShadows) {
    // Radius 0.75: 1.5 across, as the large rect; a disk's and a ball's edges are
    // thinner, so their 5 to 95% penumbrae are a little narrower.
    for (const std::string light : {"[[light]]\ntype = \"disk\"\nposition = [-2, 3, 0]\nradius = 0.75\n",
                                    "[[light]]\ntype = \"sphere\"\nposition = [-2, 3, 0]\nradius = 0.75\n"}) {
        const int w = penumbraWidth(light);
        EXPECT_GE(w, 4) << light;
        EXPECT_LE(w, 14) << light;
    }
}

TEST(AreaLight, ShadowRaysWithinBudget) {
    // 16 samples a light: at most 16 straight shadow rays a camera sample, traced.
    const auto r = render(shadowScene(rectLight(1.0, 16), 16));
    EXPECT_GT(r->stats.shadowRays, 0);
    EXPECT_LE(r->stats.shadowRays, 16L * r->stats.samples);
    // The floor faces the light everywhere: every sample traces all 16.
    EXPECT_GE(r->stats.shadowRays, 16L * r->stats.samples * 9 / 10);
}

TEST(AreaLight, OneSidedRect) {
    // A rect facing up lights nothing below it.
    const auto r = render(shadowScene(
        "[[light]]\ntype = \"rect\"\nposition = [-2, 3, 0]\ndirection = [0, 1, 0]\nup = [0, 0, -1]\n"));
    for (const Pixel& p : r->image.pixels) EXPECT_EQ(lum(p), 0.0);
}

TEST(AmbientOcclusion, DarkensACorner) {
    // A floor and a wall meeting at x = 0, seen from the front; ambient light only.
    auto scene = [](const std::string& extra) {
        return "[image]\nwidth = 64\nheight = 32\nspp = 4\n[camera]\neye = [3, 1, 6]\nlook_at = [1.5, 0.5, 0]\nfov = 50\n"
               "[[object]]\nshape = \"box\"\nmin = [0, -0.1, -3]\nmax = [6, 0, 3]\n"
               "[[object]]\nshape = \"box\"\nmin = [-0.1, 0, -3]\nmax = [0, 4, 3]\n"
               "[[light]]\ntype = \"ambient\"\nintensity = 1\nsamples = 64\n" + extra;
    };
    const auto ao = render(scene("occlusion_distance = 1.0\n"));
    const auto flat = render(scene(""));
    // The floor next to the wall against the floor far from it.
    auto floorAt = [&](const Rendered& r, double x) {
        double sum = 0.0;
        int n = 0;
        for (const Pixel& p : r.image.pixels)
            if (p.objectId == 0.0f && std::abs(p.px - x) < 0.1 && std::abs(p.pz) < 1.0) sum += lum(p), ++n;
        EXPECT_GT(n, 0);
        return sum / n;
    };
    const double corner = floorAt(*ao, 0.1), open = floorAt(*ao, 3.0);
    EXPECT_NEAR(open, 0.8, 0.02);  // nothing within the distance: the plain ambient
    EXPECT_LT(corner, 0.75 * open);
    // A floor point at the foot of a wall sees half its cosine-weighted hemisphere
    // blocked within the distance, up to the wall's grazing part: about 1/2.
    EXPECT_GT(corner, 0.3 * open);
    EXPECT_NEAR(floorAt(*flat, 0.1), floorAt(*flat, 3.0), 1e-6);
    EXPECT_GT(ao->stats.occlusionRays, 0);
    EXPECT_LE(ao->stats.occlusionRays, 64L * ao->stats.samples);
}

namespace {

// A lat-long map of radiance a + b y (y = cos theta, the world up component at
// each row's center), written as an EXR.
std::filesystem::path writeGradientMap(const std::filesystem::path& dir, double a, double b) {
    Image map(64, 32);
    for (int j = 0; j < map.height; ++j)
        for (int i = 0; i < map.width; ++i) {
            const double y = std::cos((j + 0.5) / map.height * kPi);
            Pixel& p = map.at(i, j);
            p.r = p.g = p.b = float(a + b * y);
        }
    const auto path = dir / "sky.exr";
    writeRender(path, map, RenderMetadata{});
    return path;
}

std::filesystem::path tempDir(const std::string& name) { return testDir("lighting-" + name); }

}  // namespace

TEST(Environment, WhiteSphereMatchesTheIntegral) {
    const auto dir = tempDir("env");
    writeGradientMap(dir, 1.0, 0.6);
    const auto r = render(
        "[image]\nwidth = 48\nheight = 48\nspp = 4\n[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\nfov = 30\n"
        "[[material]]\nname = \"white\"\ncolor = [1, 1, 1]\n"
        "[[object]]\nshape = \"sphere\"\nradius = 1\nmaterial = \"white\"\n"
        "[[light]]\ntype = \"environment\"\nmap = \"sky.exr\"\nsamples = 64\n",
        dir);
    // Lambert under radiance a + b w_y: (1/pi) int (a + b w_y) cos dw = a + (2/3) b n_y.
    double err = 0.0, worst = 0.0, bias = 0.0;
    int n = 0;
    for (const Pixel& p : r->image.pixels) {
        if (p.objectId != 0.0f || p.a < 1.0f) continue;
        const double want = 1.0 + 2.0 / 3.0 * 0.6 * p.ny;
        const double e = std::abs(lum(p) - want) / want;
        bias += (lum(p) - want) / want;
        err += e, worst = std::max(worst, e), ++n;
    }
    ASSERT_GT(n, 500);
    EXPECT_LT(std::abs(bias / n), 0.005);  // no bias: the estimate converges to the integral
    EXPECT_LT(err / n, 0.03);              // and the noise at 4 x 64 samples is small
    EXPECT_LT(worst, 0.12);
    // The background is the map: brighter looking up than down.
    EXPECT_GT(lum(r->image.at(24, 0)), lum(r->image.at(24, 47)));
    EXPECT_NEAR(lum(r->image.at(24, 0)), 1.0 + 0.6 * std::sin(15.0 * kPi / 180.0), 0.05);
}

TEST(Environment, ImportanceSamplingFindsASmallBrightSpot) {
    // A black sky with one bright pixel overhead: sampling the map finds it with
    // every sample, so the top of a sphere is lit as by a light from above.
    const auto dir = tempDir("spot");
    Image map(64, 32);
    for (Pixel& p : map.pixels) p.r = p.g = p.b = 0.0f;
    Pixel& sun = map.at(32, 0);
    sun.r = sun.g = sun.b = 1000.0f;
    writeRender(dir / "spot.exr", map, RenderMetadata{});
    const EnvironmentImage img = [&] {
        Scene s = parseScene("[camera]\n[[light]]\ntype = \"environment\"\nmap = \"spot.exr\"\n", "t.toml", dir);
        return *s.lights[0].map;
    }();
    const EnvironmentLight env(img, 0.0, Vec3(1.0));
    // Every sample lands in that pixel, and pdf() agrees with sample()'s.
    for (int k = 0; k < 16; ++k) {
        Vec3 d, le;
        double pdf;
        ASSERT_TRUE(env.sample(Vec2((k + 0.5) / 16, (k * 7 % 16 + 0.5) / 16), d, pdf, le));
        EXPECT_GT(d.y, std::cos(kPi / 32) - 1e-9);
        EXPECT_EQ(le, Vec3(1000.0));
        EXPECT_NEAR(env.pdf(d), pdf, 1e-9 * pdf);
    }
    // The pdf integrates to 1 over the sphere (a midpoint sum in theta and phi).
    double total = 0.0;
    const int nt = 256, np = 512;
    for (int a = 0; a < nt; ++a)
        for (int b = 0; b < np; ++b) {
            const double th = (a + 0.5) / nt * kPi, ph = (b + 0.5) / np * 2.0 * kPi;
            const Vec3 d(std::sin(th) * std::sin(ph), std::cos(th), -std::sin(th) * std::cos(ph));
            total += env.pdf(d) * std::sin(th) * (kPi / nt) * (2.0 * kPi / np);
        }
    EXPECT_NEAR(total, 1.0, 0.02);
}

TEST(Environment, RotationTurnsTheMap) {
    const auto dir = tempDir("rot");
    Image map(64, 32);
    for (int j = 0; j < 32; ++j)
        for (int i = 0; i < 64; ++i) {
            Pixel& p = map.at(i, j);
            p.r = p.g = p.b = i == 48 ? 1.0f : 0.0f;  // a meridian a quarter right of the middle: +x
        }
    writeRender(dir / "m.exr", map, RenderMetadata{});
    Scene s = parseScene("[camera]\n[[light]]\ntype = \"environment\"\nmap = \"m.exr\"\n", "t.toml", dir);
    const EnvironmentLight plain(*s.lights[0].map, 0.0, Vec3(1.0)), turned(*s.lights[0].map, 90.0, Vec3(1.0));
    const Vec3 px = glm::normalize(Vec3(1.0, 0.0, 0.01));
    EXPECT_EQ(plain.radiance(px), Vec3(1.0));
    EXPECT_EQ(plain.radiance(Vec3(0.0, 0.0, -1.0)), Vec3(0.0));
    // Turned 90 degrees about +y (right-handed), +x goes to -z.
    EXPECT_EQ(turned.radiance(glm::normalize(Vec3(0.01, 0.0, -1.0))), Vec3(1.0));
    EXPECT_EQ(turned.radiance(px), Vec3(0.0));
}

TEST(PixelFilter, OffsetsFollowTheDensity) {
    for (FilterType t : {FilterType::Gaussian, FilterType::BlackmanHarris})
        for (double radius : {0.5, 1.0, 1.5, 2.5}) {
            const PixelFilter f(t, radius);
            // The density integrates to 1 and vanishes beyond the radius.
            double integral = 0.0;
            const int n = 20000;
            for (int k = 0; k < n; ++k) integral += f.density(-radius + (k + 0.5) / n * 2.0 * radius);
            EXPECT_NEAR(integral * 2.0 * radius / n, 1.0, 1e-6);
            EXPECT_EQ(f.density(radius * 1.01), 0.0);
            // u = 0.5 is the pixel's center exactly; offsets rise with u and stay within the radius.
            EXPECT_EQ(f.offset(Vec2(0.5)), Vec2(0.5));
            double last = -kInf;
            const int bins = 16;
            std::vector<int> hist(bins, 0);
            const int m = 64000;
            for (int k = 0; k < m; ++k) {
                const double x = f.offset(Vec2((k + 0.5) / m, 0.5)).x - 0.5;
                EXPECT_GE(x, last);
                EXPECT_LE(std::abs(x), radius + 1e-12);
                last = x;
                hist[size_t(std::min(bins - 1, int((x + radius) / (2.0 * radius) * bins)))]++;
            }
            // Each bin holds the density's share of the samples.
            for (int b = 0; b < bins; ++b) {
                double want = 0.0;
                const double w = 2.0 * radius / bins;
                for (int k = 0; k < 100; ++k) want += f.density(-radius + (b + (k + 0.5) / 100) * w) * w / 100;
                EXPECT_NEAR(hist[size_t(b)] / double(m), want, 0.002) << int(t) << " r " << radius << " bin " << b;
            }
        }
    EXPECT_EQ(PixelFilter().offset(Vec2(0.25, 0.75)), Vec2(0.25, 0.75));
    EXPECT_EQ(PixelFilter().margin(), 0.0);
    EXPECT_EQ(PixelFilter(FilterType::Gaussian, 2.0).margin(), 1.5);
}

namespace {

// A vertical edge (a box's side at x = 0.3 pixels right of a pixel border), 64
// samples a pixel, under the filter given.
std::string edgeScene(const std::string& render, int spp = 64) {
    return "[image]\nwidth = 32\nheight = 4\nspp = " + std::to_string(spp) + "\n[camera]\neye = [0, 0, 10]\nlook_at = [0, 0, 0]\n"
           "[[projection]]\npreset = \"orthographic\"\nwindow = [-1, 1, -0.125, 0.125]\n"
           "[[object]]\nshape = \"box\"\nmin = [-5, -5, -1]\nmax = [0.01875, 5, 0]\n" + render;
}

// How wide the edge is: the variance, in pixels squared, of the drop in coverage
// from pixel to pixel along a row (a filter's variance plus a twelfth).
double edgeSpread(const Image& img) {
    double m0 = 0.0, m1 = 0.0, m2 = 0.0;
    for (int i = 0; i + 1 < img.width; ++i) {
        const double d = double(img.at(i, 1).a) - img.at(i + 1, 1).a;
        m0 += d, m1 += d * i, m2 += d * i * i;
    }
    EXPECT_NEAR(m0, 1.0, 1e-6);
    return m2 / m0 - (m1 / m0) * (m1 / m0);
}

}  // namespace

TEST(PixelFilter, EdgeSoftensWithRadius) {
    // The edge is 0.3 of the way across pixel 16: the box covers 0.3 of it.
    const auto box = render(edgeScene(""));
    EXPECT_NEAR(box->image.at(16, 1).a, 0.3, 0.02);
    EXPECT_EQ(box->image.at(15, 1).a, 1.0f);
    EXPECT_EQ(box->image.at(17, 1).a, 0.0f);
    const double b = edgeSpread(box->image);
    const double g1 = edgeSpread(render(edgeScene("[render]\nfilter = \"gaussian\"\nfilter_radius = 1.5\n"))->image);
    const auto wide = render(edgeScene("[render]\nfilter = \"gaussian\"\nfilter_radius = 2.5\n"));
    const double g2 = edgeSpread(wide->image);
    const double bh = edgeSpread(render(edgeScene("[render]\nfilter = \"blackman-harris\"\nfilter_radius = 2.5\n"))->image);
    EXPECT_GT(g1, b + 0.05);
    EXPECT_GT(g2, g1 + 0.2);
    EXPECT_GT(bh, b + 0.05);
    // Symmetric filters: the crossed pixel's coverage is the filter's mass left of
    // a line 0.2 pixels left of its center, so between the box's 0.3 and 0.5; its
    // neighbours are partly covered now.
    const float mid = wide->image.at(16, 1).a;
    EXPECT_GT(mid, 0.35f);
    EXPECT_LT(mid, 0.5f);
    EXPECT_LT(wide->image.at(15, 1).a, 1.0f);
    EXPECT_GT(wide->image.at(17, 1).a, 0.0f);
}

// Samples a wide filter sends beyond their pixel, and beyond their tile, are
// traced as their own rays would be: the tile's shared work (slab plans of bent
// rays, culled subsets, Bezier starts) covers them. The same coverage as rays
// walked one by one, on warped projections and on a scene of four subsets whose
// tiles are culled.
TEST(PixelFilter, SharedTileWorkCoversTheFilter) {
    const std::string filter = "[render]\nfilter = \"gaussian\"\nfilter_radius = 3\n";
    auto sphere = [&](const std::string& proj) {
        return "[image]\nwidth = 64\nheight = 48\nspp = 4\n[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 40\n" +
               filter +
               "[[object]]\nshape = \"sphere\"\ncenter = [0.6, 0.3, -5]\nradius = 1.1\n"
               "[[object]]\nshape = \"box\"\nmin = [-3, -2, -9]\nmax = [-1, 0, -7]\n"
               "[[projection]]\n" + proj + "\n";
    };
    std::string culled = "[image]\nwidth = 96\nheight = 72\nspp = 4\n[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -5]\nfov = 50\n" + filter;
    const char* where[4] = {"[-1.6, 1.0, -5]", "[1.6, 1.0, -5]", "[-1.6, -1.0, -6]", "[1.6, -1.0, -6]"};
    const char* proj[4] = {"preset = \"perspective\"", "preset = \"perspective\"\nfit = false",
                           "preset = \"orthographic\"\nfit = false", "preset = \"oblique\"\nfit = false"};
    for (int k = 0; k < 4; ++k) {
        culled += "[[object]]\nshape = \"sphere\"\ncenter = " + std::string(where[k]) + "\nradius = 0.5\n";
        if (k > 0) culled += "projection = \"p" + std::to_string(k) + "\"\n";
    }
    culled += "[[projection]]\npreset = \"perspective\"\n";
    for (int k = 1; k < 4; ++k) culled += "[[projection]]\nname = \"p" + std::to_string(k) + "\"\n" + proj[k] + "\n";
    // Plans and walks may part on a few grazing samples (as with the box filter).
    for (const std::string& toml :
         {sphere("preset = \"inverse\""), sphere("n = [1, 0, -1, -1]"), sphere("preset = \"accelerated\""),
          sphere("preset = \"perspective\"\nsurface = { kind = \"bezier\", depths = [[4, 4.5, 4.5, 4], [4.5, 5, 5, 4.5], "
                 "[4.5, 5, 5, 4.5], [4, 4.5, 4.5, 4]] }")}) {
        const auto a = render(toml, ".", true), b = render(toml, ".", false);
        ASSERT_EQ(a->image.pixels.size(), b->image.pixels.size());
        int differ = 0;
        for (size_t k = 0; k < a->image.pixels.size(); ++k) differ += a->image.pixels[k].a != b->image.pixels[k].a;
        EXPECT_LE(differ, 12) << toml;
        EXPECT_LE(a->stats.residualMax, 0.05) << toml;
        EXPECT_EQ(a->stats.unrefinedPixels, 0) << toml;
    }
    // Culling a subset for a whole tile must keep the samples that land beyond
    // the tile: the same bytes as without culling.
    const auto a = render(culled, ".", true), b = render(culled, ".", false);
    ASSERT_EQ(a->image.pixels.size(), b->image.pixels.size());
    EXPECT_GT(a->stats.culledRays, 0);
    EXPECT_EQ(std::memcmp(a->image.pixels.data(), b->image.pixels.data(), a->image.pixels.size() * sizeof(Pixel)), 0);
}

TEST(PixelFilter, OneSampleIsTheCenter) {
    const auto a = render(edgeScene("[render]\nfilter = \"gaussian\"\n", 1));
    const auto b = render(edgeScene("", 1));
    ASSERT_EQ(a->image.pixels.size(), b->image.pixels.size());
    EXPECT_EQ(std::memcmp(a->image.pixels.data(), b->image.pixels.data(), a->image.pixels.size() * sizeof(Pixel)), 0);
}

TEST(Lighting, SameImageAtOneAndTwoThreads) {
    const auto dir = tempDir("threads");
    writeGradientMap(dir, 0.5, 0.5);
    const std::string toml =
        "[image]\nwidth = 40\nheight = 30\nspp = 4\n[camera]\neye = [0, 2, 6]\nlook_at = [0, 0.5, 0]\nfov = 50\n"
        "[render]\nfilter = \"blackman-harris\"\n"
        "[[projection]]\npreset = \"inverse\"\n"
        "[[object]]\nshape = \"box\"\nmin = [-4, -0.1, -4]\nmax = [4, 0, 4]\n"
        "[[object]]\nshape = \"sphere\"\ncenter = [0, 1, 0]\nradius = 0.8\n"
        "[[light]]\ntype = \"rect\"\nposition = [1, 4, 1]\nup = [0, 0, 1]\nsize = [2, 1]\nsamples = 8\n"
        "[[light]]\ntype = \"ambient\"\nintensity = 0.3\nocclusion_distance = 1\nsamples = 4\n"
        "[[light]]\ntype = \"environment\"\nmap = \"sky.exr\"\nsamples = 4\n";
    std::unique_ptr<Rendered> one, two;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = render(toml, dir);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        two = render(toml, dir);
    }
    ASSERT_EQ(one->image.pixels.size(), two->image.pixels.size());
    EXPECT_EQ(std::memcmp(one->image.pixels.data(), two->image.pixels.data(), one->image.pixels.size() * sizeof(Pixel)),
              0);
    for (const Pixel& p : one->image.pixels) ASSERT_TRUE(std::isfinite(p.r) && std::isfinite(p.g) && std::isfinite(p.b));
    EXPECT_EQ(one->stats.shadowRays, two->stats.shadowRays);
}

namespace {

// Aborts the process when its scope lasts longer than `seconds`: a thread spinning
// inside Embree cannot be stopped, and a test that hangs would hide the fault.
class Watchdog {
public:
    Watchdog(const char* what, int seconds)
        : thread_([this, what, seconds] {
              std::unique_lock<std::mutex> lock(mutex_);
              if (!wake_.wait_for(lock, std::chrono::seconds(seconds), [this] { return done_; })) {
                  std::fprintf(stderr, "%s: still running after %d s: a shadow stream stalled\n", what, seconds);
                  std::abort();
              }
          }) {}
    ~Watchdog() {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            done_ = true;
        }
        wake_.notify_one();
        thread_.join();
    }

private:
    std::mutex mutex_;
    std::condition_variable wake_;
    bool done_ = false;
    std::thread thread_;  // last: it starts once the rest is built
};

// Leaves non-zero bytes on the stack below the caller, as earlier calls do: Embree
// 3.13's AVX-512 coherent occlusion path read such bytes as ray-mask bits.
__attribute__((noinline)) void dirtyStack() {
    volatile unsigned char junk[1 << 18];
    for (size_t k = 0; k < sizeof junk; ++k) junk[k] = 0xff;
}

}  // namespace

TEST(ShadowStream, MixedOctantsOnADirtyStackReturn) {
    // A wall in front of the eye; 16 rays fanning up and down (two octants), some
    // blocked by it, some passing over it. With the coherent hint, Embree 3.13.5
    // (AVX-512) never returned from this batch.
    const auto r = render(
        "[image]\nwidth = 4\nheight = 4\n[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\nfov = 40\n"
        "[[object]]\nshape = \"box\"\nmin = [-1, -1, -0.1]\nmax = [1, 0.2, 0]\n");
    const EmbreeScene scene(r->rs);
    const Vec3 org = r->rs.camera.toEye(Vec3(0.0, 0.0, 5.0));
    RTCRay rays[16];
    bool expected[16];
    int blocked = 0;
    for (int k = 0; k < 16; ++k) {
        const Vec3 to = r->rs.camera.toEye(Vec3(0.05 * (k % 4), -0.6 + 0.1 * k, 0.0));
        const Vec3 dir = glm::normalize(to - org);
        EmbreeScene::setShadowRay(rays[k], org, dir, 10.0f);
        expected[k] = scene.occluded(org, dir, 0.0f, 10.0f);
        blocked += expected[k];
    }
    ASSERT_GT(blocked, 0);
    ASSERT_LT(blocked, 16);
    {
        Watchdog dog("ShadowStream.MixedOctantsOnADirtyStackReturn", 120);
        dirtyStack();
        scene.occludedBatch(rays, 16);
    }
    for (int k = 0; k < 16; ++k) EXPECT_EQ(rays[k].tfar < 0.0f, expected[k]) << "ray " << k;
}

TEST(EmbreeStreams, PrimaryStreamInEveryOctantOnADirtyStackReturns) {
    // The primary stream keeps Embree's coherent hint (EmbreeScene::intersectStream).
    // Embree 3.13.5's AVX-512 coherent *occlusion* packets spin on stale stack
    // bytes where a batch spans octants (above); its coherent intersection
    // packets were checked not to. This holds them to that: 32 segments in all
    // eight octants, from inside a box room, after dirtying the stack, must
    // return, and each must find what a single-ray intersect finds.
    const auto r = render(
        "[image]\nwidth = 4\nheight = 4\n[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -1]\nfov = 40\n"
        "[[object]]\nshape = \"box\"\nmin = [-2, -2, -2]\nmax = [2, 2, -1.5]\n"
        "[[object]]\nshape = \"box\"\nmin = [-2, -2, 1.5]\nmax = [2, 2, 2]\n");
    const EmbreeScene scene(r->rs);
    RTCRayHit rays[32];
    SegmentHit expected[32];
    bool expectHit[32];
    int hits = 0;
    for (int k = 0; k < 32; ++k) {
        const Vec3 dir = glm::normalize(Vec3((k & 1) ? -0.4 : 0.3 + 0.01 * k, (k & 2) ? -0.5 : 0.2,
                                             (k & 4) ? -1.0 : 1.0) * ((k & 8) ? 1.0 : 3.0));
        const float tfar = (k & 16) ? 1.0f : 10.0f;  // short ones stop short of the walls
        EmbreeScene::setSegment(rays[k], Vec3(0.0), dir, tfar);
        expectHit[k] = scene.intersect(-1, Vec3(0.0), dir, 0.0f, tfar, expected[k]);
        hits += expectHit[k];
    }
    ASSERT_GT(hits, 0);
    ASSERT_LT(hits, 32);
    {
        Watchdog dog("EmbreeStreams.PrimaryStreamInEveryOctantOnADirtyStackReturns", 120);
        dirtyStack();
        scene.intersectStream(-1, rays, 32);
    }
    for (int k = 0; k < 32; ++k) {
        SegmentHit got;
        ASSERT_EQ(scene.decode(-1, rays[k], got), expectHit[k]) << "ray " << k;
        if (expectHit[k]) {
            EXPECT_EQ(got.objectId, expected[k].objectId) << "ray " << k;
            EXPECT_NEAR(got.t, expected[k].t, 1e-6f) << "ray " << k;
        }
    }
}

TEST(ShadowStream, LightScenesInTheOrderThatStalled) {
    // One process: a disk's and a ball's soft shadows, then a rect light's (the
    // order in which a coherent stream once spun for minutes).
    Watchdog dog("ShadowStream.LightScenesInTheOrderThatStalled", 120);
    EXPECT_GE(penumbraWidth("[[light]]\ntype = \"disk\"\nposition = [-2, 3, 0]\nradius = 0.75\n"), 4);
    EXPECT_GE(penumbraWidth("[[light]]\ntype = \"sphere\"\nposition = [-2, 3, 0]\nradius = 0.75\n"), 4);
    const auto rect = render(shadowScene(rectLight(1.0, 16), 16));
    EXPECT_GE(rect->stats.shadowRays, 16L * rect->stats.samples * 9 / 10);
    EXPECT_LE(rect->stats.shadowRays, 16L * rect->stats.samples);
}

TEST(Lighting, BadKeysAreOneClearError) {
    const auto dir = tempDir("bad");
    writeGradientMap(dir, 1.0, 0.0);
    const std::string cam = "[camera]\n";
    struct Case {
        std::string toml, key, says;
    };
    const Case cases[] = {
        {"[[light]]\ntype = \"rect\"\nsize = [0, 1]\n", "light[0].size", "2 numbers > 0"},
        {"[[light]]\ntype = \"disk\"\nradius = -1\n", "light[0].radius", "a number > 0"},
        {"[[light]]\ntype = \"rect\"\ndirection = [0, 1, 0]\nup = [0, 2, 0]\n", "light[0].up", "parallel"},
        {"[[light]]\ntype = \"sphere\"\nsamples = 0\n", "light[0].samples", "[1, 1024]"},
        {"[[light]]\ntype = \"ambient\"\nocclusion_distance = -1\n", "light[0].occlusion_distance", ">= 0"},
        {"[[light]]\ntype = \"environment\"\n", "light[0].map", "required"},
        {"[[light]]\ntype = \"environment\"\nmap = \"nope.exr\"\n", "light[0].map", "no such file"},
        {"[[light]]\ntype = \"environment\"\nmap = \"sky.png\"\n", "light[0].map", ".exr"},
        {"[[light]]\ntype = \"environment\"\nmap = \"sky.exr\"\n[[light]]\ntype = \"environment\"\nmap = \"sky.exr\"\n",
         "light[1].type", "at most one"},
        {"[render]\nfilter = \"mitchell\"\n", "render.filter", "gaussian"},
        {"[render]\nfilter = \"gaussian\"\nfilter_radius = 100\n", "render.filter_radius", "[0.5, 8]"},
    };
    for (const Case& c : cases) {
        try {
            parseScene(cam + c.toml, "bad.toml", dir);
            ADD_FAILURE() << "accepted: " << c.toml;
        } catch (const InputError& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find(c.key), std::string::npos) << what;
            EXPECT_NE(what.find(c.says), std::string::npos) << what;
            EXPECT_NE(what.find("bad.toml"), std::string::npos) << what;
        }
    }
}
