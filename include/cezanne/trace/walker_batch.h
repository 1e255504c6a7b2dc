// Stage 3 of a batch (trace_batch.cpp): the rays the lean path cannot finish and
// the lean hits to refine, each a WarpedRayWalker, whose next segments go to
// Embree together as one coherent stream, wave after wave, until every walk is
// done.
#pragma once

#include "cezanne/trace/chord_stream.h"
#include "cezanne/trace/tile_plan.h"

#include <embree3/rtcore.h>

#include <utility>
#include <vector>

namespace cz {

class WalkerBatch {
public:
    using Walker = WarpedRayWalker<SubsetNear>;
    // What the batch's walks of subset p read.
    struct Subset {
        const RenderContext* ctx;
        const TileRect* tile;
        const TilePlans* plans;
        const NearEnds* nearEnds;
        int p;
    };

    // Starts the walks: `walk`, batch samples whose rays walk from their start
    // (over the block's plan on a plane, else on their own); `refine`, lean rays
    // picked up at a hit to refine; `onward`, lean rays that missed a plan cut
    // at a fold, picked up at its end.
    void start(const Subset& s, const Sample* samples, const std::vector<uint32_t>& walk,
               const std::vector<ChordStream::Refine>& refine, const std::vector<ChordStream::Onward>& onward);
    // Walks them all; each walk's result into hits[its sample]. Returns how many walked.
    size_t run(const Subset& s, WarpedRayHit* hits);

private:
    std::vector<Walker> walkers_;
    std::vector<uint32_t> sample_;  // each walker's batch sample
    std::vector<RTCRayHit> stream_;
    std::vector<uint32_t> owner_;  // each segment's walker
    std::vector<std::pair<uint32_t, WarpedRayHit>> ended_;  // walks that ended at once (foldTailClear), by sample
};

}  // namespace cz
