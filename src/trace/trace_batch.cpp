// Stage 2 of a tile: one batch of samples through every subset (trace_batch.h).
#include "cezanne/trace/trace_batch.h"

namespace cz {
namespace {

// The lean path for subset p: straight rays' one chord each, and rays over a
// trusted plan; the rest into sc.toWalker, hits to refine into sc.toRefine.
void traceLean(const RenderContext& ctx, const TileRect& t, const TilePlans& plans, const NearEnds& nearEnds,
               int p, BatchScratch& sc, const Sample* samples, size_t n) {
    const ResolvedProjection& rp = ctx.rs.projections[size_t(p)];
    const Share share = plans.share[size_t(p)];
    const bool plane = std::holds_alternative<PlaneSurface>(rp.model.surface);
    const double z0 = ctx.ranges[size_t(p)][0], z1 = ctx.ranges[size_t(p)][1];
    const double farScale = rp.model.raysAreStraight() ? rp.model.straightScale(z0, z1) : 1.0;
    ChordStream& cs = sc.chords;
    cs.clear();
    for (size_t k = 0; k < n; ++k) {
        const Vec2 X = rp.placement.invert(samples[k].X);
        if (share == Share::Plans) {
            const auto& bs = plans.blockSlabs[size_t(p * ctx.blocksPerTile + samples[k].block)];
            if (!bs.lean) sc.toWalker.push_back(uint32_t(k));
            else cs.addPlanned(uint32_t(k), X, inBlock(ctx, t, samples[k]), bs.first, bs.count,
                               bs.walkFrom < z1 ? bs.walkFrom : kInf);
            continue;
        }
        double miss;
        const Inverse a = nearEnds(X, samples[k].inTile, &miss);
        if (a.ok()) {
            cs.addChord(uint32_t(k), X, a.p, rp.model.alongStraightRayScaled(a, farScale, z1).p, miss);
        } else {  // as the walker ends it: no curve
            sc.hits[k] = WarpedRayHit{};
            sc.hits[k].flags = kFlagNoInverse | (a.status == InverseStatus::Fold ? kFlagFold : 0u);
        }
    }
    const ChordStream::Subset sub{&ctx.scene,       p, &rp.model, &ctx.bounds[size_t(p)], &ctx.metric,
                                  ctx.settings.ray.tol, ctx.tfar, share == Share::Plans && !plane, z1};
    cs.trace(sub, plans.slabEnds[size_t(p)], sc.hits.data(), sc.toWalker, sc.toRefine, sc.toOnward);
}

}  // namespace

void traceBatch(const RenderContext& ctx, const TileRect& t, const TilePlans& plans, BatchScratch& sc,
                const Sample* samples, size_t n, SampleResult* results, TileStats& ts) {
    sc.keys.assign(n, LayeredHit{});
    sc.missFlags.assign(n, 0u);
    sc.hits.resize(n);
    for (int p = 0; p < ctx.P; ++p) {
        if (!ctx.traces(p)) continue;
        const Share share = plans.share[size_t(p)];
        if (share == Share::Culled) {  // every ray has its curve, and misses
            ts.subsetRays += long(n), ts.tracedRays += long(n), ts.culledRays += long(n);
            continue;
        }
        const ResolvedProjection& rp = ctx.rs.projections[size_t(p)];
        const double z0 = ctx.ranges[size_t(p)][0], z1 = ctx.ranges[size_t(p)][1];
        const NearEnds nearEnds(ctx, plans, p);
        sc.toWalker.clear();
        sc.toRefine.clear();
        sc.toOnward.clear();
        // The lean path first, for the rays whose chords are known; the others,
        // and lean rays whose hit needs refining, walk.
        if (ctx.settings.chordStreams && z1 > z0 && (rp.model.raysAreStraight() || share == Share::Plans))
            traceLean(ctx, t, plans, nearEnds, p, sc, samples, n);
        else
            for (size_t k = 0; k < n; ++k) sc.toWalker.push_back(uint32_t(k));
        const WalkerBatch::Subset ws{&ctx, &t, &plans, &nearEnds, p};
        sc.walkers.start(ws, samples, sc.toWalker, sc.toRefine, sc.toOnward);
        ts.walkedRays += long(sc.walkers.run(ws, sc.hits.data()));
        // Composite: the front hit by depth and layer.
        for (size_t k = 0; k < n; ++k) {
            const WarpedRayHit& h = sc.hits[k];
            ++ts.subsetRays;
            if (!(h.flags & kFlagNoInverse)) ++ts.tracedRays;
            ts.chords += h.chords;
            ts.maxChords = std::max(ts.maxChords, h.chords);
            ts.segments += h.rays;
            const LayeredHit key{h.hit, rp.layer, h.p.z};
            if (drawnOver(key, sc.keys[k])) {
                results[k].hit = h;
                results[k].projection = p;
                sc.keys[k] = key;
            } else if (!h.hit) {
                sc.missFlags[k] |= h.flags;
            }
        }
    }
    for (size_t k = 0; k < n; ++k)
        if (!sc.keys[k].hit) {
            results[k] = SampleResult{};
            results[k].hit.flags = sc.missFlags[k];
        }
}

}  // namespace cz
