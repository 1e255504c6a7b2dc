// The painterly post pass (docs/outputs.md): a render and its G-buffer in, a painting out.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "cezanne/image/exr.h"
#include "cezanne/paint/params.h"
#include "cezanne/paint/stroke.h"

namespace cz {

class Progress;

struct PaintStats {
    std::vector<int> strokesPerLayer;       // every stroke of the layer, gap fill included
    std::vector<int> gapFillStrokes;        // strokes added to paint pixels the grid missed
    std::vector<double> layerError;         // RMSE (sRGB 0..255) of the painting against the
                                            // render after each layer
    std::vector<double> layerBlurredError;  // the same after a blur of sigma R_min, when
                                            // PaintParams::blurredLayerError asks for it
    // Pixels whose top stroke (see PaintResult::owner) covers them by >= 1/2, and of
    // those, the ones whose objectId is not that stroke's seed's.
    std::uint64_t strokePixels = 0;
    std::uint64_t crossingPixels = 0;
    int unpaintedPixels = 0;  // after the last layer; 0 by construction
    // Wall-clock seconds in the three phases (for benchmarks; never asserted).
    double filterSeconds = 0;  // blurs and gradients (OpenImageIO's kernels, our convolution)
    double planSeconds = 0;    // area error and stroke growth
    double drawSeconds = 0;    // rasterizing and compositing
};

struct PaintResult {
    Image painting;               // colour painted (linear, A = 1), other channels copied
    std::vector<Stroke> strokes;  // in drawing order, layer after layer
    PaintStats stats;
    std::vector<std::string> warnings;
    // For each pixel, the index in `strokes` of the last stroke that covered it by
    // at least 1/2 (-1 for none), so callers can check where strokes went.
    std::vector<std::int32_t> owner;
};

// Paints `in` with `p` (validated first; InputError when out of range). The first
// (coarsest) layer covers every pixel: a stroke at every grid cell, then strokes
// seeded at any pixel still bare. Same bytes at any thread count.
PaintResult paintRender(const LoadedRender& in, const PaintParams& p, Progress* progress = nullptr);

}  // namespace cz
