// The forward mapping's pipeline (docs/projection.md): tessellate every object copy, bin the
// screen triangles into tiles, z-buffer each tile, then shade the visible samples.
#include "cezanne/raster/raster.h"

#include "cezanne/common/error.h"
#include "cezanne/common/limits.h"
#include "cezanne/common/progress.h"
#include "cezanne/composite/composite.h"
#include "cezanne/image/cryptomatte.h"
#include "cezanne/texture/footprint.h"
#include "cezanne/trace/gbuffer.h"
#include "cezanne/trace/sampler.h"
#include "cezanne/trace/shade.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <optional>

namespace cz {
namespace {

constexpr uint32_t kNoTriangle = ~0u;

// One object copy: what it is, and its tessellation.
struct Job {
    int objectId = 0, instanceId = 0, projection = 0, layer = 0;
    Tessellation mesh;
    std::optional<Sphere> sphere;   // eye space, for spheres
    std::vector<Vec3> vertexColor;  // --gouraud, smooth meshes
};

// A screen triangle as the z-buffer needs it.
struct DrawTri {
    Vec2 x[3];
    double z[3];
    int layer = 0;
    uint32_t job = 0, tri = 0;
};

// The edge function of (a, b) at q, evaluated with the end points in a fixed
// order, so that the two triangles beside an edge get exactly opposite values and
// a sample on the edge goes to exactly one of them.
inline double edgeFunction(const Vec2& a, const Vec2& b, const Vec2& q) {
    const bool swap = b.x < a.x || (b.x == a.x && b.y < a.y);
    const Vec2& lo = swap ? b : a;
    const Vec2& hi = swap ? a : b;
    const double e = (hi.x - lo.x) * (q.y - lo.y) - (hi.y - lo.y) * (q.x - lo.x);
    return swap ? -e : e;
}

// Tie rule for samples exactly on an edge, for edge direction d of a triangle
// oriented to positive area: of d and -d exactly one passes.
inline bool ownsEdge(const Vec2& d) { return d.y < 0.0 || (d.y == 0.0 && d.x > 0.0); }

// A triangle set up for coverage tests.
struct Coverage {
    Vec2 x[3];
    double sign = 1.0;  // orientation: interior edge functions have this sign
    bool own[3]{};      // whether each edge (k + 1, k + 2) takes samples on it
    bool valid = false;

    explicit Coverage(const Vec2 (&v)[3]) {
        for (int k = 0; k < 3; ++k) x[k] = v[k];
        const double area =
            (x[1].x - x[0].x) * (x[2].y - x[0].y) - (x[1].y - x[0].y) * (x[2].x - x[0].x);
        if (!(area != 0.0) || !std::isfinite(area)) return;
        valid = true;
        sign = area > 0.0 ? 1.0 : -1.0;
        for (int k = 0; k < 3; ++k) own[k] = ownsEdge(sign * (x[(k + 2) % 3] - x[(k + 1) % 3]));
    }

    // Barycentric weights of q when it is covered.
    bool covers(const Vec2& q, double (&b)[3]) const {
        double w[3];
        for (int k = 0; k < 3; ++k) {
            w[k] = sign * edgeFunction(x[(k + 1) % 3], x[(k + 2) % 3], q);
            if (w[k] < 0.0 || (w[k] == 0.0 && !own[k])) return false;
        }
        const double sum = w[0] + w[1] + w[2];
        if (!(sum > 0.0)) return false;
        for (int k = 0; k < 3; ++k) b[k] = w[k] / sum;
        return true;
    }
};

// What a covered sample needs to be shaded: where, which way it faces, what colour.
struct Surfel {
    Vec3 p{0.0}, n{0.0}, color{0.0};
};

// What --tol may add in any image, however small: about a second of tessellation.
constexpr double kMinSplitTriangles = 1e5;
constexpr double kSettledMargin = 4.0, kUnsettledMargin = 1e4;

// How many splits the estimate may make on each of `copies` copies before it
// extrapolates: 65536 in all (about a second at most; it stops much sooner
// where the errors are near tol), and at least 1024 a copy.
size_t estimateSplitsPerCopy(size_t copies) {
    return std::clamp<size_t>((size_t(1) << 16) / std::max<size_t>(copies, 1), 1024, 65536);
}

// Refuses a --tol whose tessellation, estimated, would make more triangles than
// max_triangles_per_pixel allows beyond the unsplit ones, or than the memory limit
// leaves after the image.
void checkTessellationBudget(const TriangleEstimate& estimate, double tol, const ResolvedScene& rs,
                             const Limits& lim) {
    const double pixels = double(rs.width) * double(rs.height);
    const double byPixels = estimate.roots() + std::max(kMinSplitTriangles, lim.maxTrianglesPerPixel * pixels);
    const double image = pixels * (kBytesPerPixel + kBytesPerSample * rs.spp);
    const double byMemory = lim.maxMemoryBytes > 0.0
                                ? std::max(0.0, lim.maxMemoryBytes - image) / kBytesPerTessellatedTriangle
                                : kInf;
    const double cap = std::min(byPixels, byMemory);
    const double n = estimate.triangles(tol);
    // A settled estimate came out at 0.3 to 3 times the triangles made on every
    // scene measured. One that has not settled may run far high where a copy's
    // image wraps past the eye or off the image (splits culled further down):
    // from it only a tol 1e4 times over the budget is refused, and the rest is
    // left to the tessellation's own guard.
    if (n <= (estimate.settled() ? kSettledMargin : kUnsettledMargin) * cap) return;
    char head[160], tail[64];
    std::snprintf(head, sizeof head, "--tol %g: its tessellation would make about %.3g triangles", tol, n);
    // 0.5% up, so that the 3 digits printed do not round below the bound.
    std::snprintf(tail, sizeof tail, ": expected --tol >= %.3g", 1.005 * estimate.smallestTol(cap));
    std::string why;
    if (byPixels <= byMemory) {
        char what[256];
        std::snprintf(what, sizeof what,
                      ", more than the %.3g allowed for a %d x %d image (max_triangles_per_pixel = %g "
                      "beyond the %.3g unsplit ones, at least %.3g in all; a scene may raise it in [limits])",
                      byPixels, rs.width, rs.height, lim.maxTrianglesPerPixel, estimate.roots(),
                      kMinSplitTriangles);
        why = what;
    } else {
        why = " (" + formatBytes(n * kBytesPerTessellatedTriangle) + "), more than " +
              memoryLimitText(lim) + " leaves after the image";
    }
    throw InputError(head + why + tail);
}

}  // namespace

Image rasterImage(const ResolvedScene& rs, const EmbreeScene& scene, const RasterSettings& settings,
                  RasterStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    const Scene& sc = *rs.scene;
    const int W = rs.width, H = rs.height, spp = rs.spp;
    Image image(W, H);
    // Cryptomatte ranks: with one sample a pixel the id channels already say it all.
    const bool ranks = settings.cryptomatte && spp > 1;
    if (ranks) assignFrame(image.crypto, size_t(W) * size_t(H) * kCryptoRanks);
    const Shader shader(rs, &scene);
    const Footprints footprints(rs, FootprintMode::True);

    // One job per object copy, in (objectId, instanceId) order: the order of the
    // global triangle index that breaks depth ties.
    std::vector<Job> jobs;
    for (int id = 0; id < int(sc.objects.size()); ++id) {
        const Object& obj = sc.objects[size_t(id)];
        for (int copy = 0; copy < obj.instances(); ++copy) {
            Job job;
            job.objectId = id, job.instanceId = copy, job.projection = obj.projection;
            job.layer = rs.projections[size_t(obj.projection)].layer;
            jobs.push_back(std::move(job));
        }
    }
    const int T = std::max(1, settings.tileSize);
    const int tilesX = (W + T - 1) / T, tilesY = (H + T - 1) / T;
    Progress progress("raster", long(jobs.size()) + long(tilesX) * tilesY, settings.quiet);

    TessellationSettings ts;
    ts.tol = settings.tol;
    ts.nearClip = rs.nearClip;
    ts.sheetLimit = settings.sheetLimit;
    // A small --tol can split without end: each copy stops where its triangles would
    // pass what the memory limit leaves after the image (docs/limits.md).
    const Limits& lim = sc.limits;
    if (lim.maxMemoryBytes > 0.0) {
        const double image = double(W) * double(H) * (kBytesPerPixel + kBytesPerSample * spp);
        const double left = std::max(0.0, lim.maxMemoryBytes - image);
        ts.maxTriangles = std::min(ts.maxTriangles, size_t(left / kBytesPerTessellatedTriangle) + 1);
    }
    auto mapOf = [&](int projection) {
        const ResolvedProjection& rp = rs.projections[size_t(projection)];
        return ScreenMap{&rp.model, rp.placement, rs.window, W, H};
    };
    // What the --tol will cost, from every copy's unsplit triangles, refused before
    // any of it is made (docs/limits.md).
    const size_t splitsPerCopy = estimateSplitsPerCopy(jobs.size());
    const TriangleEstimate estimate = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, jobs.size()), TriangleEstimate{},
        [&](const tbb::blocked_range<size_t>& range, TriangleEstimate acc) {
            for (size_t k = range.begin(); k != range.end(); ++k) {
                const Job& job = jobs[k];
                const BaseMesh base = eyeSpaceMesh(sc.objects[size_t(job.objectId)], job.instanceId, rs.camera);
                acc.add(estimateSplits(base, mapOf(job.projection), ts, splitsPerCopy));
            }
            return acc;
        },
        [](TriangleEstimate a, const TriangleEstimate& b) {
            a.merge(b);
            return a;
        });
    checkTessellationBudget(estimate, ts.tol, rs, lim);
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t k) {
        Job& job = jobs[k];
        const Object& obj = sc.objects[size_t(job.objectId)];
        const ScreenMap map = mapOf(job.projection);
        const BaseMesh base = eyeSpaceMesh(obj, job.instanceId, rs.camera);
        job.sphere = base.sphere;
        job.mesh = tessellate(base, map, ts);
        if (settings.gouraud && settings.shade && !job.mesh.flat && !footprints.textured(job.objectId)) {
            // The thesis's lighting: at the vertices, interpolated across.
            job.vertexColor.resize(job.mesh.vertices.size());
            for (size_t v = 0; v < job.mesh.vertices.size(); ++v) {
                const RasterVertex& rv = job.mesh.vertices[v];
                if (!rv.onSheet) continue;
                const double len = glm::length(rv.n);
                const Vec3 n = len > 0.0 ? rv.n / len : Vec3(0.0, 0.0, -1.0);
                job.vertexColor[v] = shader.shade(
                    ShadePoint{rv.p, n, map.projection->rayTangent(rv.p), job.objectId});
            }
        }
        progress.advance();
    });
    const double tessellated =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    // Screen triangles, in global index order; and those dropped off the sheet.
    std::vector<size_t> offset(jobs.size() + 1, 0), offOffset(jobs.size() + 1, 0);
    for (size_t k = 0; k < jobs.size(); ++k) {
        offset[k + 1] = offset[k] + jobs[k].mesh.triangles.size();
        offOffset[k + 1] = offOffset[k] + jobs[k].mesh.offSheet.size();
    }
    std::vector<DrawTri> tris(offset.back()), offTris(offOffset.back());
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t k) {
        const Job& job = jobs[k];
        auto fill = [&](const std::vector<RasterTriangle>& src, DrawTri* dst) {
            for (size_t t = 0; t < src.size(); ++t) {
                DrawTri& d = dst[t];
                for (int c = 0; c < 3; ++c) {
                    const RasterVertex& v = job.mesh.vertices[src[t].v[size_t(c)]];
                    d.x[c] = v.x;
                    d.z[c] = v.p.z;
                }
                d.layer = job.layer, d.job = uint32_t(k), d.tri = uint32_t(t);
            }
        };
        fill(job.mesh.triangles, tris.data() + offset[k]);
        fill(job.mesh.offSheet, offTris.data() + offOffset[k]);
    });

    // Bins, filled in global index order so each tile sees its triangles in order.
    auto binAll = [&](const std::vector<DrawTri>& list) {
        std::vector<std::vector<uint32_t>> bins(size_t(tilesX) * tilesY);
        for (size_t t = 0; t < list.size(); ++t) {
            const DrawTri& d = list[t];
            double lo[2] = {kInf, kInf}, hi[2] = {-kInf, -kInf};
            bool finite = true;
            for (int c = 0; c < 3; ++c) {
                finite &= isFinite(d.x[c]);
                lo[0] = std::min(lo[0], d.x[c].x), hi[0] = std::max(hi[0], d.x[c].x);
                lo[1] = std::min(lo[1], d.x[c].y), hi[1] = std::max(hi[1], d.x[c].y);
            }
            if (!finite || hi[0] < 0.0 || hi[1] < 0.0 || lo[0] >= W || lo[1] >= H) continue;
            const int i0 = std::max(0, int(std::floor(lo[0]))),
                      i1 = std::min(W - 1, int(std::floor(hi[0])));
            const int j0 = std::max(0, int(std::floor(lo[1]))),
                      j1 = std::min(H - 1, int(std::floor(hi[1])));
            for (int ty = j0 / T; ty <= j1 / T; ++ty)
                for (int tx = i0 / T; tx <= i1 / T; ++tx)
                    bins[size_t(ty) * tilesX + tx].push_back(uint32_t(t));
        }
        return bins;
    };
    const auto bins = binAll(tris);
    const auto offBins = binAll(offTris);

    struct TileStats {
        long hits = 0, fold = 0;
    };
    std::vector<TileStats> tileStats(size_t(tilesX) * tilesY);

    tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
        const int tx = tile % tilesX, ty = tile / tilesX;
        const int i0 = tx * T, j0 = ty * T;
        const int tw = std::min(W, i0 + T) - i0, th = std::min(H, j0 + T) - j0;
        const size_t n = size_t(tw) * th * spp;

        // Sample positions (image pixels), the tracer's (docs/projection.md).
        std::vector<Vec2> q(n);
        for (int j = 0; j < th; ++j)
            for (int i = 0; i < tw; ++i) {
                const uint32_t pixelIndex = uint32_t(j0 + j) * uint32_t(W) + uint32_t(i0 + i);
                for (int s = 0; s < spp; ++s) {
                    const Vec2 o =
                        samplePosition(uint32_t(s), uint32_t(spp), pixelIndex, settings.seed);
                    q[(size_t(j) * tw + i) * spp + s] = Vec2(i0 + i + o.x, j0 + j + o.y);
                }
            }

        // The z-buffer: nearest eye depth, a higher layer over a lower, ties to the
        // earlier triangle (bins are in global order).
        std::vector<double> depth(n, kInf);
        std::vector<int> layer(n, 0);
        std::vector<uint32_t> winner(n, kNoTriangle);
        auto pixelRange = [&](const DrawTri& d, int& a0, int& a1, int& b0, int& b1) {
            double lx = kInf, hx = -kInf, ly = kInf, hy = -kInf;
            for (int c = 0; c < 3; ++c) {
                lx = std::min(lx, d.x[c].x), hx = std::max(hx, d.x[c].x);
                ly = std::min(ly, d.x[c].y), hy = std::max(hy, d.x[c].y);
            }
            a0 = std::max(i0, int(std::floor(lx))), a1 = std::min(i0 + tw - 1, int(std::floor(hx)));
            b0 = std::max(j0, int(std::floor(ly))), b1 = std::min(j0 + th - 1, int(std::floor(hy)));
        };
        for (uint32_t t : bins[size_t(tile)]) {
            const DrawTri& d = tris[t];
            const Coverage cov(d.x);
            if (!cov.valid) continue;
            int a0, a1, b0, b1;
            pixelRange(d, a0, a1, b0, b1);
            for (int j = b0; j <= b1; ++j)
                for (int i = a0; i <= a1; ++i)
                    for (int s = 0; s < spp; ++s) {
                        const size_t k = (size_t(j - j0) * tw + (i - i0)) * spp + s;
                        double b[3];
                        if (!cov.covers(q[k], b)) continue;
                        const double z = b[0] * d.z[0] + b[1] * d.z[1] + b[2] * d.z[2];
                        const LayeredHit current{winner[k] != kNoTriangle, layer[k], depth[k]};
                        if (drawnOver(LayeredHit{true, d.layer, z}, current)) {
                            depth[k] = z, layer[k] = d.layer, winner[k] = t;
                        }
                    }
        }
        // Pixel centers covered by geometry beyond a fold (flags bit 0).
        std::vector<char> fold(size_t(tw) * th, 0);
        for (uint32_t t : offBins[size_t(tile)]) {
            const DrawTri& d = offTris[t];
            const Coverage cov(d.x);
            if (!cov.valid) continue;
            int a0, a1, b0, b1;
            pixelRange(d, a0, a1, b0, b1);
            for (int j = b0; j <= b1; ++j)
                for (int i = a0; i <= a1; ++i) {
                    double b[3];
                    if (cov.covers(Vec2(i + 0.5, j + 0.5), b))
                        fold[size_t(j - j0) * tw + (i - i0)] = 1;
                }
        }

        // Attributes of a covered sample, linear in screen space over its triangle.
        auto surfel = [&](uint32_t t, const Vec2& at, Vec3& incoming) {
            const DrawTri& d = tris[t];
            const Job& job = jobs[d.job];
            const RasterTriangle& rt = job.mesh.triangles[d.tri];
            double b[3];
            if (!Coverage(d.x).covers(at, b)) b[0] = b[1] = b[2] = 1.0 / 3.0;  // cannot happen
            const RasterVertex* v[3];
            for (int c = 0; c < 3; ++c) v[c] = &job.mesh.vertices[rt.v[size_t(c)]];
            Surfel sf;
            sf.p = b[0] * v[0]->p + b[1] * v[1]->p + b[2] * v[2]->p;
            Vec3 nrm = job.mesh.flat ? job.mesh.faceNormals[rt.base]
                                     : b[0] * v[0]->n + b[1] * v[1]->n + b[2] * v[2]->n;
            const Projection& proj = rs.projections[size_t(job.projection)].model;
            incoming = proj.rayTangent(sf.p);
            if (job.sphere) {
                // Onto the exact sphere, along the ray through the point (so it still
                // lands where it did): the chord triangles lie inside the sphere, and
                // a point there would sit too deep and shadow itself against the
                // exact sphere of the shadow rays. Where the sphere faces the viewer
                // the sag is along the view, invisible to the screen tolerance.
                const Vec3 o = sf.p - job.sphere->center;
                const double bh = glm::dot(incoming, o);
                const double disc =
                    bh * bh - (glm::dot(o, o) - job.sphere->radius * job.sphere->radius);
                if (disc >= 0.0) {
                    const double r = std::sqrt(disc);
                    const double t = std::abs(-bh - r) < std::abs(-bh + r) ? -bh - r : -bh + r;
                    const Vec3 on = sf.p + t * incoming;
                    if (on.z > rs.nearClip) sf.p = on, nrm = on - job.sphere->center;
                }
            }
            double len = glm::length(nrm);
            if (!(len > 0.0)) {
                nrm = glm::cross(v[1]->p - v[0]->p, v[2]->p - v[0]->p);
                len = glm::length(nrm);
            }
            sf.n = len > 0.0 ? nrm / len : -incoming;
            if (!settings.shade) {
                sf.color = Vec3(1.0);
            } else if (settings.gouraud && !footprints.textured(job.objectId)) {  // textures need UVs: per sample
                if (!job.vertexColor.empty()) {
                    for (int c = 0; c < 3; ++c) sf.color += b[c] * job.vertexColor[rt.v[size_t(c)]];
                } else {
                    // Flat faces: each corner lit with the face normal.
                    for (int c = 0; c < 3; ++c)
                        sf.color += b[c] * shader.shade(ShadePoint{v[c]->p, sf.n,
                                                                   proj.rayTangent(v[c]->p),
                                                                   job.objectId});
                }
            } else {
                ShadePoint sp{sf.p, sf.n, incoming, job.objectId};
                if (footprints.textured(job.objectId))
                    footprints.fill(sp, pointUv(rs, job.objectId, job.instanceId, rt.base, sf.p, sf.n), job.projection);
                sf.color = shader.shade(sp);
            }
            return sf;
        };

        TileStats& st = tileStats[size_t(tile)];
        CoverageRanker ranker;
        for (int j = 0; j < th; ++j)
            for (int i = 0; i < tw; ++i) {
                const size_t base = (size_t(j) * tw + i) * spp;
                PixelSamples samples;  // the G-buffer is the sample nearest the center
                Surfel centerSurfel;
                Vec3 centerIncoming(0.0, 0.0, 1.0);
                ranker.clear();
                for (int s = 0; s < spp; ++s) {
                    const size_t k = base + s;
                    const bool hit = winner[k] != kNoTriangle;
                    Vec3 c = shader.background();
                    Surfel sf;
                    Vec3 incoming(0.0, 0.0, 1.0);
                    if (hit) {
                        if (ranks) {
                            const Job& job = jobs[tris[winner[k]].job];
                            ranker.add(job.objectId, job.instanceId);
                        }
                        sf = surfel(winner[k], q[k], incoming);
                        c = sf.color;
                    }
                    if (samples.add(s, q[k] - Vec2(i0 + i, j0 + j), c, hit) && hit)
                        centerSurfel = sf, centerIncoming = incoming;
                }
                Pixel& px = image.at(i0 + i, j0 + j);
                if (ranks)
                    ranker.rank(spp, &image.crypto[(size_t(j0 + j) * W + i0 + i) * kCryptoRanks]);
                samples.writeColor(px, spp);
                const bool folded = fold[size_t(j) * tw + i];
                px.flags = float(folded ? kFlagFold : 0u);
                st.fold += folded;
                const uint32_t t = winner[base + size_t(samples.center())];
                if (t == kNoTriangle) continue;
                ++st.hits;
                const Job& job = jobs[tris[t].job];
                writeGBuffer(px, rs.camera,
                             {centerSurfel.p, centerSurfel.n, centerIncoming, job.objectId, job.instanceId,
                              job.projection, 0.0});
            }
        progress.advance();
    });
    progress.finish();

    if (stats) {
        RasterStats& st = *stats;
        st = RasterStats{};
        for (const Job& job : jobs) {
            st.triangles += long(job.mesh.triangles.size());
            st.vertices += long(job.mesh.vertices.size());
            st.offSheetTriangles += long(job.mesh.offSheet.size());
            st.culledTriangles += job.mesh.culled;
        }
        for (const TileStats& t : tileStats) st.hits += t.hits, st.foldPixels += t.fold;
        st.estimatedTriangles = estimate.triangles(ts.tol);
        st.pixels = long(W) * H;
        st.tessellateSeconds = tessellated;
        st.seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    return image;
}

}  // namespace cz
