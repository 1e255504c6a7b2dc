// Stage 2 of a tile: one batch of samples through every subset (trace_batch.h).
#include "cezanne/trace/trace_batch.h"

namespace cz {
namespace {

// The lean path for subset p's bent rays (Share::Plans): rays over a trusted
// plan as ChordStream's records; the rest into sc.toWalker, hits to refine into
// sc.toRefine, rays that walk on from a slab or a fold plan's cut into sc.toOnward.
void traceLean(const RenderContext& ctx, const TileRect& t, const TilePlans& plans, int p, BatchScratch& sc,
               const Sample* samples, size_t n) {
    const ResolvedProjection& rp = ctx.rs.projections[size_t(p)];
    const bool plane = std::holds_alternative<PlaneSurface>(rp.model.surface);
    const double z1 = ctx.ranges[size_t(p)][1];
    ChordStream& cs = sc.chords;
    cs.clear();
    // The default projection's picture is not placed: its X as it is, without
    // invert's division (3 to 4% of a perspective render's CPU, on its straight rays).
    const bool placed = !rp.placement.identity();
    for (size_t k = 0; k < n; ++k) {
        const Vec2 X = placed ? rp.placement.invert(samples[k].X) : samples[k].X;
        const auto& bs = plans.blockSlabs[size_t(p * ctx.blocksPerTile + samples[k].block)];
        if (!bs.lean) sc.toWalker.push_back(uint32_t(k));
        else cs.addPlanned(uint32_t(k), X, inBlock(ctx, t, samples[k]), bs.first, bs.count,
                           bs.walkFrom < z1 ? bs.walkFrom : kInf);
    }
    const ChordStream::Subset sub{&ctx.scene,       p, &rp.model, &ctx.bounds[size_t(p)], &ctx.metric,
                                  ctx.settings.ray.tol, ctx.tfar, !plane, z1};
    cs.trace(sub, plans.slabEnds[size_t(p)], sc.hits.data(), sc.toRefine, sc.toOnward);
}

// Straight rays of subset p: one chord each, one stream, with no per-ray walk
// state (ChordStream's records and waves cost 15 to 20% of a perspective
// render). Each ray ends as ChordStream ends it: clear of the box, a miss
// without a chord; traced, a miss or a hit accepted by testHit, else refined.
// `meet`: no chord of the batch is clear of the box (TilePlans::chordsMeet).
// `Plane`: the near ends' surface is a plane (NearEnds::plane), a loop of its
// own, so that each near end stays in registers (through NearEnds' call for a
// curved surface it went to memory, and reading it back into the chord's record
// stalled on store forwarding: 9% of a perspective render's CPU).
template <bool Plane>
void traceStraight(const RenderContext& ctx, const NearEnds& nearEnds, bool meet, int p, BatchScratch& sc,
                   const Sample* samples, size_t n) {
    const ResolvedProjection& rp = ctx.rs.projections[size_t(p)];
    const Projection& proj = rp.model;
    const EyeBox& bounds = ctx.bounds[size_t(p)];
    const double z0 = ctx.ranges[size_t(p)][0], z1 = ctx.ranges[size_t(p)][1];
    const double farScale = proj.straightScale(z0, z1);
    const bool placed = !rp.placement.identity();  // as traceLean
    sc.straight.clear();
    if (sc.stream.size() < n) sc.stream.resize(n);
    for (size_t k = 0; k < n; ++k) {
        const Vec2 X = placed ? rp.placement.invert(samples[k].X) : samples[k].X;
        // On a plane the miss is measured at the hit alone (below): its division
        // and square root, waited on here, were 6% of a perspective render.
        double miss = -1.0;
        Inverse a;
        if constexpr (Plane) a = nearEnds.onPlane(X, nullptr);
        else a = nearEnds(X, samples[k].inTile, &miss);
        WarpedRayHit& h = sc.hits[k];
        if (!a.ok()) {  // as the walker ends it: no curve
            h = WarpedRayHit{};
            h.flags = kFlagNoInverse | (a.status == InverseStatus::Fold ? kFlagFold : 0u);
            continue;
        }
        const Vec3 b = proj.alongStraightRayScaled(a, farScale, z1).p;
        // Its near end in the box across the view: not clear of it (insideAcross),
        // a few comparisons for chordClear's thirty operations.
        if (!meet && !(!bounds.cells && insideAcross(bounds, a.p, a.p)) && chordClear(bounds, a.p, b)) {
            h = WarpedRayHit{};
            continue;
        }
        EmbreeScene::setSegment(sc.stream[sc.straight.size()], a.p, b - a.p, ctx.tfar);
        StraightChord& c = sc.straight.emplace_back();
        c.sample = uint32_t(k), c.X = X, c.a = a.p, c.b = b, c.residual = miss;
    }
    if (!sc.straight.empty()) ctx.scene.intersectStream(p, sc.stream.data(), sc.straight.size());
    const double tol = ctx.settings.ray.tol;
    for (size_t c = 0; c < sc.straight.size(); ++c) {
        const StraightChord& r = sc.straight[c];
        WarpedRayHit& h = sc.hits[r.sample];
        SegmentHit hit;
        if (!ctx.scene.decode(p, sc.stream[c], hit)) {
            h = WarpedRayHit{};
            h.chords = h.rays = 1;
            continue;
        }
        const double known = Plane ? nearEnds.planeMiss(r.X, r.a) : r.residual;
        const HitTest test = testHit(proj, ctx.metric, r.X, r.a, r.b, hit.t, tol, known);
        if (!test.accepted) {
            sc.toRefine.push_back({r.sample, 0, 0, r.a, r.b, ChordShifts{}, hit, 1});
            continue;
        }
        h = WarpedRayHit{};
        recordHit(h, hit, test, r.a, r.b);
        h.chords = h.rays = 1;
    }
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
        const bool lean = ctx.settings.chordStreams && z1 > z0;
        if (lean && rp.model.raysAreStraight())
            (nearEnds.plane() ? traceStraight<true> : traceStraight<false>)(ctx, nearEnds, plans.chordsMeet[size_t(p)],
                                                                             p, sc, samples, n);
        else if (lean && share == Share::Plans)  // bent rays are planned, straight ones not (tilePlannable)
            traceLean(ctx, t, plans, p, sc, samples, n);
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
