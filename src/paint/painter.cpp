// The painterly pass: layers from coarse to fine on one canvas, the first one
// made complete, then the canvas turned back into a render-shaped image.
#include "cezanne/paint/painter.h"

#include <tbb/parallel_for.h>
#include <tbb/task_group.h>

#include <chrono>
#include <cmath>
#include <memory>

#include "cezanne/common/progress.h"
#include "cezanne/paint/canvas.h"
#include "cezanne/paint/color.h"
#include "cezanne/common/frame_buffer.h"
#include "cezanne/paint/guide.h"
#include "cezanne/paint/layer.h"
#include "cezanne/paint/reference.h"

namespace cz {

namespace {

// The RMSE of the canvas's colour against `source` (both 0..255), summed in one
// fixed order, so the figure does not depend on threads.
double canvasRmse(const Canvas& canvas, const std::vector<float>& source) {
    double sum = 0;
    for (size_t i = 0; i < canvas.alpha.size(); ++i) {
        float c[3];
        canvas.color(i, c);
        for (int ch = 0; ch < 3; ++ch) {
            const double d = double(c[ch]) - double(source[3 * i + ch]);
            sum += d * d;
        }
    }
    return source.empty() ? 0.0 : std::sqrt(sum / double(source.size()));
}

}  // namespace

PaintResult paintRender(const LoadedRender& in, const PaintParams& p, Progress* progress) {
    validateParams(p);
    const Image& img = in.image;
    const int W = img.width, H = img.height;
    PaintResult result;
    result.painting.width = W;
    result.painting.height = H;
    if (W <= 0 || H <= 0) {
        result.painting = img;
        return result;
    }
    // The painting starts as a copy of the render (every other channel is kept).
    // At 1080p that is 130 MB to copy, and it cannot be split over threads (the
    // vector constructs in order), so it goes on beside the guide and references.
    tbb::task_group copying;
    copying.run([&] { result.painting.pixels = copyFrame(img.pixels); });

    const Guide guide = makeGuide(in, p);
    result.warnings = guide.warnings;

    // Hertzmann's colours are 0..255 display values.
    std::vector<float> source;
    resizeFrame(source, size_t(W) * H * 3);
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

    Canvas canvas(W, H);
    // Layer i reads its own reference and layer i - 1's (to blend towards by
    // depth): two references are live at a time, and layer i + 1's is made in
    // the storage of layer i - 1's. At 1080p each is 40 MB, and fresh pages cost
    // more than the work on them.
    LayerReference refs[2];
    std::vector<float> scratch;
    for (size_t layer = 0; layer < p.radii.size(); ++layer) {
        const auto t0 = Clock::now();
        const double R = p.radii[layer];
        const double sigma = p.blurFactor * R;
        const double coarserSigma = layer > 0 ? p.blurFactor * p.radii[layer - 1] : 0.0;
        LayerReference& fine = refs[layer % 2];
        makeReferenceInto(fine, source, W, H, sigma, scratch);
        const bool blendByDepth = layer > 0 && guide.hasDepth && coarserSigma > sigma;
        const LayerContext ctx{fine,
                               guide,
                               p,
                               int(layer),
                               R,
                               sigma,
                               coarserSigma,
                               &source,
                               layer > 0 ? &canvas : nullptr,
                               blendByDepth ? &refs[(layer + 1) % 2] : nullptr};
        const auto t1 = Clock::now();

        std::vector<Stroke> strokes = planLayer(ctx);
        const size_t first = result.strokes.size();
        // Room for the gap fill too, which is rarely more than a few hundred.
        reserveFrame(result.strokes, first + strokes.size() + 1024);
        for (auto& s : strokes) result.strokes.push_back(std::move(s));
        const auto t2 = Clock::now();
        drawStrokes(canvas, result.strokes, first, result.strokes.size(), guide.ids, p.clipIds);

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
        const auto t3 = Clock::now();
        stats.filterSeconds += seconds(t0, t1);
        stats.planSeconds += seconds(t1, t2);
        stats.drawSeconds += seconds(t2, t3);
        stats.strokesPerLayer.push_back(int(result.strokes.size() - first));
        stats.gapFillStrokes.push_back(gaps);
        stats.layerError.push_back(canvasRmse(canvas, source));
        if (p.blurredLayerError) {
            // Blurring is linear: the blurred difference is the difference blurred.
            std::vector<float> diff(source.size());
            for (size_t i = 0; i < canvas.alpha.size(); ++i) {
                float c[3];
                canvas.color(i, c);
                for (int ch = 0; ch < 3; ++ch) diff[3 * i + ch] = c[ch] - source[3 * i + ch];
            }
            const std::vector<float> blurred = gaussianBlur(diff, W, H, 3, p.radii.back());
            double sum = 0;
            for (float v : blurred) sum += double(v) * double(v);
            stats.layerBlurredError.push_back(std::sqrt(sum / double(blurred.size())));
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

    copying.wait();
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
