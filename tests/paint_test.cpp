// Tests of the painterly pass (docs/outputs.md) on small analytic renders made in memory:
// coverage, fidelity, determinism, object-id clipping, depth-sized brushes, missing
// channels, styles and options, the SVG writer and the `paint` command line.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "cezanne/common/error.h"
#include "cezanne/image/exr.h"
#include "cezanne/paint/painter.h"
#include "cezanne/paint/params.h"
#include "cezanne/paint/reference.h"
#include "cezanne/paint/svg.h"
#include "cezanne/paint/synthetic.h"
#include "cezanne/paint/view_fit.h"

namespace cz {
namespace {

namespace fs = std::filesystem;

LoadedRender twoObjects() { return makeSyntheticRender(SyntheticScene{}); }

PaintParams style(const std::string& name) {
    PaintParams p;
    applyStyle(p, name);
    return p;
}

// The render's colour as sRGB 0..255, the space the pass paints in.
std::vector<float> srgb255(const Image& img) {
    std::vector<float> out;
    for (const Pixel& px : img.pixels)
        for (float v : {px.r, px.g, px.b})
            out.push_back(255.0f * (v <= 0.0031308f
                                        ? 12.92f * std::max(v, 0.0f)
                                        : 1.055f * std::pow(std::min(v, 1.0f), 1 / 2.4f) - 0.055f));
    return out;
}

double rmse(const std::vector<float>& a, const std::vector<float>& b) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * double(a[i] - b[i]);
    return std::sqrt(s / double(a.size()));
}

// Distance from a point to a stroke's spline, sampled finely here (independently of
// the rasterizer's own sampling step).
double distanceToStroke(const Stroke& s, glm::vec2 q) {
    double best = 1e30;
    const auto poly = strokePolyline(s, 0.01f);
    for (size_t k = 0; k < poly.size(); ++k) {
        const glm::vec2 a = poly[k], b = poly[std::min(k + 1, poly.size() - 1)];
        const glm::vec2 ab = b - a;
        const float l2 = glm::dot(ab, ab);
        const float t = l2 > 0 ? std::clamp(glm::dot(q - a, ab) / l2, 0.0f, 1.0f) : 0.0f;
        best = std::min(best, double(glm::length(q - a - t * ab)));
    }
    return best;
}

void expectCovered(const LoadedRender& in, const PaintParams& p) {
    const PaintResult r = paintRender(in, p);
    const Image& img = in.image;
    ASSERT_EQ(r.owner.size(), img.pixels.size());
    EXPECT_EQ(r.stats.unpaintedPixels, 0);
    int bare = 0, far = 0, wrongId = 0;
    for (int j = 0; j < img.height; ++j)
        for (int i = 0; i < img.width; ++i) {
            const int o = r.owner[size_t(j) * img.width + i];
            if (o < 0) {
                ++bare;
                continue;
            }
            const Stroke& s = r.strokes.at(size_t(o));
            // Coverage >= 1/2 means the centre is within the radius of the curve, up
            // to the 0.2 pixel the rasterizer's chords may stray from it.
            if (distanceToStroke(s, {i + 0.5f, j + 0.5f}) > s.radius + 0.25) ++far;
            if (p.clipIds && s.objectId != int(img.at(i, j).objectId)) ++wrongId;
            const Pixel& px = r.painting.at(i, j);
            EXPECT_EQ(px.a, 1.0f);
            EXPECT_TRUE(std::isfinite(px.r) && std::isfinite(px.g) && std::isfinite(px.b));
        }
    EXPECT_EQ(bare, 0) << p.style;
    EXPECT_EQ(far, 0) << p.style;
    EXPECT_EQ(wrongId, 0) << p.style;
}

// A seeded image of uniform noise in [0, scale), `channels` floats a pixel.
std::vector<float> noise(int W, int H, int channels, float scale, std::uint64_t seed) {
    std::vector<float> v(size_t(W) * H * channels);
    std::uint64_t s = seed;
    for (float& x : v) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        x = scale * float(double(s >> 11) * 0x1.0p-53);
    }
    return v;
}

double maxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
    EXPECT_EQ(a.size(), b.size());
    double m = 0;
    for (size_t i = 0; i < std::min(a.size(), b.size()); ++i)
        m = std::max(m, std::fabs(double(a[i]) - double(b[i])));
    return m;
}

// The fast convolutions against ImageBufAlgo::convolve with the same kernel: the
// edges (images narrower than the kernel too), every channel count the pass uses,
// and at 1 and 2 threads. With OIIO 2.4 they agree to the bit (same taps, same
// order of summation); the tolerance leaves room for another OIIO's rounding.
TEST(PaintReference, FastConvolutionMatchesImageBufAlgo) {
    for (auto [W, H] : {std::pair{123, 77}, std::pair{5, 40}, std::pair{1, 1}}) {
        for (int channels : {1, 3}) {
            const std::vector<float> img = noise(W, H, channels, 1.0f, 7 + W + channels);
            for (double sigma : {0.5, 1.0, 2.0, 4.0, 8.0}) {
                const auto oiio = gaussianBlur(img, W, H, channels, sigma, Convolver::Oiio);
                for (int threads : {1, 2}) {
                    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
                    const auto fast = gaussianBlur(img, W, H, channels, sigma, Convolver::Fast);
                    EXPECT_LE(maxAbsDiff(fast, oiio), 1e-5)
                        << W << "x" << H << "x" << channels << " sigma " << sigma;
                }
            }
            if (channels != 1) continue;
            std::vector<float> fx, fy, ox, oy;
            sobel(img, W, H, fx, fy, Convolver::Fast);
            sobel(img, W, H, ox, oy, Convolver::Oiio);
            EXPECT_LE(maxAbsDiff(fx, ox), 1e-5) << W << "x" << H;
            EXPECT_LE(maxAbsDiff(fy, oy), 1e-5) << W << "x" << H;
        }
    }
    // The kernel is OIIO's gaussian: 4 sigma wide, odd, symmetric, summing to 1.
    const std::vector<float> taps = gaussianTaps(4.0);
    ASSERT_EQ(taps.size(), 17u);
    double sum = 0;
    for (size_t k = 0; k < taps.size(); ++k) {
        sum += taps[k];
        EXPECT_FLOAT_EQ(taps[k], taps[taps.size() - 1 - k]);
    }
    EXPECT_NEAR(sum, 1.0, 1e-6);
    // And whole layer references on the 0..255 scale the pass paints in, relative.
    const int W = 200, H = 120;
    const std::vector<float> srgb = noise(W, H, 3, 255.0f, 99);
    const auto fast = makeReferences(srgb, W, H, {4, 2, 1}, Convolver::Fast);
    const auto oiio = makeReferences(srgb, W, H, {4, 2, 1}, Convolver::Oiio);
    for (size_t l = 0; l < fast.size(); ++l) {
        EXPECT_LE(maxAbsDiff(fast[l].rgb, oiio[l].rgb), 255 * 1e-5) << "layer " << l;
        EXPECT_LE(maxAbsDiff(fast[l].gx, oiio[l].gx), 255 * 1e-5) << "layer " << l;
        EXPECT_LE(maxAbsDiff(fast[l].gy, oiio[l].gy), 255 * 1e-5) << "layer " << l;
    }
}

// The taps the fast path computes without OIIO are make_kernel's, bit for bit, over
// the range of sigmas the pass uses and beyond.
TEST(PaintReference, TapsAreMakeKernels) {
    int checked = 0;
    for (double sigma = 0.26; sigma < 40.0; sigma += 0.0137, ++checked) {
        const std::vector<float> ours = gaussianTaps(sigma), theirs = oiioGaussianTaps(sigma);
        ASSERT_EQ(ours.size(), theirs.size()) << "sigma " << sigma;
        for (size_t k = 0; k < ours.size(); ++k)
            ASSERT_EQ(ours[k], theirs[k]) << "sigma " << sigma << " tap " << k;
    }
    EXPECT_GT(checked, 2000);
}

TEST(PaintCoverage, EveryPixelPaintedInEveryStyle) {
    const LoadedRender in = twoObjects();
    for (const std::string& name : styleNames()) {
        PaintParams p = style(name);
        expectCovered(in, p);
        p.clipIds = false;
        expectCovered(in, p);
    }
}

TEST(PaintCoverage, OtherChannelsAreCopied) {
    const LoadedRender in = twoObjects();
    const PaintResult r = paintRender(in, style("impressionist"));
    ASSERT_EQ(r.painting.width, in.image.width);
    ASSERT_EQ(r.painting.height, in.image.height);
    for (size_t i = 0; i < in.image.pixels.size(); ++i) {
        const Pixel &a = in.image.pixels[i], &b = r.painting.pixels[i];
        ASSERT_EQ(std::memcmp(&a.z, &b.z, sizeof(float) * 12), 0) << i;
    }
}

TEST(PaintFidelity, BlurredErrorBoundedAndEachLayerLowersIt) {
    const LoadedRender in = twoObjects();
    const int W = in.image.width, H = in.image.height;
    const std::vector<float> sharp = srgb255(in.image);
    // The baseline: one flat colour, the render's mean.
    std::vector<float> flat(sharp.size());
    for (int c = 0; c < 3; ++c) {
        double mean = 0;
        for (size_t i = c; i < sharp.size(); i += 3) mean += sharp[i];
        mean /= double(sharp.size() / 3);
        for (size_t i = c; i < flat.size(); i += 3) flat[i] = float(mean);
    }
    for (std::uint64_t seed : {1, 2, 3}) {
        PaintParams p = style("impressionist");
        p.seed = seed;
        p.blurredLayerError = true;
        const PaintResult r = paintRender(in, p);
        const double rmin = p.radii.back();
        const std::vector<float> ref = gaussianBlur(sharp, W, H, 3, rmin);
        const double e = rmse(ref, gaussianBlur(srgb255(r.painting), W, H, 3, rmin));
        const double baseline = rmse(ref, gaussianBlur(flat, W, H, 3, rmin));
        // Bound: 24 levels of 255 after a blur of sigma R_min = 2, and under half the
        // flat canvas's error. This render is hard on purpose: checkers of full
        // contrast that recede to sub-brush size (measured 17-20 at seeds 1-4).
        EXPECT_LT(e, 24.0) << "seed " << seed;
        EXPECT_LT(e, 0.5 * baseline) << "seed " << seed << ", flat " << baseline;
        ASSERT_EQ(r.stats.layerError.size(), p.radii.size());
        ASSERT_EQ(r.stats.layerBlurredError.size(), p.radii.size());
        EXPECT_NEAR(r.stats.layerBlurredError.back(), e, 0.01);
        for (size_t l = 1; l < p.radii.size(); ++l) {
            EXPECT_LT(r.stats.layerError[l], r.stats.layerError[l - 1]) << "layer " << l;
            EXPECT_LT(r.stats.layerBlurredError[l], r.stats.layerBlurredError[l - 1])
                << "layer " << l;
        }
        // The recorded error is the painting's: recompute the last one.
        EXPECT_NEAR(r.stats.layerError.back(), rmse(sharp, srgb255(r.painting)), 0.05);
    }
}

TEST(PaintDeterminism, SameBytesAtAnyThreadCountAndRun) {
    const LoadedRender in = twoObjects();
    for (const char* name : {"impressionist", "expressionist"}) {
        const PaintParams p = style(name);
        PaintResult one, two, again;
        {
            tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
            one = paintRender(in, p);
        }
        {
            tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
            two = paintRender(in, p);
            again = paintRender(in, p);
        }
        const size_t bytes = one.painting.pixels.size() * sizeof(Pixel);
        ASSERT_EQ(two.painting.pixels.size(), one.painting.pixels.size());
        EXPECT_EQ(std::memcmp(one.painting.pixels.data(), two.painting.pixels.data(), bytes), 0);
        EXPECT_EQ(std::memcmp(two.painting.pixels.data(), again.painting.pixels.data(), bytes), 0);
        EXPECT_EQ(one.strokes.size(), two.strokes.size());
        EXPECT_EQ(one.owner, two.owner);

        // And the seed matters: another seed paints other bytes.
        PaintParams q = p;
        q.seed = p.seed + 1;
        const PaintResult other = paintRender(in, q);
        EXPECT_NE(std::memcmp(one.painting.pixels.data(), other.painting.pixels.data(), bytes), 0);
    }
}

TEST(PaintClipIds, FewerStrokePixelsCrossObjectEdges) {
    const LoadedRender in = twoObjects();
    PaintParams on = style("impressionist"), off = on;
    off.clipIds = false;
    const PaintResult a = paintRender(in, on), b = paintRender(in, off);
    const double shareOn = double(a.stats.crossingPixels) / double(a.stats.strokePixels);
    const double shareOff = double(b.stats.crossingPixels) / double(b.stats.strokePixels);
    EXPECT_GT(shareOff, 0.01);  // the scene does have edges to cross
    EXPECT_LE(shareOn * 5, shareOff) << shareOn << " vs " << shareOff;

    // The same measured from outside: the stroke seen at each pixel.
    auto visible = [&](const PaintResult& r) {
        int cross = 0;
        for (size_t i = 0; i < r.owner.size(); ++i)
            cross += r.strokes[size_t(r.owner[i])].objectId != int(in.image.pixels[i].objectId);
        return double(cross) / double(r.owner.size());
    };
    EXPECT_LE(visible(a) * 5, visible(b));
    EXPECT_GT(visible(b), 0.0);
    EXPECT_DOUBLE_EQ(visible(a), shareOn);
    EXPECT_DOUBLE_EQ(visible(b), shareOff);
}

// A wall of even image-space detail whose depth runs from 2 (top) to 20 (bottom):
// what the pass does with depth is then all that differs between rows.
LoadedRender depthRamp(int W, int H) {
    LoadedRender in;
    in.image = Image(W, H);
    in.present.fill(true);
    for (int j = 0; j < H; ++j)
        for (int i = 0; i < W; ++i) {
            Pixel& px = in.image.at(i, j);
            const double t = 2 * 3.14159265358979;
            px.r = float(0.5 + 0.4 * std::sin(t * (i + j) / 12.0));
            px.g = float(0.5 + 0.4 * std::sin(t * (i - j) / 16.0));
            px.b = 0.3f;
            px.a = 1;
            px.z = float(2 + 18.0 * j / (H - 1));
            const float x = (i + 0.5f) / W - 0.5f, y = 0.5f - (j + 0.5f) / H;
            px.px = x * px.z;
            px.py = y * px.z;
            px.pz = -px.z;
            px.nz = 1;
            px.objectId = px.instanceId = px.projectionId = 0;
        }
    return in;
}

TEST(PaintDepth, MeanRadiusRisesWithDepthBucket) {
    const LoadedRender in = depthRamp(96, 64);
    for (std::uint64_t seed : {1, 2, 3, 4, 5}) {
        PaintParams p = style("impressionist");
        p.seed = seed;
        const PaintResult r = paintRender(in, p);
        constexpr int kBuckets = 4;
        double sum[kBuckets] = {}, count[kBuckets] = {};
        for (const Stroke& s : r.strokes) {
            const int b = std::min(kBuckets - 1, int(s.depth * kBuckets));
            sum[b] += s.radius;
            count[b] += 1;
        }
        for (int b = 0; b < kBuckets; ++b) ASSERT_GT(count[b], 0) << "bucket " << b;
        for (int b = 1; b < kBuckets; ++b)
            EXPECT_GT(sum[b] / count[b], sum[b - 1] / count[b - 1]) << "bucket " << b;
        // Far regions are painted smoother: fewer strokes for the same detail.
        EXPECT_LT(count[kBuckets - 1], count[0]);
        // Without depth sizing every stroke has its layer's radius.
        PaintParams flat = p;
        flat.depthScale = 0;
        for (const Stroke& s : paintRender(in, flat).strokes)
            EXPECT_EQ(s.radius, float(p.radii[size_t(s.layer)]));
        // Drawn back to front within a layer, up to the order jitter.
        for (size_t k = 1; k < r.strokes.size(); ++k) {
            const Stroke &a = r.strokes[k - 1], &b = r.strokes[k];
            if (a.layer == b.layer && a.index < (1u << 31) && b.index < (1u << 31)) {
                EXPECT_GE(a.depth + p.orderJitter, b.depth);
            }
        }
    }
}

// The first step of each stroke seeded on sphere 0, against the direction from the
// sphere's centre in the image: mean |cos| (0 when strokes circle the sphere).
double meanRadialCos(const LoadedRender& in, const PaintResult& r) {
    double cx = 0, cy = 0, n = 0;
    for (int j = 0; j < in.image.height; ++j)
        for (int i = 0; i < in.image.width; ++i)
            if (in.image.at(i, j).objectId == 0) {
                cx += i + 0.5;
                cy += j + 0.5;
                n += 1;
            }
    cx /= n;
    cy /= n;
    // Only the inner part, further from the silhouette than the blur reaches (2
    // sigma = 8 pixels at R = 8), where the colour is flat.
    const double inner = 0.6 * std::sqrt(n / 3.14159265358979);
    double sum = 0, count = 0;
    for (const Stroke& s : r.strokes) {
        if (s.objectId != 0 || s.points.size() < 2) continue;
        const glm::dvec2 radial = glm::dvec2(s.points[0]) - glm::dvec2(cx, cy);
        if (glm::length(radial) < 4) continue;  // facing the eye: no direction
        if (glm::length(radial) > inner) continue;
        const glm::dvec2 step = glm::dvec2(s.points[1] - s.points[0]);
        sum += std::fabs(glm::dot(glm::normalize(radial), glm::normalize(step)));
        count += 1;
    }
    EXPECT_GT(count, 10);
    return sum / count;
}

TEST(PaintGuidance, NormalsOrientStrokesWhereColourIsFlat) {
    // Sphere 0 in one flat colour: only its normals say which way its surface runs.
    LoadedRender in = makeSyntheticRender({192, 128, true, true, 0});
    for (Pixel& px : in.image.pixels)
        if (px.objectId == 0) px.r = 0.6f, px.g = 0.2f, px.b = 0.1f;
    const PaintParams p = style("impressionist");
    const double guided = meanRadialCos(in, paintRender(in, p));
    // Strokes run across the projected normal, so around the sphere (measured 0.09;
    // with the view axis standing in for the view rays it was 0.41).
    EXPECT_LT(guided, 0.2);

    LoadedRender blind = in;
    for (const char* name : {"N.X", "N.Y", "N.Z"})
        blind.present[size_t(std::find(kChannelNames.begin(), kChannelNames.end(), name) -
                             kChannelNames.begin())] = false;
    // Without normals a flat region gets seeded directions: |cos| averages 2/pi.
    const double unguided = meanRadialCos(blind, paintRender(blind, p));
    EXPECT_GT(unguided, 0.5);
    EXPECT_GT(unguided - guided, 0.25);
}

TEST(PaintGuidance, FitsTheViewOfPinholeAndOrthographicRenders) {
    const LoadedRender pin = makeSyntheticRender({96, 64, true, true, 8});
    const ViewFit a = fitView(pin.image);
    ASSERT_TRUE(a.hasAxis);
    ASSERT_TRUE(a.hasEye);
    const double pitch = 8 * 3.14159265358979 / 180;
    EXPECT_NEAR(glm::length(a.axis - glm::dvec3(0, -std::sin(pitch), -std::cos(pitch))), 0, 1e-4);
    EXPECT_NEAR(glm::length(a.eye), 0, 1e-3);  // the camera sits at the origin
    EXPECT_LT(a.pixelRms, 0.01);

    // A hemisphere seen orthographically along -z: an axis but no eye.
    LoadedRender ortho;
    ortho.image = Image(64, 64);
    for (int j = 0; j < 64; ++j)
        for (int i = 0; i < 64; ++i) {
            const double x = (i + 0.5) / 32 - 1, y = 1 - (j + 0.5) / 32, r2 = x * x + y * y;
            if (r2 >= 1) continue;
            Pixel& px = ortho.image.at(i, j);
            px.px = float(x);
            px.py = float(y);
            px.pz = float(std::sqrt(1 - r2));
            px.z = 5 - px.pz;
        }
    const ViewFit b = fitView(ortho.image);
    ASSERT_TRUE(b.hasAxis);
    EXPECT_FALSE(b.hasEye);
    EXPECT_NEAR(glm::length(b.axis - glm::dvec3(0, 0, -1)), 0, 1e-4);
}

TEST(PaintMissingChannels, PaintsWithoutDepthOrNormalsAndWarns) {
    LoadedRender in = twoObjects();
    for (const char* name : {"Z", "N.X", "N.Y", "N.Z"}) {
        const int c = int(std::find(kChannelNames.begin(), kChannelNames.end(), name) -
                          kChannelNames.begin());
        in.present[c] = false;
    }
    for (Pixel& px : in.image.pixels) {
        px.z = INFINITY;
        px.nx = px.ny = px.nz = 0;
    }
    const PaintParams p = style("impressionist");
    const PaintResult r = paintRender(in, p);
    EXPECT_EQ(r.stats.unpaintedPixels, 0);
    ASSERT_GE(r.warnings.size(), 2u);
    std::string all;
    for (const auto& w : r.warnings) all += w + "\n";
    EXPECT_NE(all.find("Z"), std::string::npos) << all;
    EXPECT_NE(all.find("N channel"), std::string::npos) << all;
    for (const Stroke& s : r.strokes) EXPECT_EQ(s.radius, float(p.radii[size_t(s.layer)]));
    // Long strokes still grow (from the colour gradient).
    size_t longest = 0;
    for (const Stroke& s : r.strokes) longest = std::max(longest, s.points.size());
    EXPECT_GT(longest, size_t(p.minLength));

    const PaintResult full = paintRender(twoObjects(), p);
    EXPECT_TRUE(full.warnings.empty());
}

TEST(PaintStyles, NamedStylesAndUnknownOne) {
    PaintParams p;
    p.seed = 77;
    applyStyle(p, "expressionist");
    EXPECT_EQ(p.threshold, 50);
    EXPECT_EQ(p.curvature, 0.25);
    EXPECT_EQ(p.opacity, 0.7);
    EXPECT_EQ(p.minLength, 10);
    EXPECT_EQ(p.jitterV, 0.5);
    EXPECT_EQ(p.seed, 77u);
    applyStyle(p, "colorist-wash");
    EXPECT_EQ(p.threshold, 200);
    EXPECT_EQ(p.jitterR, 0.3);
    EXPECT_EQ(p.jitterV, 0.0);  // nothing left over from the style before
    applyStyle(p, "pointillist");
    EXPECT_EQ(p.radii, (std::vector<double>{4, 2}));
    EXPECT_EQ(p.gridFactor, 0.5);
    EXPECT_EQ(p.maxLength, 0);
    EXPECT_THROW(applyStyle(p, "cubist"), InputError);
    p.opacity = 0;
    EXPECT_THROW(paintRender(twoObjects(), p), InputError);
}

TEST(PaintStyles, OptionsOverrideTheStyleInAnyOrder) {
    for (bool styleFirst : {true, false}) {
        CLI::App app;
        PaintParams p;
        addPaintOptions(&app, p);
        std::vector<std::string> args = {"--threshold", "70", "--radii", "6,3", "--no-clip-ids"};
        if (styleFirst)
            args.insert(args.begin(), {"--style", "expressionist"});
        else
            args.insert(args.end(), {"--style", "expressionist"});
        std::vector<std::string> rev(args.rbegin(), args.rend());
        app.parse(rev);  // CLI11 takes the arguments reversed
        EXPECT_EQ(p.style, "expressionist");
        EXPECT_EQ(p.threshold, 70);
        EXPECT_EQ(p.curvature, 0.25);
        EXPECT_EQ(p.radii, (std::vector<double>{6, 3}));
        EXPECT_FALSE(p.clipIds);
    }
    CLI::App app;
    PaintParams p;
    addPaintOptions(&app, p);
    EXPECT_THROW(app.parse(std::vector<std::string>{"cubist", "--style"}), CLI::ParseError);
    EXPECT_THROW(app.parse(std::vector<std::string>{"2", "--opacity"}), CLI::ParseError);
    EXPECT_THROW(app.parse(std::vector<std::string>{"8,x", "--radii"}), CLI::ParseError);
}

TEST(PaintSvg, OnePathPerStroke) {
    const LoadedRender in = twoObjects();
    const PaintResult r = paintRender(in, style("impressionist"));
    const fs::path dir = fs::temp_directory_path() / ("cz_paint_svg_" + std::to_string(getpid()));
    fs::create_directories(dir);
    const fs::path svg = dir / "strokes.svg";
    writeStrokesSvg(svg, r, in.image.width, in.image.height);
    std::ifstream f(svg);
    std::stringstream text;
    text << f.rdbuf();
    const std::string s = text.str();
    size_t shapes = 0;
    for (const char* tag : {"<path ", "<circle "})
        for (size_t at = s.find(tag); at != std::string::npos; at = s.find(tag, at + 1)) ++shapes;
    EXPECT_EQ(shapes, r.strokes.size());
    EXPECT_NE(s.find("</svg>"), std::string::npos);
    size_t files = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
    EXPECT_EQ(files, 1u);  // no temporary left behind
    fs::remove_all(dir);
}

int run(const std::string& args) {
    const std::string cmd = std::string(CZ_BINARY) + " " + args + " >/dev/null 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string bytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
}

TEST(PaintCli, PaintsAnExrAndRefusesBadInput) {
    const fs::path dir = fs::temp_directory_path() / ("cz_paint_cli_" + std::to_string(getpid()));
    fs::create_directories(dir);
    const fs::path in = dir / "in.exr";
    LoadedRender render = twoObjects();
    render.meta.scene = "";
    writeRender(in, render.image, render.meta);
    const std::string before = bytes(in);

    EXPECT_EQ(run("paint " + in.string() + " --quiet --strokes " + (dir / "s.svg").string()), 0);
    EXPECT_TRUE(fs::exists(dir / "in.paint.png"));
    EXPECT_TRUE(fs::exists(dir / "s.svg"));
    ASSERT_TRUE(fs::exists(dir / "in.paint.exr"));
    const LoadedRender painted = readRender(dir / "in.paint.exr");
    ASSERT_EQ(painted.image.width, render.image.width);
    for (size_t i = 0; i < painted.image.pixels.size(); ++i) {
        ASSERT_EQ(painted.image.pixels[i].a, 1.0f);
        ASSERT_EQ(painted.image.pixels[i].objectId, render.image.pixels[i].objectId);
    }

    EXPECT_EQ(run("paint " + in.string() + " -o " + (dir / "o.png").string() +
                  " --style pointillist --seed 3 --quiet"),
              0);
    EXPECT_TRUE(fs::exists(dir / "o.png"));
    EXPECT_TRUE(fs::exists(dir / "o.exr"));

    EXPECT_EQ(run("paint " + in.string() + " --style cubist --quiet"), 2);
    EXPECT_EQ(run("paint " + in.string() + " -o " + in.string() + " --quiet"), 2);
    EXPECT_EQ(run("paint " + in.string() + " -o " + (dir / "in.png").string() + " --quiet"), 2);
    EXPECT_EQ(run("paint " + (dir / "missing.exr").string() + " --quiet"), 2);
    EXPECT_EQ(bytes(in), before);  // the input is never overwritten
    fs::remove_all(dir);
}

}  // namespace
}  // namespace cz
