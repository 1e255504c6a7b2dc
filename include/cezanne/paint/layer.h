// One layer of Hertzmann 1998's painting loop: the grid of step f_g * R, the area
// error against T, and the curved strokes grown from each chosen cell, with
// Meier's guidance (depth-sized brushes, normal orientation, object ids).
#pragma once

#include <cstdint>
#include <vector>

#include "cezanne/paint/canvas.h"
#include "cezanne/paint/guide.h"
#include "cezanne/paint/params.h"
#include "cezanne/paint/reference.h"
#include "cezanne/paint/stroke.h"

namespace cz {

struct LayerContext {
    const LayerReference& ref;  // this layer's reference, blurred by f_sigma * R_i
    const Guide& guide;
    const PaintParams& params;
    int layer = 0;
    double radius = 1;  // R_i
    double sigma = 0;   // the reference's blur, f_sigma * R_i
    // The previous layer's blur (0 for the first layer). Meier's far strokes are
    // larger and smoother: where depth scales a brush up, its reference is
    // blended towards the coarser one (see effectiveSigma and `coarser`).
    double coarserSigma = 0;
    // The unblurred render (3 floats a pixel, 0..255): with clipIds a stroke takes
    // its colour from a blur of its own object only, so colour does not bleed
    // across the edges the stroke is clipped at.
    const std::vector<float>* source = nullptr;
    // The canvas before this layer (its colour, 0..255, is Canvas::color); null for
    // the first layer, whose canvas is "infinitely far" from the reference.
    const Canvas* canvas = nullptr;
    // The previous layer's reference, to blend `ref` towards by depth; null where
    // there is no blending (the first layer, or no depth). The blend is done where
    // a pixel is read (see referenceAt), not over a whole image first.
    const LayerReference* coarser = nullptr;
};

// The reference the layer sees at pixel k: `ref` blended towards `coarser` by the
// pixel's depth, so it is blurred by about effectiveSigma (linear in sigma
// between the two): colour (0..255) and luminance gradient.
struct ReferenceSample {
    float rgb[3];
    float gx, gy;
};
ReferenceSample referenceAt(const LayerContext& ctx, std::size_t k);

// The blur a brush at normalized depth zn sees: f_sigma * R_i * (1 + depthScale * zn),
// at most the previous layer's blur.
double effectiveSigma(const LayerContext& ctx, float zn);

// Hertzmann's makeSplineStroke from pixel (x0, y0), with the colour jittered.
Stroke growStroke(const LayerContext& ctx, int x0, int y0, std::uint32_t index);

// The layer's strokes in drawing order: back to front by depth with seeded
// jitter, ties broken by the cell index. Cells are worked on in parallel, but
// each stroke is a pure function of its cell, so the list does not depend on threads.
std::vector<Stroke> planLayer(const LayerContext& ctx);

}  // namespace cz
