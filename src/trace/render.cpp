// The ray tracer's tile loop: each tile planned, traced batch by batch, and
// resolved into pixels, the stages in their own files (kernel.h names them).
#include "cezanne/trace/render.h"

#include "cezanne/common/progress.h"
#include "cezanne/trace/kernel.h"
#include "cezanne/trace/plan_cache.h"
#include "cezanne/trace/resolve_pixels.h"
#include "cezanne/trace/sampler.h"
#include "cezanne/trace/tile_plan.h"
#include "cezanne/trace/trace_batch.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <numeric>

namespace cz {
namespace {

// One thread's buffers, reused tile after tile.
struct TileScratch {
    std::vector<Sample> samples;
    std::vector<SampleResult> results;
    TilePlans plans;
    BatchScratch batch;
};

void addStats(const TileStats& ts, RenderStats& st, double& residualSum) {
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

}  // namespace

TileGrid tileGrid(const ResolvedScene& rs, const RenderSettings& settings) {
    const int T = settings.tileSize;
    return {T, (rs.width + T - 1) / T, (rs.height + T - 1) / T, rs.width, rs.height};
}

RenderContext::RenderContext(const ResolvedScene& rs_, const EmbreeScene& scene_, const RenderSettings& settings_)
    : rs(rs_), scene(scene_), settings(settings_), metric{rs_.window, rs_.width, rs_.height},
      tfar(1.0f + settings_.ray.chordOverlap), P(int(rs_.projections.size())), grid(tileGrid(rs_, settings_)),
      footprints(rs_, settings_.footprint), filter(rs_.scene->render), pad(filter.margin()),
      zBack(rs_.zFar > 0.0 ? rs_.zFar : rs_.camera.lookAtDepth) {
    inTile = std::any_of(rs.projections.begin(), rs.projections.end(), [](const ResolvedProjection& rp) {
        return !std::holds_alternative<PlaneSurface>(rp.model.surface);
    });
    ranges.resize(size_t(P));
    bounds.resize(size_t(P));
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
    // Tiles are planned in square blocks (planTile): smaller blocks give tighter
    // bundles of rays, so fewer chords, for more planning.
    B = std::max(1, std::min(settings.planBlock, grid.size));
    blocksAcross = (grid.size + B - 1) / B;
    blocksPerTile = blocksAcross * blocksAcross;
}

Vec3 RenderContext::missDirection(const Vec2& X) const {
    const Projection& model = rs.projections[0].model;
    const Inverse a = model.inverse(X, zBack), b = model.inverse(X, 0.9 * zBack);
    const Vec3 d = a.ok() && b.ok() ? a.p - b.p : Vec3(0.0);
    return glm::length(d) > 0.0 ? glm::normalize(d) : Vec3(0.0, 0.0, 1.0);
}

void tileSamples(const RenderContext& ctx, const TileRect& t, std::vector<Sample>& out) {
    const int spp = ctx.rs.spp, W = ctx.rs.width;
    out.resize(size_t(t.i1 - t.i0) * size_t(t.j1 - t.j0) * size_t(spp));
    Sample* sm = out.data();
    const double w = t.i1 - t.i0 + 2.0 * ctx.pad, h = t.j1 - t.j0 + 2.0 * ctx.pad;
    // One sample a pixel sits where samplePosition puts every single sample.
    const Vec2 single = ctx.filter.offset(samplePosition(0, 1, 0, ctx.settings.seed));
    // Pixels in kQuad x kQuad squares, the squares in rows: Embree packs a stream's
    // consecutive rays into packets, and a square's rays stay closer together than
    // a row's.
    for (int qj = t.j0; qj < t.j1; qj += kQuad)
        for (int qi = t.i0; qi < t.i1; qi += kQuad)
            for (int j = qj; j < std::min(t.j1, qj + kQuad); ++j) {
                const int blockRow = ((j - t.j0) / ctx.B) * ctx.blocksAcross;
                for (int i = qi; i < std::min(t.i1, qi + kQuad); ++i) {
                    const uint32_t pixelIndex = uint32_t(j) * uint32_t(W) + uint32_t(i);
                    const int block = blockRow + (i - t.i0) / ctx.B;
                    for (int s = 0; s < spp; ++s, ++sm) {  // field by field: no temporary to copy
                        const Vec2 o = spp == 1 ? single
                                                : ctx.filter.offset(samplePosition(uint32_t(s), uint32_t(spp),
                                                                                   pixelIndex, ctx.settings.seed));
                        sm->i = i, sm->j = j, sm->offset = o;
                        sm->X = ctx.metric.screenPoint(i + o.x, j + o.y);
                        sm->block = block;
                        // Its divisions only where they are read (2% of a perspective render).
                        sm->inTile = ctx.inTile ? Vec2((i + o.x - t.i0 + ctx.pad) / w, (j + o.y - t.j0 + ctx.pad) / h)
                                                : Vec2(0.0);
                    }
                }
            }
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
    const RenderContext ctx(rs, scene, settings);
    const Shader shader(rs, &scene);
    // Cryptomatte ranks: with one sample a pixel the id channels already say it all.
    CryptoRank* ranks = rs.spp > 1 ? crypto : nullptr;
    std::vector<TileStats> tileStats(tiles.size());
    std::vector<size_t> packedAt(tiles.size(), 0);  // TileLayout::Packed: where each tile starts in `out`
    for (size_t k = 1; k < tiles.size(); ++k) packedAt[k] = packedAt[k - 1] + ctx.grid.pixels(tiles[k - 1]);
    Progress progress("render", long(tiles.size()), settings.quiet);
    tbb::enumerable_thread_specific<TileScratch> scratch;
    if (settings.planCache) settings.planCache->begin(ctx);

    tbb::parallel_for(0, int(tiles.size()), [&](int slot) {
        if (settings.cancel && settings.cancel->load(std::memory_order_relaxed)) return;
        const int tile = tiles[size_t(slot)];
        const TileRect t{ctx.grid.x0(tile), ctx.grid.x0(tile) + ctx.grid.tileWidth(tile), ctx.grid.y0(tile),
                         ctx.grid.y0(tile) + ctx.grid.tileHeight(tile)};
        TileStats& ts = tileStats[size_t(slot)];
        TileScratch& sc = scratch.local();
        tileSamples(ctx, t, sc.samples);
        const TilePlans* plans = &sc.plans;
        if (settings.planCache) plans = &settings.planCache->plan(ctx, t, tile);
        else planTileShares(ctx, t, sc.plans);
        sc.results.resize(sc.samples.size());
        for (size_t b = 0; b < sc.samples.size(); b += kBatch)
            traceBatch(ctx, t, *plans, sc.batch, sc.samples.data() + b, std::min(kBatch, sc.samples.size() - b),
                       sc.results.data() + b, ts);
        const TileOutput to{out, ranks, packedAt[size_t(slot)], layout == TileLayout::Packed};
        resolvePixels(ctx, shader, t, sc.samples, sc.results, to, ts);
        progress.advance();
    });
    progress.finish();

    if (stats) {
        RenderStats& st = *stats;
        st = RenderStats{};
        double residualSum = 0.0;
        for (const TileStats& ts : tileStats) addStats(ts, st, residualSum);  // fixed order: deterministic sums
        for (int tile : tiles) st.pixels += long(ctx.grid.pixels(tile));
        st.samples = st.pixels * rs.spp;
        st.residualMean = st.hits ? residualSum / double(st.hits) : 0.0;
        st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
}

}  // namespace cz
