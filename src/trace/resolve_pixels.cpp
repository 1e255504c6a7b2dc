// Stage 4 of a tile: its samples shaded and resolved into pixels (resolve_pixels.h).
#include "cezanne/trace/resolve_pixels.h"

#include "cezanne/image/cryptomatte.h"
#include "cezanne/trace/gbuffer.h"

namespace cz {

void resolvePixels(const RenderContext& ctx, const Shader& shader, const TileRect& t,
                   const std::vector<Sample>& samples, const std::vector<SampleResult>& results,
                   const TileOutput& out, TileStats& ts) {
    const int spp = ctx.rs.spp;
    const RenderSettings& set = ctx.settings;
    const bool varies = shader.backgroundVaries();
    const Vec3 flat = varies ? Vec3(0.0) : shader.background();
    // A shading point is made only where something reads it: one sample a pixel
    // in an unshaded render writes its G-buffer straight from the hit (the
    // texture footprints are read by the shading alone).
    const bool points = set.shade || set.shadeInputs;
    CoverageRanker ranker;
    for (size_t first = 0; first < samples.size(); first += size_t(spp)) {
        const int i = samples[first].i, j = samples[first].j;
        PixelSamples px;
        ranker.clear();
        for (int s = 0; s < spp; ++s) {
            const SampleResult& r = results[first + size_t(s)];
            const bool hit = r.hit.hit;
            Vec3 c = hit ? Vec3(1.0) : flat;
            if (points || (!hit && varies)) {
                // A miss keeps the direction it looked along, for a varying background.
                const Vec3 missDir =
                    !hit && varies ? ctx.missDirection(samples[first + size_t(s)].X) : Vec3(0.0, 0.0, 1.0);
                ShadePoint sp = hit ? ShadePoint{r.hit.p, r.hit.segment.normal, r.hit.direction, r.hit.segment.objectId}
                                    : ShadePoint{Vec3(0.0), Vec3(0.0, 0.0, -1.0), missDir, -1};
                if (hit && ctx.footprints.textured(sp.objectId))
                    ctx.footprints.fill(sp, hitUv(ctx.rs, r.hit.segment), r.projection);
                if (!hit && varies) c = shader.background(missDir);
                if (hit && set.shade) {
                    const ShadeSample at{uint32_t(j) * uint32_t(ctx.rs.width) + uint32_t(i), uint32_t(s),
                                         uint32_t(spp), set.seed};
                    c = shader.shade(sp, at, &ts.shading);
                }
                if (set.shadeInputs)
                    (*set.shadeInputs)[(size_t(j) * size_t(ctx.rs.width) + size_t(i)) * size_t(spp) + size_t(s)] = sp;
            }
            if (hit && out.crypto) ranker.add(r.hit.segment.objectId, r.hit.segment.instanceId);
            // One sample a pixel is its own center: not waiting on the distance.
            if (spp == 1) px.addColor(c, hit);
            else px.add(s, samples[first + size_t(s)].offset, c, hit);
        }
        const size_t at = out.at(ctx, t, i, j);
        Pixel& pixel = out.out[at];
        if (out.crypto) ranker.rank(spp, &out.crypto[at * kCryptoRanks]);
        px.writeColor(pixel, spp);
        const SampleResult& center = results[first + size_t(spp == 1 ? 0 : px.center())];
        const WarpedRayHit& h = center.hit;
        pixel.flags = float(h.flags);
        if (h.flags & kFlagFold) ++ts.fold;
        if (h.flags & kFlagNoInverse) ++ts.noInverse;
        if (!h.hit) continue;
        ++ts.hits;
        if (h.flags & kFlagUnrefined) ++ts.unrefined;
        writeGBuffer(pixel, ctx.rs.camera,
                     {h.p, h.segment.normal, h.direction, h.segment.objectId, h.segment.instanceId,
                      center.projection, h.residual});
        ts.residualMax = std::max(ts.residualMax, h.residual);
        ts.residualSum += h.residual;
    }
}

}  // namespace cz
