// The forward mapping (docs/projection.md), the thesis's way of drawing a scene: tessellate
// every object adaptively, send each vertex through T (and its projection's
// placement), and rasterize the screen triangles orthographically with a z-buffer
// on eye depth; then shade each visible sample with the ray tracer's shading.
//
// It is the reference the ray tracer is validated against, so it samples pixels
// exactly as the tracer does (pixel centers, the tracer's sample positions for
// spp > 1, the G-buffer of the sample nearest the center) and writes the same
// channels, residual aside. Attributes are interpolated linearly in screen space
// over the transformed triangles: the map is orthographic after T, and the
// tessellation keeps the triangles small where T bends.
//
// Deterministic: triangles are binned into screen tiles in a fixed order and each
// tile is drawn on its own; depth ties go to the smaller (objectId, instanceId,
// triangle index), so the image does not depend on the thread count.
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/raster/tessellate.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"

#include <cstdint>

namespace cz {

struct RasterSettings {
    double tol = 0.05;        // pixels: edges split while their midpoint strays more
    bool gouraud = false;     // light the vertices and interpolate colour (the thesis)
    bool shade = true;        // false: coverage only (benchmarks)
    bool quiet = false;       // no progress bar
    uint64_t seed = 0;        // sample positions for spp > 1 (as the tracer's)
    int tileSize = 16;        // pixels per side of a screen tile
    double sheetLimit = 0.5;  // pixels: how finely the principal sheet's edge is cut
    bool cryptomatte = true;  // rank each pixel's names by coverage (Image::crypto, spp > 1)
};

struct RasterStats {
    double seconds = 0.0;             // all of it
    double tessellateSeconds = 0.0;
    long triangles = 0;               // after tessellation, drawn
    double estimatedTriangles = 0.0;  // what the --tol check expected (culled ones too)
    long vertices = 0;
    long offSheetTriangles = 0;       // dropped beyond a fold
    long culledTriangles = 0;         // left out wholly off the image
    long pixels = 0, hits = 0;        // pixels, and those with a visible point
    long foldPixels = 0;              // pixels flagged kFlagFold
};

// Draws `rs` (geometry from rs.scene). `scene` answers the shading's shadow and
// mirror rays. Throws RenderError where the tessellation runs away.
Image rasterImage(const ResolvedScene& rs, const EmbreeScene& scene, const RasterSettings& settings,
                  RasterStats* stats);

}  // namespace cz
