// Stage 3 of a batch: walkers for the rays the lean path leaves, in waves (walker_batch.h).
#include "cezanne/trace/walker_batch.h"

namespace cz {

void WalkerBatch::start(const Subset& s, const Sample* samples, const std::vector<uint32_t>& walk,
                        const std::vector<ChordStream::Refine>& refine,
                        const std::vector<ChordStream::Onward>& onward) {
    const RenderContext& ctx = *s.ctx;
    const ResolvedProjection& rp = ctx.rs.projections[size_t(s.p)];
    const Share share = s.plans->share[size_t(s.p)];
    const bool plane = std::holds_alternative<PlaneSurface>(rp.model.surface);
    const double z0 = ctx.ranges[size_t(s.p)][0], z1 = ctx.ranges[size_t(s.p)][1];
    const EyeBox& bounds = ctx.bounds[size_t(s.p)];
    const SubsetNear near{&ctx.scene, s.p};
    walkers_.clear();
    walkers_.reserve(walk.size() + refine.size() + onward.size());
    sample_.clear();
    for (uint32_t k : walk) {
        sample_.push_back(k);
        const Vec2 X = rp.placement.invert(samples[k].X);
        const size_t block = size_t(s.p * ctx.blocksPerTile + samples[k].block);
        if (share == Share::Plans && plane) {
            walkers_.emplace_back(rp.model, X, s.plans->plans[block], bounds, ctx.metric, ctx.settings.ray, near);
        } else if (share == Share::Starts) {
            const Inverse a = (*s.nearEnds)(X, samples[k].inTile);
            walkers_.emplace_back(rp.model, X, z0, z1, bounds, ctx.metric, ctx.settings.ray, near, &a);
        } else {
            walkers_.emplace_back(rp.model, X, z0, z1, bounds, ctx.metric, ctx.settings.ray, near);
        }
    }
    for (const ChordStream::Refine& r : refine) {
        sample_.push_back(r.sample);
        const Vec2 X = rp.placement.invert(samples[r.sample].X);
        const size_t block = size_t(s.p * ctx.blocksPerTile + samples[r.sample].block);
        const PlannedSlab* rest = nullptr;  // on a plane, the rest of the ray's plan
        if (share == Share::Plans && plane)
            rest = s.plans->plans[block].data() + (r.next - s.plans->blockSlabs[block].first);
        walkers_.emplace_back(rp.model, X, r.a, r.b, r.shift, r.hit, r.chords, rest, size_t(r.end - r.next), z1, bounds,
                              ctx.metric, ctx.settings.ray, near);
    }
    ended_.clear();
    for (const ChordStream::Onward& o : onward) {
        const Vec2 X = rp.placement.invert(samples[o.sample].X);
        // Most end at the fold in empty space: the walk's first steps, without a
        // walker; where the block's tails past its cut are clear together (and the
        // ray goes on from the cut, not from a slab before it that it could not
        // take), without an inverse.
        const auto& bs = s.plans->blockSlabs[size_t(s.p * ctx.blocksPerTile + samples[o.sample].block)];
        const bool ends = bs.tailsClear && o.z >= bs.walkFrom ? std::abs(z1 - o.z) > 1e-9 * o.z && std::isfinite(foldProbeNear(rp.model, X, X, o.z, z1))
                                        : foldTailClear(rp.model, X, o.z, z1, bounds);
        if (ends) {
            WarpedRayHit h;
            h.flags = kFlagFold;
            h.chords = h.rays = o.chords;
            ended_.push_back({o.sample, h});
            continue;
        }
        sample_.push_back(o.sample);
        walkers_.emplace_back(rp.model, X, o.z, z1, bounds, ctx.metric, ctx.settings.ray, near).pickedUp(o.chords);
    }
}

size_t WalkerBatch::run(const Subset& s, WarpedRayHit* hits) {
    const size_t nw = walkers_.size();
    stream_.resize(nw);
    owner_.resize(nw);
    for (;;) {
        size_t count = 0;
        Vec3 org, dir;
        for (size_t w = 0; w < nw; ++w) {
            if (walkers_[w].done() || !walkers_[w].next(org, dir)) continue;
            EmbreeScene::setSegment(stream_[count], org, dir, s.ctx->tfar);
            owner_[count++] = uint32_t(w);
        }
        if (count == 0) break;
        s.ctx->scene.intersectStream(s.p, stream_.data(), count);
        for (size_t c = 0; c < count; ++c) {
            SegmentHit hit;
            const bool h = s.ctx->scene.decode(s.p, stream_[c], hit);
            walkers_[owner_[c]].report(h, hit);
        }
    }
    for (size_t w = 0; w < nw; ++w) hits[sample_[w]] = walkers_[w].result();
    for (const auto& [k, h] : ended_) hits[k] = h;
    return nw + ended_.size();
}

}  // namespace cz
