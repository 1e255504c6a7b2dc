// The tile loop of the ray tracer (SPEC 4, 5, 7 compositing, 9 outputs).
#include "cezanne/trace/render.h"

#include "cezanne/common/progress.h"
#include "cezanne/composite/composite.h"
#include "cezanne/trace/sampler.h"
#include "cezanne/trace/shade.h"

#include <tbb/parallel_for.h>

#include <chrono>

namespace cz {
namespace {

struct SampleResult {
    WarpedRayHit hit;
    int projection = -1;
};

struct TileStats {
    long subsetRays = 0, tracedRays = 0, chords = 0, segments = 0, hits = 0;
    long fold = 0, unrefined = 0, noInverse = 0;
    double residualMax = 0.0, residualSum = 0.0;
};

}  // namespace

Image renderImage(const ResolvedScene& rs, const EmbreeScene& scene, const RenderSettings& settings,
                  RenderStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    const int W = rs.width, H = rs.height, spp = rs.spp;
    Image image(W, H);
    const Shader shader(rs, &scene);
    const PixelMetric metric{rs.window, W, H};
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
        bounds[size_t(p)] = {b[0], b[1]};
    }

    const int T = settings.tileSize;
    const int tilesX = (W + T - 1) / T, tilesY = (H + T - 1) / T;
    std::vector<TileStats> tileStats(size_t(tilesX) * tilesY);
    Progress progress("render", long(tilesX) * tilesY, settings.quiet);

    auto traceSample = [&](const Vec2& X, TileStats& ts) {
        SampleResult best;
        LayeredHit bestKey;
        unsigned missFlags = 0;  // folds and empty curves of the subsets that missed
        for (int p = 0; p < P; ++p) {
            if (scene.subsetEmpty(p)) continue;
            const ResolvedProjection& rp = rs.projections[size_t(p)];
            const Vec2 Xi = rp.placement.invert(X);
            auto intersect = [&](const Vec3& org, const Vec3& dir, SegmentHit& hit) {
                return scene.intersect(p, org, dir, 0.0f, tfar, hit);
            };
            auto near = [&](const Vec3& center, double radius) {
                return scene.anyWithin(p, center, radius);
            };
            const WarpedRayHit h = traceWarpedRay(rp.model, Xi, ranges[size_t(p)][0],
                                                  ranges[size_t(p)][1], bounds[size_t(p)], metric,
                                                  settings.ray, intersect, near);
            ++ts.subsetRays;
            if (!(h.flags & kFlagNoInverse)) ++ts.tracedRays;
            ts.chords += h.chords;
            ts.segments += h.rays;
            const LayeredHit key{h.hit, rp.layer, h.p.z};
            if (drawnOver(key, bestKey)) {
                best.hit = h;
                best.projection = p;
                bestKey = key;
            } else if (!h.hit) {
                missFlags |= h.flags;
            }
        }
        if (!bestKey.hit) best.hit.flags = missFlags;
        return best;
    };

    tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
        TileStats& ts = tileStats[size_t(tile)];
        const int tx = tile % tilesX, ty = tile / tilesX;
        for (int j = ty * T; j < std::min(H, (ty + 1) * T); ++j) {
            for (int i = tx * T; i < std::min(W, (tx + 1) * T); ++i) {
                const uint32_t pixelIndex = uint32_t(j) * uint32_t(W) + uint32_t(i);
                Vec3 colorSum(0.0);
                int covered = 0;
                double bestDist = kInf;
                SampleResult center;
                for (int s = 0; s < spp; ++s) {
                    const Vec2 o = samplePosition(uint32_t(s), uint32_t(spp), pixelIndex, settings.seed);
                    const Vec2 X = rs.window.screenPoint(i + o.x, j + o.y, W, H);
                    const SampleResult r = traceSample(X, ts);
                    Vec3 c = shader.background();
                    if (r.hit.hit) {
                        ++covered;
                        if (settings.shade) {
                            ShadePoint sp{r.hit.p, r.hit.segment.normal, r.hit.direction,
                                          r.hit.segment.objectId};
                            c = shader.shade(sp);
                        } else {
                            c = Vec3(1.0);
                        }
                    }
                    colorSum += c;
                    const double d = glm::length(o - Vec2(0.5));
                    if (d < bestDist) bestDist = d, center = r;
                }
                Pixel& px = image.at(i, j);
                const Vec3 c = colorSum / double(spp);
                px.r = float(c.r), px.g = float(c.g), px.b = float(c.b);
                px.a = float(covered) / float(spp);
                const WarpedRayHit& h = center.hit;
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
                px.projectionId = float(center.projection);
                px.residual = float(h.residual);
                ts.residualMax = std::max(ts.residualMax, h.residual);
                ts.residualSum += h.residual;
            }
        }
        progress.advance();
    });
    progress.finish();

    if (stats) {
        RenderStats& st = *stats;
        st = RenderStats{};
        double residualSum = 0.0;
        for (const TileStats& ts : tileStats) {  // fixed order: deterministic sums
            st.subsetRays += ts.subsetRays, st.tracedRays += ts.tracedRays;
            st.chords += ts.chords, st.segments += ts.segments, st.hits += ts.hits;
            st.foldPixels += ts.fold, st.unrefinedPixels += ts.unrefined;
            st.noInversePixels += ts.noInverse;
            st.residualMax = std::max(st.residualMax, ts.residualMax);
            residualSum += ts.residualSum;
        }
        st.pixels = long(W) * H;
        st.samples = st.pixels * spp;
        st.residualMean = st.hits ? residualSum / double(st.hits) : 0.0;
        st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    return image;
}

}  // namespace cz
