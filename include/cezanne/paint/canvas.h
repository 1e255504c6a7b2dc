// The canvas strokes are painted on, and the rasterizer that sweeps a round brush
// along each stroke's spline with coverage-based anti-aliasing.
#pragma once

#include <cstdint>
#include <vector>

#include "cezanne/paint/stroke.h"

namespace cz {

struct Canvas {
    int width = 0, height = 0;
    std::vector<float> premult;       // 3 floats a pixel: sRGB 0..255 times alpha
    std::vector<float> alpha;         // accumulated coverage * opacity
    std::vector<std::int32_t> owner;  // last stroke covering the pixel by >= 1/2; -1 none

    Canvas() = default;
    Canvas(int w, int h);
    bool painted(std::size_t i) const { return owner[i] >= 0; }
    // The colour seen (un-premultiplied), 0..255; the canvas itself has no colour.
    void color(std::size_t i, float out[3]) const {
        const float a = alpha[i];
        for (int c = 0; c < 3; ++c) out[c] = a > 0 ? premult[3 * i + c] / a : 0.0f;
    }
};

// Draws strokes[first, last) as if one after the other in that order. The work is
// split over tiles of the canvas, each drawing its strokes in the same global
// order, so the result is the same at any thread count. With clipIds a stroke
// paints only pixels of its own objectId (`ids`, one per pixel).
void drawStrokes(Canvas& canvas, const std::vector<Stroke>& strokes, std::size_t first,
                 std::size_t last, const std::vector<int>& ids, bool clipIds);

}  // namespace cz
