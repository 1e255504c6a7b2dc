// The vocabulary of the tracer's stages (render.cpp's loop): what one render
// fixes for every tile (RenderContext), a tile's pixels and samples, a sample's
// result, and the counts a tile keeps.
#pragma once

#include "cezanne/trace/render.h"
#include "cezanne/trace/sampler.h"
#include "cezanne/trace/shade.h"
#include "cezanne/trace/warped_ray.h"

#include <array>
#include <vector>

namespace cz {

// What every tile of one render reads: the scene, the settings, and per subset
// its rays' depth range and where its geometry is.
struct RenderContext {
    const ResolvedScene& rs;
    const EmbreeScene& scene;
    const RenderSettings& settings;
    PixelMetric metric;
    float tfar;  // 1 + the chord overlap
    int P;       // projection subsets
    std::vector<std::array<double, 2>> ranges;  // per subset: [z0, z1], never nearer than near_clip
    std::vector<EyeBox> bounds;                 // per subset
    TileGrid grid;
    int B, blocksAcross, blocksPerTile;  // the square blocks of a tile that share one plan
    Footprints footprints;               // texture lookups' footprints (docs/textures.md)
    // Samples are placed by the pixel filter; a filter wider than the pixel reaches
    // `pad` pixels beyond it, so the work a tile or block shares covers that much more.
    PixelFilter filter;
    double pad;
    double zBack;  // where a miss looks when the background varies (missDirection)
    bool inTile;   // whether a sample's inTile is read: only on a curved surface (NearEnds)

    RenderContext(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings);
    // The direction a miss at screen point X looks along, for a varying background
    // (an environment): the default projection's ray at the far end of the depth range.
    Vec3 missDirection(const Vec2& X) const;
    // Whether subset p is traced at all.
    bool traces(int p) const {
        return !scene.subsetEmpty(p) && (settings.subset < 0 || p == settings.subset);
    }
};

// A tile's pixels [i0, i1) x [j0, j1).
struct TileRect {
    int i0, i1, j0, j1;
};

struct Sample {
    int i, j;
    Vec2 offset;  // in the pixel
    Vec2 X;       // screen point
    int block;    // its block of the tile's plans
    Vec2 inTile;  // where in the tile, [0, 1]^2 (0 where RenderContext::inTile is false)
};

// A tile's samples, spp a pixel, a pixel's consecutive: the pixels in squares of
// kQuad x kQuad (clipped at the tile's edge), the squares in rows from the top
// left, and the pixels of a square in rows. Which samples a batch holds, and in
// what order, decides nothing but speed.
constexpr int kQuad = 4;
void tileSamples(const RenderContext& ctx, const TileRect& t, std::vector<Sample>& out);

// Where a sample is in its block of the tile's plans, [0, 1]^2 from the block's
// corner 0 (planTile's order).
inline Vec2 inBlock(const RenderContext& ctx, const TileRect& t, const Sample& sm) {
    const int B = ctx.B;
    const int bi0 = t.i0 + (sm.block % ctx.blocksAcross) * B, bj0 = t.j0 + (sm.block / ctx.blocksAcross) * B;
    const double pad = ctx.pad;
    return Vec2((sm.i + sm.offset.x - bi0 + pad) / (std::min(t.i1, bi0 + B) - bi0 + 2.0 * pad),
                (sm.j + sm.offset.y - bj0 + pad) / (std::min(t.j1, bj0 + B) - bj0 + 2.0 * pad));
}

// The front hit of a sample over every subset, and whose it is.
struct SampleResult {
    WarpedRayHit hit;
    int projection = -1;
};

struct TileStats {
    long subsetRays = 0, tracedRays = 0, culledRays = 0, walkedRays = 0, chords = 0, segments = 0, hits = 0;
    int maxChords = 0;
    ShadeCounts shading;
    long fold = 0, unrefined = 0, noInverse = 0;
    double residualMax = 0.0, residualSum = 0.0;
};

// The proximity query of one subset's walkers (WarpedRayWalker's `near`).
struct SubsetNear {
    const EmbreeScene* scene;
    int subset;
    bool operator()(const Vec3& c, double r, Vec3* witness = nullptr) const {
        return scene->anyWithin(subset, c, r, witness);
    }
};

}  // namespace cz
