// The ray-traced render: for every pixel sample, the warped ray of each projection
// subset (through the subset's placement), composited by depth and layer, then
// shaded; TBB over tiles, each pixel a pure function of immutable scene data.
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/warped_ray.h"

#include <atomic>
#include <cstdint>
#include <vector>

namespace cz {

struct ShadePoint;  // trace/shade.h

struct RenderSettings {
    WarpedRaySettings ray;   // tol and limits
    uint64_t seed = 0;       // sample jitter
    bool quiet = false;      // no progress bar
    bool shade = true;       // false: visibility only (benchmarks)
    int tileSize = 16;
    bool planTiles = true;   // slab plans shared by blocks of rays where the projection allows
                             // (planTile), and subsets culled per tile for straight rays on planes
    int planBlock = 16;      // pixels on a side of a block that shares one plan (at most tileSize)
    bool chordStreams = true;  // rays whose chords are known (straight, or a trusted plan) skip
                               // the walker (ChordStream); the same picture either way
    bool occupancy = true;   // chords, slabs and plans through empty cells of the subset's
                             // grid (EmbreeScene::subsetCells) are dropped, never traced
    // The editor's hooks (src/edit/): once `cancel` is set, tiles not yet begun are
    // skipped (the image is then partial: the caller drops it); `shadeInputs`, sized
    // W * H * spp, receives every sample's shading input at ((j W + i) spp + s),
    // objectId -1 for a miss, so that a material or light edit can reshade.
    const std::atomic<bool>* cancel = nullptr;
    std::vector<ShadePoint>* shadeInputs = nullptr;
};

struct RenderStats {
    double seconds = 0.0;
    long pixels = 0;
    long samples = 0;
    long subsetRays = 0;     // warped rays traced (samples x non-empty subsets)
    long tracedRays = 0;     // of which had a non-empty curve
    long culledRays = 0;     // of which were dropped with their tile (they miss the subset)
    long walkedRays = 0;     // of which went through the walker (not the lean ChordStream path)
    long chords = 0;         // slab chords (refinement excluded)
    int maxChords = 0;       // the most chords one warped ray needed
    long segments = 0;       // all primary segments, refinement included
    long hits = 0;           // pixels with a visible point
    double residualMax = 0.0, residualMean = 0.0;  // over hit pixels
    long foldPixels = 0, unrefinedPixels = 0, noInversePixels = 0;

    double chordsPerRay() const { return tracedRays ? double(chords) / tracedRays : 0.0; }
    double segmentsPerPixel() const { return pixels ? double(segments) / pixels : 0.0; }
};

Image renderImage(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings,
                  RenderStats* stats);

}  // namespace cz
