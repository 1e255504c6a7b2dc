// The ray tracer's tile loop: warped rays, compositing by depth and layer, the G-buffer.
#include "cezanne/trace/render.h"

#include "cezanne/common/progress.h"
#include "cezanne/composite/composite.h"
#include "cezanne/image/cryptomatte.h"
#include "cezanne/trace/chord_stream.h"
#include "cezanne/trace/sampler.h"
#include "cezanne/trace/shade.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <numeric>

namespace cz {
namespace {

struct SampleResult {
    WarpedRayHit hit;
    int projection = -1;
};

// What a tile's rays of one subset share (renderImage's shareTile).
enum class Share {
    None,    // every ray walks on its own
    Plans,   // one slab plan per block (planTile)
    Culled,  // no ray of the tile can reach the subset
    Starts,  // the near ends of straight rays on a Bezier surface, to interpolate
};

// Straight rays on a Bezier surface: a kGrid x kGrid grid of cells a tile, whose
// nodes are solved exactly; a ray's near end interpolated in its cell is kept
// where it lands within kGuessBudget tol of X (warped_ray.h).
constexpr int kGrid = 4;
constexpr size_t kGridNodes = size_t(kGrid + 1) * size_t(kGrid + 1);

// Bilinear in (u, v) in [0, 1]^2 over corners q00, q10 (u = 1), q01 and q11.
Vec2 bilinear(const Vec2& q00, const Vec2& q10, const Vec2& q01, const Vec2& q11, double u, double v) {
    return (1.0 - v) * ((1.0 - u) * q00 + u * q10) + v * ((1.0 - u) * q01 + u * q11);
}

// The proximity query of one subset's walkers (WarpedRayWalker's `near`).
struct SubsetNear {
    const EmbreeScene* scene;
    int subset;
    bool operator()(const Vec3& c, double r, Vec3* witness = nullptr) const {
        return scene->anyWithin(subset, c, r, witness);
    }
};

struct TileStats {
    long subsetRays = 0, tracedRays = 0, culledRays = 0, walkedRays = 0, chords = 0, segments = 0, hits = 0;
    int maxChords = 0;
    ShadeCounts shading;
    long fold = 0, unrefined = 0, noInverse = 0;
    double residualMax = 0.0, residualSum = 0.0;
};

}  // namespace

TileGrid tileGrid(const ResolvedScene& rs, const RenderSettings& settings) {
    const int T = settings.tileSize;
    return {T, (rs.width + T - 1) / T, (rs.height + T - 1) / T, rs.width, rs.height};
}

Image renderImage(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings,
                  RenderStats* stats) {
    Image image(rs.width, rs.height);
    if (settings.cryptomatte && rs.spp > 1)
        assignFrame(image.crypto, size_t(rs.width) * size_t(rs.height) * kCryptoRanks);
    std::vector<int> tiles(size_t(tileGrid(rs, settings).count()));
    std::iota(tiles.begin(), tiles.end(), 0);
    renderTiles(rs, scene, settings, tiles, image.pixels.data(),
                image.crypto.empty() ? nullptr : image.crypto.data(), TileLayout::Image, stats);
    return image;
}

void renderTiles(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings,
                 std::span<const int> tiles, Pixel* out, CryptoRank* crypto, TileLayout layout,
                 RenderStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    const int W = rs.width, H = rs.height, spp = rs.spp;
    // Cryptomatte ranks: with one sample a pixel the id channels already say it all.
    const bool ranks = crypto != nullptr && spp > 1;
    const Shader shader(rs, &scene);
    const PixelMetric metric{rs.window, W, H};
    // Samples are placed by the pixel filter; a filter wider than the pixel reaches
    // `pad` pixels beyond it, so the work a tile or block shares covers that much more.
    const PixelFilter filter(rs.scene->render);
    const double pad = filter.margin();
    // The direction a miss looks along where the background varies: the default
    // projection's ray at the far end of the depth range.
    const double zBack = rs.zFar > 0.0 ? rs.zFar : rs.camera.lookAtDepth;
    auto missDirection = [&](const Vec2& X) {
        const Projection& model = rs.projections[0].model;
        const Inverse a = model.inverse(X, zBack), b = model.inverse(X, 0.9 * zBack);
        const Vec3 d = a.ok() && b.ok() ? a.p - b.p : Vec3(0.0);
        return glm::length(d) > 0.0 ? glm::normalize(d) : Vec3(0.0, 0.0, 1.0);
    };
    const float tfar = 1.0f + settings.ray.chordOverlap;

    // Depth range of each subset's warped rays: its geometry, never nearer than
    // near_clip.
    const int P = int(rs.projections.size());
    std::vector<std::array<double, 2>> ranges(static_cast<size_t>(P));
    std::vector<EyeBox> bounds(static_cast<size_t>(P));
    for (int p = 0; p < P; ++p) {
        const auto r = scene.subsetDepthRange(p);
        ranges[size_t(p)] = {std::max(r[0], rs.nearClip), r[1]};
        const auto b = scene.subsetBounds(p);
        // Straight rays test their one chord against the box alone: a chord across
        // the whole depth range is seldom in empty cells, and the grid's lookups
        // cost 5 to 16% of a perspective render (still life, 1 and 2 threads).
        const bool cells = settings.occupancy && !rs.projections[size_t(p)].model.raysAreStraight();
        bounds[size_t(p)] = {b[0], b[1], cells ? &scene.subsetCells(p) : nullptr};
    }

    const TileGrid grid = tileGrid(rs, settings);
    const int T = grid.size, tilesX = grid.across;
    std::vector<TileStats> tileStats(tiles.size());
    std::vector<size_t> packedAt(tiles.size(), 0);  // TileLayout::Packed: where each tile starts in `out`
    for (size_t k = 1; k < tiles.size(); ++k) packedAt[k] = packedAt[k - 1] + grid.pixels(tiles[k - 1]);
    Progress progress("render", long(tiles.size()), settings.quiet);

    // Each tile's samples go through in batches: for every subset, one walker per
    // sample, and the walkers' next segments are sent to Embree together as one
    // coherent stream, wave after wave, until every walk is done.
    struct Sample {
        int i, j;
        Vec2 offset;  // in the pixel
        Vec2 X;       // screen point
        int block;    // its block of the tile's plans
        Vec2 inTile;  // where in the tile, [0, 1]^2
    };
    constexpr size_t kBatch = 256;
    // Tiles are planned in square blocks (planTile): smaller blocks give tighter
    // bundles of rays, so fewer chords, for more planning.
    const int B = std::max(1, std::min(settings.planBlock, T));
    const int blocksAcross = (T + B - 1) / B;
    const int blocksPerTile = blocksAcross * blocksAcross;
    using Walker = WarpedRayWalker<SubsetNear>;
    struct Scratch {  // one per thread, reused batch after batch
        int i0, i1, j0, j1;  // the tile's pixels
        std::vector<LayeredHit> keys;
        std::vector<unsigned> missFlags;  // folds and empty curves of subsets that missed
        std::vector<RTCRayHit> stream;
        std::vector<uint32_t> owner;
        std::vector<Walker> walkers;
        std::vector<Sample> samples;
        std::vector<SampleResult> results;
        std::vector<Share> share;                     // per subset, for this tile
        std::vector<std::vector<PlannedSlab>> plans;  // per subset and block (Share::Plans)
        std::vector<std::array<Vec2, kGridNodes>> nearGrid;  // per subset: s of T_z0^-1 at the grid nodes (Share::Starts)
        // The lean path (ChordStream): per subset, the trusted plans' slabs with
        // their terms, and per subset and block, where its plan's slabs are in
        // them (not lean: some slab is not trusted, so walkers: over the plan on
        // a plane, on their own on a curved surface, whose plans are guides, or
        // where there is no plan).
        struct BlockSlabs {
            uint32_t first = 0, count = 0;
            bool lean = false;
        };
        std::vector<std::vector<SlabEnds>> slabEnds;
        std::vector<BlockSlabs> blockSlabs;
        ChordStream chords;
        std::vector<uint32_t> toWalker;     // batch samples that walk
        std::vector<ChordStream::Refine> toRefine;  // lean rays the walker picks up at a hit
        std::vector<uint32_t> walked;       // each walker's batch sample
        std::vector<WarpedRayHit> subsetHits;  // per batch sample, this subset's
    };
    tbb::enumerable_thread_specific<Scratch> scratch;
    // Where a sample is in its block of the tile's plans, [0, 1]^2 from the
    // block's corner 0 (cornersOf's).
    auto inBlock = [&](const Scratch& sc, const Sample& sm) {
        const int bi0 = sc.i0 + (sm.block % blocksAcross) * B, bj0 = sc.j0 + (sm.block / blocksAcross) * B;
        return Vec2((sm.i + sm.offset.x - bi0 + pad) / (std::min(sc.i1, bi0 + B) - bi0 + 2.0 * pad),
                    (sm.j + sm.offset.y - bj0 + pad) / (std::min(sc.j1, bj0 + B) - bj0 + 2.0 * pad));
    };
    auto traceBatch = [&](Scratch& sc, const Sample* samples, size_t n, SampleResult* results, TileStats& ts) {
        sc.keys.assign(n, LayeredHit{});
        sc.missFlags.assign(n, 0u);
        sc.stream.resize(n);
        sc.owner.resize(n);
        auto& keys = sc.keys;
        auto& missFlags = sc.missFlags;
        auto& stream = sc.stream;
        auto& owner = sc.owner;
        auto& walkers = sc.walkers;
        for (int p = 0; p < P; ++p) {
            if (scene.subsetEmpty(p) || (settings.subset >= 0 && p != settings.subset)) continue;
            const Share share = sc.share[size_t(p)];
            if (share == Share::Culled) {  // every ray has its curve, and misses
                ts.subsetRays += long(n), ts.tracedRays += long(n), ts.culledRays += long(n);
                continue;
            }
            const ResolvedProjection& rp = rs.projections[size_t(p)];
            const SubsetNear near{&scene, p};
            const double z0 = ranges[size_t(p)][0], z1 = ranges[size_t(p)][1];
            auto& hits = sc.subsetHits;
            auto& toWalker = sc.toWalker;
            auto& toRefine = sc.toRefine;
            hits.resize(n);
            toWalker.clear();
            toRefine.clear();
            // The near end T_z0^-1(X) of a straight ray. On a plane, from terms
            // computed once. On a Bezier surface (Share::Starts), interpolated in
            // the tile's grid of solved inverses and kept where it lands within a
            // quarter of tol of X (then so does the whole straight chord); else
            // Newton from there; else solved from scratch.
            const bool plane = std::holds_alternative<PlaneSurface>(rp.model.surface);
            const Projection::PlaneTerms nearTerms = plane ? rp.model.planeTerms(z0) : Projection::PlaneTerms{};
            const Projection::DepthTerms nearDepth =
                share == Share::Starts ? rp.model.depthTerms(z0) : Projection::DepthTerms{};
            // `miss`, where known at no cost: |T - X| there, in pixels, which
            // T keeps along the whole straight ray (else negative).
            auto nearInverse = [&](size_t k, const Vec2& X, double* miss = nullptr) {
                if (plane) {  // the same bits as inverse() and forward(), with the terms once
                    const Vec2 s = rp.model.planeSkewed(nearTerms, X);
                    const Inverse a{InverseStatus::Ok, s, rp.model.unskew(s, z0)};
                    if (miss) *miss = metric.pixels(rp.model.planeForward(nearTerms, a.p) - X);
                    return a;
                }
                if (miss) *miss = -1.0;
                if (share != Share::Starts) return rp.model.inverse(X, z0);
                const auto& q = sc.nearGrid[size_t(p)];
                const Vec2 t = samples[k].inTile * double(kGrid);
                const int ca = std::min(kGrid - 1, int(t.x)), cb = std::min(kGrid - 1, int(t.y));
                const Vec2 f = t - Vec2(ca, cb);
                const size_t n00 = size_t(cb * (kGrid + 1) + ca), n01 = n00 + kGrid + 1;
                const Vec2 guess = bilinear(q[n00], q[n00 + 1], q[n01], q[n01 + 1], f.x, f.y);
                const GuessedInverse g = keepOrNewton(rp.model, rp.model.pointNear(nearDepth, X, guess), X, z0,
                                                      [&] { return guess; }, metric, kGuessBudget * settings.ray.tol);
                if (miss) *miss = g.miss;
                return g.inv.ok() ? g.inv : rp.model.inverse(X, z0);
            };

            // The lean path first, for the rays whose chords are known; the
            // others, and lean rays whose hit needs refining, walk.
            const bool straight = rp.model.raysAreStraight();
            const double farScale = straight ? rp.model.straightScale(z0, z1) : 1.0;
            if (settings.chordStreams && z1 > z0 && (straight || share == Share::Plans)) {
                ChordStream& cs = sc.chords;
                cs.clear();
                for (size_t k = 0; k < n; ++k) {
                    const Vec2 X = rp.placement.invert(samples[k].X);
                    if (share == Share::Plans) {
                        const auto& bs = sc.blockSlabs[size_t(p * blocksPerTile + samples[k].block)];
                        if (!bs.lean) toWalker.push_back(uint32_t(k));
                        else cs.addPlanned(uint32_t(k), X, plane ? Vec2(0.0) : inBlock(sc, samples[k]), bs.first, bs.count);
                        continue;
                    }
                    double miss;
                    const Inverse a = nearInverse(k, X, &miss);
                    if (a.ok()) {
                        cs.addChord(uint32_t(k), X, a.p, rp.model.alongStraightRayScaled(a, farScale, z1).p, miss);
                    } else {  // as the walker ends it: no curve
                        hits[k] = WarpedRayHit{};
                        hits[k].flags = kFlagNoInverse | (a.status == InverseStatus::Fold ? kFlagFold : 0u);
                    }
                }
                const bool curvedPlans = share == Share::Plans && !plane;
                const ChordStream::Subset sub{&scene, p, &rp.model, &bounds[size_t(p)], &metric,
                                              settings.ray.tol, tfar, curvedPlans};
                cs.trace(sub, sc.slabEnds[size_t(p)], hits.data(), toWalker, toRefine);
            } else {
                for (size_t k = 0; k < n; ++k) toWalker.push_back(uint32_t(k));
            }

            walkers.clear();
            walkers.reserve(kBatch);
            sc.walked.clear();
            for (uint32_t k : toWalker) {
                sc.walked.push_back(k);
                const Vec2 X = rp.placement.invert(samples[k].X);
                const size_t block = size_t(p * blocksPerTile + samples[k].block);
                if (share == Share::Plans && plane) {
                    walkers.emplace_back(rp.model, X, sc.plans[block], bounds[size_t(p)], metric, settings.ray,
                                         near);
                } else if (share == Share::Starts) {
                    const Inverse a = nearInverse(k, X);
                    walkers.emplace_back(rp.model, X, z0, z1, bounds[size_t(p)], metric, settings.ray, near, &a);
                } else {
                    walkers.emplace_back(rp.model, X, z0, z1, bounds[size_t(p)], metric, settings.ray, near);
                }
            }
            for (const ChordStream::Refine& r : toRefine) {
                sc.walked.push_back(r.sample);
                const Vec2 X = rp.placement.invert(samples[r.sample].X);
                const size_t block = size_t(p * blocksPerTile + samples[r.sample].block);
                const PlannedSlab* rest = nullptr;  // on a plane, the rest of the ray's plan
                if (share == Share::Plans && plane)
                    rest = sc.plans[block].data() + (r.next - sc.blockSlabs[block].first);
                walkers.emplace_back(rp.model, X, r.a, r.b, r.hit, r.chords, rest, size_t(r.end - r.next), z1,
                                     bounds[size_t(p)], metric, settings.ray, near);
            }
            const size_t nw = walkers.size();
            ts.walkedRays += long(nw);
            for (;;) {
                size_t count = 0;
                Vec3 org, dir;
                for (size_t w = 0; w < nw; ++w) {
                    if (walkers[w].done() || !walkers[w].next(org, dir)) continue;
                    EmbreeScene::setSegment(stream[count], org, dir, tfar);
                    owner[count++] = uint32_t(w);
                }
                if (count == 0) break;
                scene.intersectStream(p, stream.data(), count);
                for (size_t c = 0; c < count; ++c) {
                    SegmentHit hit;
                    const bool h = scene.decode(p, stream[c], hit);
                    walkers[owner[c]].report(h, hit);
                }
            }
            for (size_t w = 0; w < nw; ++w) hits[sc.walked[w]] = walkers[w].result();
            for (size_t k = 0; k < n; ++k) {
                const WarpedRayHit& h = hits[k];
                ++ts.subsetRays;
                if (!(h.flags & kFlagNoInverse)) ++ts.tracedRays;
                ts.chords += h.chords;
                ts.maxChords = std::max(ts.maxChords, h.chords);
                ts.segments += h.rays;
                const LayeredHit key{h.hit, rp.layer, h.p.z};
                if (drawnOver(key, keys[k])) {
                    results[k].hit = h;
                    results[k].projection = p;
                    keys[k] = key;
                } else if (!h.hit) {
                    missFlags[k] |= h.flags;
                }
            }
        }
        for (size_t k = 0; k < n; ++k)
            if (!keys[k].hit) {
                results[k] = SampleResult{};
                results[k].hit.flags = missFlags[k];
            }
    };

    // The subset-screen points of the corners of pixels [a0, a1] x [b0, b1] (with the
    // filter's pad around them), in planTile's order.
    auto cornersOf = [&](int p, int a0, int a1, int b0, int b1) {
        std::array<Vec2, 4> c;
        const double ci[4] = {a0 - pad, a1 + pad, a0 - pad, a1 + pad}, cj[4] = {b0 - pad, b0 - pad, b1 + pad, b1 + pad};
        for (size_t k = 0; k < 4; ++k)
            c[k] = rs.projections[size_t(p)].placement.invert(metric.screenPoint(ci[k], cj[k]));
        return c;
    };
    // Work a tile's rays share, per subset, where its projection allows:
    // - bent rays: one slab plan per block (planTile);
    // - straight rays on a plane: the chords lie in the box of the corner rays'
    //   ends (affine in X), so a box that misses the subset's drops the subset;
    // - straight rays on a Bezier surface: a kGrid x kGrid grid of solved inverses
    //   at the near depth, to interpolate each ray's near end in (other surfaces
    //   have closed forms).
    auto shareTile = [&](Scratch& sc, int i0, int i1, int j0, int j1) {
        sc.share.assign(size_t(P), Share::None);
        sc.plans.resize(size_t(P) * size_t(blocksPerTile));
        sc.nearGrid.resize(size_t(P));
        sc.slabEnds.resize(size_t(P));
        sc.blockSlabs.assign(size_t(P) * size_t(blocksPerTile), {});
        for (auto& ends : sc.slabEnds) ends.clear();
        for (int p = 0; p < P; ++p) {
            const Projection& model = rs.projections[size_t(p)].model;
            const double z0 = ranges[size_t(p)][0], z1 = ranges[size_t(p)][1];
            if (scene.subsetEmpty(p) || (settings.subset >= 0 && p != settings.subset)) continue;
            const bool plane = std::holds_alternative<PlaneSurface>(model.surface);
            if (settings.planTiles && tilePlannable(model)) {
                for (int b = 0; b < blocksPerTile; ++b) {
                    const int bi0 = i0 + (b % blocksAcross) * B, bj0 = j0 + (b / blocksAcross) * B;
                    if (bi0 >= i1 || bj0 >= j1) continue;
                    auto& plan = sc.plans[size_t(p * blocksPerTile + b)];
                    auto& bs = sc.blockSlabs[size_t(p * blocksPerTile + b)];
                    if (!planTile(model, cornersOf(p, bi0, std::min(i1, bi0 + B), bj0, std::min(j1, bj0 + B)),
                                  z0, z1, bounds[size_t(p)], metric, settings.ray, SubsetNear{&scene, p}, plan))
                        continue;  // no plan: its rays walk on their own
                    // A plan trusted throughout is walked by the lean path.
                    if (!std::all_of(plan.begin(), plan.end(), [](const PlannedSlab& ps) { return ps.trusted; }))
                        continue;
                    auto& ends = sc.slabEnds[size_t(p)];
                    bs.first = uint32_t(ends.size()), bs.count = uint32_t(plan.size()), bs.lean = true;
                    for (const PlannedSlab& ps : plan) {
                        SlabEnds& e = ends.emplace_back();
                        e.za = ps.za, e.zb = ps.zb;
                        if (plane) {
                            e.ta = model.planeTerms(ps.za), e.tb = model.planeTerms(ps.zb);
                        } else {
                            e.da = model.depthTerms(ps.za), e.db = model.depthTerms(ps.zb);
                            e.dm = model.depthTerms(0.5 * (ps.za + ps.zb));
                            e.ea = &ps.endA, e.eb = &ps.endB;
                        }
                    }
                }
                sc.share[size_t(p)] = Share::Plans;
            } else if (settings.planTiles && plane && z1 > z0) {
                const auto X = cornersOf(p, i0, i1, j0, j1);
                Vec3 lo(kInf), hi(-kInf);
                for (double z : {z0, z1}) {
                    const Projection::PlaneTerms t = model.planeTerms(z);
                    for (const Vec2& x : X) {
                        const Vec3 q = model.planeInverse(t, x, z);
                        lo = minOf(lo, q), hi = maxOf(hi, q);
                    }
                }
                const Vec3 pad = 1e-9 * (glm::abs(lo) + glm::abs(hi));
                if (boxClear(bounds[size_t(p)], lo - pad, hi + pad)) sc.share[size_t(p)] = Share::Culled;
            } else if (model.raysAreStraight() && model.n[0] != 0.0 &&
                       std::holds_alternative<BezierSurface>(model.surface)) {
                // The grid's corners solved from scratch, the other nodes by
                // Newton from the corners' bilinear guess.
                auto node = [&](int a, int b) {
                    return rs.projections[size_t(p)].placement.invert(
                        metric.screenPoint(i0 - pad + (i1 - i0 + 2.0 * pad) * double(a) / kGrid,
                                           j0 - pad + (j1 - j0 + 2.0 * pad) * double(b) / kGrid));
                };
                auto& q = sc.nearGrid[size_t(p)];
                bool ok = true;
                std::array<Vec2, 4> corner;
                for (int k = 0; k < 4 && ok; ++k) {
                    const Inverse inv = model.inverse(node((k % 2) * kGrid, (k / 2) * kGrid), z0);
                    ok = inv.ok();
                    corner[size_t(k)] = inv.s;
                }
                for (int b = 0; b <= kGrid && ok; ++b)
                    for (int a = 0; a <= kGrid && ok; ++a) {
                        if ((a == 0 || a == kGrid) && (b == 0 || b == kGrid)) {  // solved above
                            q[size_t(b * (kGrid + 1) + a)] = corner[size_t((a / kGrid) + 2 * (b / kGrid))];
                            continue;
                        }
                        const Vec2 guess = bilinear(corner[0], corner[1], corner[2], corner[3],
                                                    double(a) / kGrid, double(b) / kGrid);
                        const Vec2 X = node(a, b);
                        Inverse inv = model.inverseNear(X, z0, guess);
                        if (!inv.ok()) inv = model.inverse(X, z0);
                        ok = inv.ok();
                        q[size_t(b * (kGrid + 1) + a)] = inv.s;
                    }
                if (ok) sc.share[size_t(p)] = Share::Starts;
            }
        }
    };

    tbb::parallel_for(0, int(tiles.size()), [&](int slot) {
        const int tile = tiles[size_t(slot)];
        TileStats& ts = tileStats[size_t(slot)];
        if (settings.cancel && settings.cancel->load(std::memory_order_relaxed)) return;
        const int tx = tile % tilesX, ty = tile / tilesX;
        const int i0 = tx * T, i1 = std::min(W, (tx + 1) * T);
        const int j0 = ty * T, j1 = std::min(H, (ty + 1) * T);
        Scratch& sc = scratch.local();
        sc.i0 = i0, sc.i1 = i1, sc.j0 = j0, sc.j1 = j1;
        std::vector<Sample>& samples = sc.samples;
        samples.resize(size_t(i1 - i0) * size_t(j1 - j0) * size_t(spp));
        Sample* sm = samples.data();
        for (int j = j0; j < j1; ++j)
            for (int i = i0; i < i1; ++i)
                for (int s = 0; s < spp; ++s, ++sm) {  // field by field: no temporary to copy
                    const uint32_t pixelIndex = uint32_t(j) * uint32_t(W) + uint32_t(i);
                    const Vec2 o = filter.offset(samplePosition(uint32_t(s), uint32_t(spp), pixelIndex, settings.seed));
                    sm->i = i, sm->j = j, sm->offset = o;
                    sm->X = metric.screenPoint(i + o.x, j + o.y);
                    sm->block = ((j - j0) / B) * blocksAcross + (i - i0) / B;
                    sm->inTile = Vec2((i + o.x - i0 + pad) / (i1 - i0 + 2.0 * pad), (j + o.y - j0 + pad) / (j1 - j0 + 2.0 * pad));
                }
        shareTile(sc, i0, i1, j0, j1);
        std::vector<SampleResult>& results = sc.results;
        results.resize(samples.size());  // each written by traceBatch
        for (size_t b = 0; b < samples.size(); b += kBatch)
            traceBatch(sc, samples.data() + b, std::min(kBatch, samples.size() - b), results.data() + b, ts);

        // Shade, average, and keep the G-buffer of the sample nearest the center; rank
        // the names the samples hit by coverage (Cryptomatte).
        CoverageRanker ranker;
        for (size_t first = 0; first < samples.size(); first += size_t(spp)) {
            const int i = samples[first].i, j = samples[first].j;
            Vec3 colorSum(0.0);
            int covered = 0;
            double bestDist = kInf;
            const SampleResult* center = &results[first];
            ranker.clear();
            for (size_t k = first; k < first + size_t(spp); ++k) {
                const SampleResult& r = results[k];
                // A miss keeps the direction it looked along, for a varying background.
                const Vec3 missDir = !r.hit.hit && shader.backgroundVaries() ? missDirection(samples[k].X)
                                                                            : Vec3(0.0, 0.0, 1.0);
                Vec3 c = shader.backgroundVaries() ? shader.background(missDir) : shader.background();
                if (r.hit.hit) {
                    ++covered;
                    if (ranks) ranker.add(r.hit.segment.objectId, r.hit.segment.instanceId);
                    const ShadeSample at{uint32_t(j) * uint32_t(W) + uint32_t(i), uint32_t(k - first), uint32_t(spp),
                                         settings.seed};
                    c = settings.shade ? shader.shade({r.hit.p, r.hit.segment.normal, r.hit.direction,
                                                       r.hit.segment.objectId}, at, &ts.shading)
                                       : Vec3(1.0);
                }
                if (settings.shadeInputs)
                    (*settings.shadeInputs)[(size_t(j) * size_t(W) + size_t(i)) * size_t(spp) + (k - first)] =
                        r.hit.hit ? ShadePoint{r.hit.p, r.hit.segment.normal, r.hit.direction,
                                               r.hit.segment.objectId}
                                  : ShadePoint{Vec3(0.0), Vec3(0.0, 0.0, -1.0), missDir, -1};
                colorSum += c;
                const double d = glm::length(samples[k].offset - Vec2(0.5));
                if (d < bestDist) bestDist = d, center = &r;
            }
            const size_t at = layout == TileLayout::Image
                                  ? size_t(j) * size_t(W) + size_t(i)
                                  : packedAt[size_t(slot)] + size_t(j - j0) * size_t(i1 - i0) + size_t(i - i0);
            Pixel& px = out[at];
            if (ranks) ranker.rank(spp, &crypto[at * kCryptoRanks]);
            const Vec3 c = colorSum / double(spp);
            px.r = float(c.r), px.g = float(c.g), px.b = float(c.b);
            px.a = float(covered) / float(spp);
            const WarpedRayHit& h = center->hit;
            px.flags = float(h.flags);
            if (h.flags & kFlagFold) ++ts.fold;
            if (h.flags & kFlagNoInverse) ++ts.noInverse;
            if (!h.hit) continue;
            ++ts.hits;
            if (h.flags & kFlagUnrefined) ++ts.unrefined;
            const Vec3 w = rs.camera.toWorld(h.p);
            const Vec3 n = rs.camera.directionToWorld(facingNormal(h.segment.normal, h.direction));
            px.z = float(h.p.z);
            px.px = float(w.x), px.py = float(w.y), px.pz = float(w.z);
            px.nx = float(n.x), px.ny = float(n.y), px.nz = float(n.z);
            px.objectId = float(h.segment.objectId);
            px.instanceId = float(h.segment.instanceId);
            px.projectionId = float(center->projection);
            px.residual = float(h.residual);
            ts.residualMax = std::max(ts.residualMax, h.residual);
            ts.residualSum += h.residual;
        }
        progress.advance();
    });
    progress.finish();

    if (stats) {
        RenderStats& st = *stats;
        st = RenderStats{};
        double residualSum = 0.0;
        for (const TileStats& ts : tileStats) {  // fixed order: deterministic sums
            st.subsetRays += ts.subsetRays, st.tracedRays += ts.tracedRays, st.culledRays += ts.culledRays;
            st.walkedRays += ts.walkedRays;
            st.chords += ts.chords, st.segments += ts.segments, st.hits += ts.hits;
            st.maxChords = std::max(st.maxChords, ts.maxChords);
            st.foldPixels += ts.fold, st.unrefinedPixels += ts.unrefined;
            st.noInversePixels += ts.noInverse;
            st.residualMax = std::max(st.residualMax, ts.residualMax);
            residualSum += ts.residualSum;
            st.shadowRays += ts.shading.shadowRays, st.occlusionRays += ts.shading.occlusionRays;
            st.mirrorRays += ts.shading.mirrorRays;
        }
        for (int tile : tiles) st.pixels += long(grid.pixels(tile));
        st.samples = st.pixels * spp;
        st.residualMean = st.hits ? residualSum / double(st.hits) : 0.0;
        st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
}

}  // namespace cz
