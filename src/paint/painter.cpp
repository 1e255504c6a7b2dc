// The painterly pass: layers from coarse to fine on one canvas, the first one
// made complete, then the canvas turned back into a render-shaped image.
#include "cezanne/paint/painter.h"

#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <memory>

#include "cezanne/common/progress.h"
#include "cezanne/paint/canvas.h"
#include "cezanne/paint/color.h"
#include "cezanne/paint/guide.h"
#include "cezanne/paint/layer.h"
#include "cezanne/paint/reference.h"

namespace cz {

namespace {

void displayedColors(const Canvas& canvas, std::vector<float>& out) {
    out.resize(canvas.premult.size());
    tbb::parallel_for(size_t(0), canvas.alpha.size(),
                      [&](size_t i) { canvas.color(i, &out[3 * i]); });
}

double rmse(const std::vector<float>& a, const std::vector<float>& b) {
    // Summed in one fixed order, so the figure does not depend on threads.
    double sum = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        const double d = double(a[i]) - double(b[i]);
        sum += d * d;
    }
    return a.empty() ? 0.0 : std::sqrt(sum / double(a.size()));
}

}  // namespace

PaintResult paintRender(const LoadedRender& in, const PaintParams& p, Progress* progress) {
    validateParams(p);
    const Image& img = in.image;
    const int W = img.width, H = img.height;
    PaintResult result;
    result.painting = img;
    if (W <= 0 || H <= 0) return result;

    const Guide guide = makeGuide(in, p);
    result.warnings = guide.warnings;

    // Hertzmann's colours are 0..255 display values.
    std::vector<float> source(size_t(W) * H * 3);
    tbb::parallel_for(0, H, [&](int j) {
        for (int i = 0; i < W; ++i) {
            const Pixel& px = img.at(i, j);
            float* s = &source[3 * (size_t(j) * W + i)];
            s[0] = 255.0f * srgbEncode(px.r);
            s[1] = 255.0f * srgbEncode(px.g);
            s[2] = 255.0f * srgbEncode(px.b);
        }
    });

    PaintStats& stats = result.stats;
    using Clock = std::chrono::steady_clock;
    auto seconds = [](Clock::time_point a, Clock::time_point b) {
        return std::chrono::duration<double>(b - a).count();
    };
    const auto tf = Clock::now();
    std::vector<double> sigmas;
    for (double R : p.radii) sigmas.push_back(p.blurFactor * R);
    std::vector<LayerReference> refs = makeReferences(source, W, H, sigmas);
    stats.filterSeconds += seconds(tf, Clock::now());

    Canvas canvas(W, H);
    // Full-frame buffers, allocated once and reused by every layer: at 1080p each
    // is tens of megabytes, and fresh pages cost more than the work on them.
    LayerReference blended;    // this layer's reference blended by depth
    std::vector<float> shown;  // the canvas as seen after a layer
    std::vector<float> scratch;
    for (size_t layer = 0; layer < p.radii.size(); ++layer) {
        const auto t0 = Clock::now();
        const double R = p.radii[layer];
        const double sigma = p.blurFactor * R;
        const double coarserSigma = layer > 0 ? p.blurFactor * p.radii[layer - 1] : 0.0;
        const LayerReference& fine = refs[layer];
        const LayerContext blend{fine, guide, p, int(layer), R, sigma, coarserSigma};
        const bool blendByDepth = layer > 0 && guide.hasDepth && coarserSigma > sigma;
        if (blendByDepth) blendReferenceByDepth(fine, refs[layer - 1], blend, blended);
        const LayerContext ctx{
            blendByDepth ? blended : fine, guide, p, int(layer), R, sigma, coarserSigma, &source,
            layer > 0 ? &shown : nullptr};
        const auto t1 = Clock::now();

        std::vector<Stroke> strokes = planLayer(ctx, scratch);
        const size_t first = result.strokes.size();
        for (auto& s : strokes) result.strokes.push_back(std::move(s));
        const auto t2 = Clock::now();
        drawStrokes(canvas, result.strokes, first, result.strokes.size(), guide.ids, p.clipIds);
        if (layer > 0) refs[layer - 1] = LayerReference{};  // no longer needed

        int gaps = 0;
        if (layer == 0) {
            // The grid leaves pixels bare where strokes were clipped at object
            // edges or left the image: seed a stroke at each, in raster order.
            for (int j = 0; j < H; ++j)
                for (int i = 0; i < W; ++i) {
                    if (canvas.painted(size_t(j) * W + i)) continue;
                    result.strokes.push_back(
                        growStroke(ctx, i, j, (1u << 31) | std::uint32_t(gaps)));
                    drawStrokes(canvas, result.strokes, result.strokes.size() - 1,
                                result.strokes.size(), guide.ids, p.clipIds);
                    ++gaps;
                }
        }
        displayedColors(canvas, shown);
        const auto t3 = Clock::now();
        stats.filterSeconds += seconds(t0, t1);
        stats.planSeconds += seconds(t1, t2);
        stats.drawSeconds += seconds(t2, t3);
        stats.strokesPerLayer.push_back(int(result.strokes.size() - first));
        stats.gapFillStrokes.push_back(gaps);
        stats.layerError.push_back(rmse(shown, source));
        if (p.blurredLayerError) {
            // Blurring is linear: the blurred difference is the difference blurred.
            std::vector<float> diff(shown.size());
            for (size_t i = 0; i < diff.size(); ++i) diff[i] = shown[i] - source[i];
            const std::vector<float> zero(diff.size(), 0.0f);
            stats.layerBlurredError.push_back(
                rmse(gaussianBlur(diff, W, H, 3, p.radii.back()), zero));
        }
        if (progress) progress->advance();
    }

    int unpainted = 0;
    for (size_t i = 0; i < canvas.owner.size(); ++i) {
        if (!canvas.painted(i)) {
            ++unpainted;
            continue;
        }
        ++stats.strokePixels;
        if (result.strokes[size_t(canvas.owner[i])].objectId != guide.ids[i])
            ++stats.crossingPixels;
    }
    stats.unpaintedPixels = unpainted;

    tbb::parallel_for(0, H, [&](int j) {
        for (int i = 0; i < W; ++i) {
            const size_t k = size_t(j) * W + i;
            float c[3];
            canvas.color(k, c);
            Pixel& px = result.painting.at(i, j);
            px.r = srgbDecode(c[0] / 255.0f);
            px.g = srgbDecode(c[1] / 255.0f);
            px.b = srgbDecode(c[2] / 255.0f);
            px.a = 1.0f;
        }
    });
    result.owner = std::move(canvas.owner);
    return result;
}

}  // namespace cz
