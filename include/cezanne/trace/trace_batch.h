// Stage 2 of a tile (render.cpp): tracing a batch of its samples. For every
// subset: the rays whose chords are known go down the lean path (ChordStream),
// the others, and lean hits that need refining, walk (WalkerBatch); the front
// hit over the subsets by depth and layer is each sample's result.
#pragma once

#include "cezanne/composite/composite.h"
#include "cezanne/trace/chord_stream.h"
#include "cezanne/trace/tile_plan.h"
#include "cezanne/trace/walker_batch.h"

#include <vector>

namespace cz {

// Samples a batch at most: the stream of one wave.
constexpr size_t kBatch = 256;

// A straight ray of the lean path: its one chord, from a to b, as traced.
struct StraightChord {
    uint32_t sample;
    Vec2 X;
    Vec3 a, b;
    double residual;  // |T(a) - X| in pixels where NearEnds knows it off a plane, else negative
};

// One thread's buffers, reused batch after batch.
struct BatchScratch {
    std::vector<LayeredHit> keys;      // each sample's front hit so far
    std::vector<unsigned> missFlags;   // folds and empty curves of subsets that missed
    std::vector<WarpedRayHit> hits;    // per sample, this subset's
    ChordStream chords;
    std::vector<StraightChord> straight;  // straight rays' chords that can reach the geometry
    std::vector<RTCRayHit> stream;        // ... as Embree traces them, in the same order
    std::vector<uint32_t> toWalker;             // samples that walk
    std::vector<ChordStream::Refine> toRefine;  // lean rays the walker picks up at a hit
    std::vector<ChordStream::Onward> toOnward;  // lean rays that walk on past a plan cut at a fold
    WalkerBatch walkers;
};

// Traces samples [0, n) of tile t (planned as `plans`) into results[0, n).
void traceBatch(const RenderContext& ctx, const TileRect& t, const TilePlans& plans, BatchScratch& sc,
                const Sample* samples, size_t n, SampleResult* results, TileStats& ts);

}  // namespace cz
