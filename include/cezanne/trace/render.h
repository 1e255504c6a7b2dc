// The ray-traced render: for every pixel sample, the warped ray of each projection
// subset (through the subset's placement), composited by depth and layer, then
// shaded; TBB over tiles, each pixel a pure function of immutable scene data.
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/texture/footprint.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/warped_ray.h"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <span>
#include <vector>

namespace cz {

struct ShadePoint;  // trace/shade.h
class PlanCache;    // trace/plan_cache.h

struct RenderSettings {
    WarpedRaySettings ray;   // tol and limits
    uint64_t seed = 0;       // sample jitter
    bool quiet = false;      // no progress bar
    bool shade = true;       // false: visibility only (benchmarks)
    FootprintMode footprint = FootprintMode::True;  // what texture lookups filter by (docs/textures.md)
    int tileSize = 16;
    bool planTiles = true;   // slab plans shared by blocks of rays where the projection allows
                             // (planTile), and subsets culled per tile for straight rays on planes
    int planBlock = 16;      // pixels on a side of a block that shares one plan (at most tileSize)
    bool chordStreams = true;  // rays whose chords are known (straight, or a trusted plan) skip
                               // the walker (ChordStream); the same picture either way
    bool certifySlabs = true;  // a curved plan's slabs whose interpolation the planner certifies give
                               // their rays' chords and shifts interpolated (planBlocks); within tol either way
    bool cryptomatte = true;  // rank each pixel's names by coverage (Image::crypto, spp > 1)
    int subset = -1;         // >= 0: trace that projection subset alone (fitting's coverage images)
    bool occupancy = true;   // chords, slabs and plans through empty cells of the subset's
                             // grid (EmbreeScene::subsetCells) are dropped, never traced
    // The editor's hooks (src/edit/): once `cancel` is set, tiles not yet begun are
    // skipped (the image is then partial: the caller drops it); `shadeInputs`, sized
    // W * H * spp, receives every sample's shading input at ((j W + i) spp + s),
    // objectId -1 for a miss, so that a material or light edit can reshade.
    const std::atomic<bool>* cancel = nullptr;
    std::vector<ShadePoint>* shadeInputs = nullptr;
    // Tile plans kept across renders (plan_cache.h), null: each render plans its
    // tiles afresh. The cache keeps a tile's plans while the projections, their
    // placements, the image size and window, tol and the tiling are unchanged, and
    // drops them itself when any of these change; the caller clears it when the
    // geometry changes. The picture is the same bytes with or without it.
    PlanCache* planCache = nullptr;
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
    long shadowRays = 0, occlusionRays = 0, mirrorRays = 0;  // the shading's straight rays

    double chordsPerRay() const { return tracedRays ? double(chords) / tracedRays : 0.0; }
    double segmentsPerPixel() const { return pixels ? double(segments) / pixels : 0.0; }
};

Image renderImage(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings,
                  RenderStats* stats);

// The render's tiles: squares of `size` pixels (smaller at the right and bottom
// edges), numbered row by row from the top left.
struct TileGrid {
    int size = 16, across = 0, down = 0, width = 0, height = 0;
    int count() const { return across * down; }
    int x0(int tile) const { return (tile % across) * size; }
    int y0(int tile) const { return (tile / across) * size; }
    int tileWidth(int tile) const { return std::min(width - x0(tile), size); }
    int tileHeight(int tile) const { return std::min(height - y0(tile), size); }
    size_t pixels(int tile) const { return size_t(tileWidth(tile)) * size_t(tileHeight(tile)); }
};
TileGrid tileGrid(const ResolvedScene& rs, const RenderSettings& settings);

// Where renderTiles writes: into the whole image (out is width x height, row-major),
// or packed (the tiles one after another in the order given, each row-major).
enum class TileLayout { Image, Packed };

// Renders the tiles `tiles` (TileGrid numbers) into `out`, whose pixels hold
// Pixel{} on entry; renderImage is this over every tile. A pixel's samples are
// seeded by the pixel and the seed alone, so its bytes do not depend on which
// tiles are rendered with it, in which call, thread or process. `stats` covers
// these tiles. `crypto`, when not null and spp > 1, receives kCryptoRanks
// Cryptomatte ranks per pixel in the same layout (renderImage passes it when
// settings.cryptomatte asks for them).
void renderTiles(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings,
                 std::span<const int> tiles, Pixel* out, CryptoRank* crypto, TileLayout layout,
                 RenderStats* stats);

}  // namespace cz
