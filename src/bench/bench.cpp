// The sections of `cezanne bench` (bench/bench.h): each builds its worlds, times
// the renders (best of a few runs; renders are deterministic, so every run gives
// the same picture) and writes one CSV row per measurement.
#include "cezanne/bench/bench.h"

#include "cezanne/bench/bare_embree.h"
#include "cezanne/bench/bench_scenes.h"
#include "cezanne/bench/hit_loss.h"
#include "cezanne/bench/measure.h"
#include "cezanne/common/error.h"
#include "cezanne/raster/raster.h"
#include "cezanne/trace/render.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <thread>
#include <time.h>

namespace cz {
namespace {

// What a mode measures (the figures the CSVs state).
struct Mode {
    int width = 320, height = 240;
    std::vector<double> tols{1, 0.3, 0.1, 0.03, 0.01};
    double refTol = 0.001;                  // the reference render
    std::vector<double> rasterRefTols{0.001, 0.003};  // tried in order for the cross-check
    int repeats = 5;                        // best of, for the ratios (the machine is shared)
    double budget = 0.3;                    // seconds: and more runs while they took less
    double baselineTol = 0.05;              // the target tol for bent rays
    int embreeWidth = 640, embreeHeight = 480;
    std::vector<double> megapixels{0.25, 0.5, 1, 2, 4, 8};
    std::vector<long> triangleCounts{100'000, 250'000, 500'000, 1'000'000, 2'000'000, 4'000'000};
    std::vector<std::string> subsetScenes{"still-life", "workshop"};
    long knotTriangles = 1'000'000;         // the mesh scene: >= 1M triangles
    bool tilePlans = true;                  // RenderSettings::planTiles (off: the ablation)
    bool chordStreams = true;               // RenderSettings::chordStreams (off: the ablation)
    bool occupancy = true;                  // RenderSettings::occupancy (off: the ablation)
    int planBlock = RenderSettings{}.planBlock;
};

Mode modeFor(const BenchOptions& o) {
    Mode m;
    if (o.quick) {
        m.width = 160, m.height = 120;
        m.tols = {1, 0.1, 0.01};
        m.rasterRefTols = {};  // the sweep's finest raster is the cross-check
        m.repeats = 2;
        m.budget = 0.05;
        m.embreeWidth = 320, m.embreeHeight = 240;
        m.megapixels = {};
        m.triangleCounts = {100'000, 300'000};
        m.subsetScenes = {"still-life"};
        m.knotTriangles = 200'000;  // the raster of 1M triangles alone would take a minute
    }
    if (o.knotTriangles > 0) m.knotTriangles = o.knotTriangles;
    m.tilePlans = o.tilePlans;
    m.chordStreams = o.chordStreams;
    m.occupancy = o.occupancy;
    if (o.planBlock > 0) m.planBlock = o.planBlock;
    if (o.width > 0) m.width = o.width;
    if (o.height > 0) m.height = o.height;
    return m;
}

// The hit-loss table's reference tol (issue 14).
constexpr double kHitLossRefTol = 0.002;

int threadsNow() {
    return int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
}

// CPU seconds of the whole process so far (every thread, user and system).
double processCpuSeconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Runs `f` (which returns its own seconds) at least `minRuns` times, and again
// (up to 50) while the runs so far took less than `budget` seconds; the best
// time. A budget rides out the machine's bursts of noise on short renders.
//
// `cpu`, where given: the least CPU time of the process (every thread, user and
// system) over the same runs. It counts only the time the process ran, so on a
// machine shared with other jobs it is steadier than the wall time.
double bestOf(int minRuns, double budget, const std::function<double()>& f, double* cpu = nullptr) {
    double best = kInf, total = 0.0, bestCpu = kInf;
    for (int run = 0; run < std::max(minRuns, 50); ++run) {
        if (run >= minRuns && total >= budget) break;
        const double c0 = processCpuSeconds();
        const double s = f();
        bestCpu = std::min(bestCpu, processCpuSeconds() - c0);
        best = std::min(best, s);
        total += s;
    }
    if (cpu) *cpu = bestCpu;
    return best;
}

template <class Stats>
struct Run {
    Image image;  // of the first run
    Stats stats;
    double seconds = 0.0;  // the best run's
    double cpu = 0.0;      // the least CPU time of a run (bestOf)
};
using TraceRun = Run<RenderStats>;
using RasterRun = Run<RasterStats>;

// bestOf over `render(stats)`, which returns its image and fills its stats.
template <class Stats, class Render>
Run<Stats> timedRun(int minRuns, double budget, Render&& render) {
    Run<Stats> r;
    bool have = false;
    r.seconds = bestOf(minRuns, budget, [&] {
        Stats st;
        Image img = render(st);
        if (!have) r.image = std::move(img), r.stats = st, have = true;
        return st.seconds;
    }, &r.cpu);
    return r;
}

TraceRun traceRun(const Mode& mode, const BenchWorld& w, double tol, bool shade, int minRuns, double budget) {
    RenderSettings set;
    set.planTiles = mode.tilePlans;
    set.chordStreams = mode.chordStreams;
    set.occupancy = mode.occupancy;
    set.planBlock = mode.planBlock;
    set.ray.tol = tol;
    set.shade = shade;
    set.quiet = true;
    return timedRun<RenderStats>(minRuns, budget,
                                 [&](RenderStats& st) { return renderImage(w.rs, *w.embree, set, &st); });
}

RasterRun rasterRun(const BenchWorld& w, double tol, bool shade, int minRuns, double budget) {
    RasterSettings set;
    set.tol = tol;
    set.shade = shade;
    set.quiet = true;
    return timedRun<RasterStats>(minRuns, budget,
                                 [&](RasterStats& st) { return rasterImage(w.rs, *w.embree, set, &st); });
}

class Bench {
public:
    explicit Bench(const BenchOptions& o) : opt_(o), mode_(modeFor(o)) {
        scenes_ = o.scenes.empty() ? benchSceneNames() : o.scenes;
        for (const std::string& s : scenes_)
            if (std::find(benchSceneNames().begin(), benchSceneNames().end(), s) ==
                benchSceneNames().end())
                throw InputError("bench: --scenes: unknown scene '" + s + "'");
        for (const std::string& p : o.projections)
            if (std::none_of(benchProjections().begin(), benchProjections().end(),
                             [&](const BenchProjection& b) { return b.name == p; }))
                throw InputError("bench: --projections: unknown projection '" + p + "'");
        for (const BenchProjection& b : benchProjections())
            if (o.projections.empty() || b.name == "perspective" ||
                std::find(o.projections.begin(), o.projections.end(), b.name) != o.projections.end())
                projections_.push_back(b);
    }

    void run() {
        static const std::vector<std::string> all = {"triangles", "sweep", "baseline",
                                                     "embree", "pixels", "subsets"};
        // Only when asked for: hitloss (it reads the repository's scenes/).
        static const std::vector<std::string> extra = {"hitloss"};
        std::vector<std::string> chosen = opt_.sections.empty() ? all : opt_.sections;
        for (const std::string& s : chosen)
            if (std::find(all.begin(), all.end(), s) == all.end() &&
                std::find(extra.begin(), extra.end(), s) == extra.end())
                throw InputError("bench: --sections: unknown section '" + s + "'");
        writeMachine(chosen);
        // Triangles first: the peak resident set only grows, so its figures mean
        // most before the big sweep renders have raised it.
        std::vector<std::string> order = all;
        order.insert(order.end(), extra.begin(), extra.end());
        for (const std::string& s : order) {
            if (std::find(chosen.begin(), chosen.end(), s) == chosen.end()) continue;
            const auto start = std::chrono::steady_clock::now();
            if (s == "sweep") sweep();
            else if (s == "baseline") baseline();
            else if (s == "embree") embree();
            else if (s == "pixels") pixels();
            else if (s == "triangles") triangles();
            else if (s == "subsets") subsets();
            else if (s == "hitloss") hitloss();
            say("bench: section %s done in %.1f s\n", s.c_str(), secondsSince(start));
        }
    }

private:
    template <class... Args>
    void say(const char* fmt, Args... args) const {
        if (opt_.quiet) return;
        std::printf(fmt, args...);
        std::fflush(stdout);
    }

    std::unique_ptr<BenchWorld> world(const std::string& scene, int w, int h, long knot = 0) const {
        Scene s = makeBenchScene(scene, w, h, knot > 0 ? knot : mode_.knotTriangles);
        return BenchWorld::make(std::move(s));
    }

    void writeMachine(const std::vector<std::string>& chosen) {
        Csv m(opt_.out / "machine.csv", {"key", "value"});
        auto kv = [&](const std::string& k, const std::string& v) { m << k << v, m.end(); };
        std::string cpu = cpuModel();
        std::replace(cpu.begin(), cpu.end(), ',', ' ');  // one CSV field
        kv("cpu", cpu);
        kv("hardware_threads", std::to_string(std::thread::hardware_concurrency()));
        kv("threads", std::to_string(threadsNow()));
        kv("embree", RTC_VERSION_STRING);
        kv("mode", opt_.quick ? "quick" : "full");
        kv("tile_plans", mode_.tilePlans ? "on" : "off");
        kv("chord_streams", mode_.chordStreams ? "on" : "off");
        kv("occupancy", mode_.occupancy ? "on" : "off");
        kv("plan_block", std::to_string(mode_.planBlock));
        kv("sweep_resolution", std::to_string(mode_.width) + "x" + std::to_string(mode_.height));
        kv("embree_resolution",
           std::to_string(mode_.embreeWidth) + "x" + std::to_string(mode_.embreeHeight));
        kv("spp", "1");
        kv("reference_tol_px", std::to_string(mode_.refTol));
        kv("baseline_tol_px", std::to_string(mode_.baselineTol));
        kv("knot_triangles", std::to_string(mode_.knotTriangles));
        kv("raster", opt_.raster ? "on" : "off");
        std::string secs;
        for (const auto& s : chosen) secs += (secs.empty() ? "" : " ") + s;
        kv("sections", secs);
    }

    // --- speed against error -------------------------------------------------
    void sweep() {
        Csv csv(opt_.out / "sweep.csv",
                {"scene", "projection", "method", "tol_px", "width", "height", "spp", "threads",
                 "seconds", "chords_per_ray", "segments_per_pixel", "scene_triangles",
                 "scene_spheres", "triangles_drawn", "id_mismatch", "id_mismatch_near_silhouette",
                 "depth_rel_err_mean", "depth_rel_err_max", "reproj_px_mean", "reproj_px_max",
                 "residual_max_px", "hit_pixels", "fold_pixels", "unrefined_pixels", "status"});
        Csv cross(opt_.out / "crosscheck.csv",
                  {"scene", "projection", "reference_tol_px", "raster_tol_px", "width", "height",
                   "reference_seconds", "raster_seconds", "id_mismatch", "id_mismatch_near_silhouette",
                   "depth_rel_err_mean", "depth_rel_err_max", "raster_triangles", "status"});
        for (const std::string& name : scenes_) {
            auto w = world(name, mode_.width, mode_.height);
            const long tris = sceneTriangles(w->scene), spheres = sceneSpheres(w->scene);
            say("sweep: %s (%ld triangles, %ld spheres, %dx%d, Embree build %.2f s)\n", name.c_str(),
                tris, spheres, mode_.width, mode_.height, w->buildSeconds);
            for (const BenchProjection& proj : projections_) {
                w->setProjections({projectionFor(w->scene, proj)});
                auto head = [&](const char* method, double tol) {
                    csv << name << proj.name << method << tol << w->rs.width << w->rs.height
                        << w->rs.spp << threadsNow();
                };
                const TraceRun ref = traceRun(mode_, *w, mode_.refTol, true, 1, 0.0);
                head("reference", mode_.refTol);
                csv << ref.seconds << ref.stats.chordsPerRay() << ref.stats.segmentsPerPixel() << tris
                    << spheres << tris << 0.0 << 0.0 << 0.0 << 0.0;
                const Reprojection rr = reprojectionError(w->rs, ref.image);
                csv << rr.mean << rr.max << ref.stats.residualMax << ref.stats.hits
                    << ref.stats.foldPixels << ref.stats.unrefinedPixels << "ok";
                csv.end();
                say("  %-11s reference tol %g: %.3f s, %.2f chords/ray\n", proj.name.c_str(),
                    mode_.refTol, ref.seconds, ref.stats.chordsPerRay());

                for (double tol : mode_.tols) {
                    const TraceRun t = traceRun(mode_, *w, tol, true, 1, 0.3);
                    const ErrorFigures e = errorAgainst(t.image, ref.image, true);
                    const Reprojection r = reprojectionError(w->rs, t.image);
                    head("trace", tol);
                    csv << t.seconds << t.stats.chordsPerRay() << t.stats.segmentsPerPixel() << tris
                        << spheres << tris << e.idMismatch << e.nearSilhouette << e.depthMean
                        << e.depthMax << r.mean << r.max << t.stats.residualMax << t.stats.hits
                        << t.stats.foldPixels << t.stats.unrefinedPixels << "ok";
                    csv.end();
                    say("  %-11s trace  tol %-5g %.4f s  id %.5f  depth %.2e  %.2f chords/ray\n",
                        proj.name.c_str(), tol, t.seconds, e.idMismatch, e.depthMean,
                        t.stats.chordsPerRay());
                }
                if (!opt_.raster) continue;
                Image finest;
                double finestTol = kInf, finestSeconds = 0;
                long finestTris = 0;
                // A tol that fails or is refused (its tessellation past the limits) is a
                // row marked "failed"; the cross-check goes on to its next tol.
                auto failedRow = [&](double tol, bool sweepRow, const char* why) {
                    if (sweepRow) {
                        head("raster", tol);
                        for (int k = 0; k < 16; ++k) csv << kNaN();
                        csv << std::string("failed");
                        csv.end();
                    }
                    say("  %-11s raster tol %g failed: %s\n", proj.name.c_str(), tol, why);
                    return false;
                };
                auto rasterRow = [&](double tol, bool sweepRow) {
                    try {
                        const RasterRun r = rasterRun(*w, tol, true, 1, sweepRow ? 0.3 : 0.0);
                        const ErrorFigures e = errorAgainst(r.image, ref.image, false);
                        const Reprojection rp = reprojectionError(w->rs, r.image);
                        if (sweepRow) {
                            head("raster", tol);
                            csv << r.seconds << kNaN() << kNaN() << tris << spheres
                                << r.stats.triangles << e.idMismatch << e.nearSilhouette
                                << e.depthMean << e.depthMax << rp.mean << rp.max << kNaN()
                                << r.stats.hits << r.stats.foldPixels << 0L << "ok";
                            csv.end();
                            say("  %-11s raster tol %-5g %.4f s  id %.5f  depth %.2e  %ld triangles\n",
                                proj.name.c_str(), tol, r.seconds, e.idMismatch, e.depthMean,
                                r.stats.triangles);
                        }
                        if (tol < finestTol) {
                            finest = r.image, finestTol = tol, finestSeconds = r.seconds;
                            finestTris = r.stats.triangles;
                        }
                        return true;
                    } catch (const RenderError& err) {
                        return failedRow(tol, sweepRow, err.what());
                    } catch (const InputError& err) {
                        return failedRow(tol, sweepRow, err.what());
                    }
                };
                for (double tol : mode_.tols) rasterRow(tol, true);
                for (double tol : mode_.rasterRefTols)
                    if (tol < finestTol && rasterRow(tol, false)) break;
                cross << name << proj.name << mode_.refTol << finestTol << w->rs.width << w->rs.height
                      << ref.seconds << finestSeconds;
                if (finest.width > 0) {
                    const ErrorFigures e = errorAgainst(finest, ref.image, false);
                    cross << e.idMismatch << e.nearSilhouette << e.depthMean << e.depthMax
                          << finestTris << "ok";
                    say("  %-11s cross-check: reference vs raster tol %g: id %.5f depth %.2e\n",
                        proj.name.c_str(), finestTol, e.idMismatch, e.depthMean);
                } else {
                    cross << kNaN() << kNaN() << kNaN() << kNaN() << 0L << "failed";
                }
                cross.end();
            }
        }
    }

    // --- hits lost against a fine reference ----------------------------------------
    void hitloss() {
        RenderSettings set;
        set.planTiles = mode_.tilePlans;
        set.chordStreams = mode_.chordStreams;
        set.occupancy = mode_.occupancy;
        set.planBlock = mode_.planBlock;
        set.ray.tol = mode_.baselineTol;
        // The whole table first: a bad scene leaves no half-written CSV.
        const std::vector<HitLoss> rows = hitLossTable(".", set, kHitLossRefTol, opt_.quiet);
        Csv csv(opt_.out / "hitloss.csv",
                {"scene", "width", "height", "tol_px", "reference_tol_px", "hits", "reference_hits",
                 "lost_interior", "lost_silhouette", "gained_interior", "gained_silhouette",
                 "other_object_interior", "other_object_silhouette"});
        for (const HitLoss& h : rows) {
            csv << h.scene << h.width << h.height << h.tol << h.refTol << h.hits << h.refHits << h.lostInterior
                << h.lostSilhouette << h.gainedInterior << h.gainedSilhouette << h.otherInterior
                << h.otherSilhouette;
            csv.end();
        }
    }

    // --- baseline ratios ---------------------------------------------------------
    void baseline() {
        Csv csv(opt_.out / "baseline.csv",
                {"scene", "projection", "width", "height", "spp", "threads", "tol_px", "seconds",
                 "ratio_to_perspective", "seconds_visibility", "ratio_visibility",
                 "chords_per_ray", "segments_per_pixel", "straight_rays", "walked_fraction",
                 "cpu_seconds", "cpu_ratio_to_perspective", "cpu_seconds_visibility", "cpu_ratio_visibility"});
        for (const std::string& name : scenes_) {
            auto w = world(name, mode_.width, mode_.height);
            double base = 0, baseVis = 0, baseCpu = 0, baseCpuVis = 0;
            for (const BenchProjection& proj : projections_) {
                w->setProjections({projectionFor(w->scene, proj)});
                const TraceRun shaded = traceRun(mode_, *w, mode_.baselineTol, true, mode_.repeats, mode_.budget);
                const TraceRun vis = traceRun(mode_, *w, mode_.baselineTol, false, mode_.repeats, mode_.budget);
                if (proj.name == "perspective")
                    base = shaded.seconds, baseVis = vis.seconds, baseCpu = shaded.cpu, baseCpuVis = vis.cpu;
                csv << name << proj.name << w->rs.width << w->rs.height << w->rs.spp << threadsNow()
                    << mode_.baselineTol << shaded.seconds << shaded.seconds / base << vis.seconds
                    << vis.seconds / baseVis << shaded.stats.chordsPerRay()
                    << shaded.stats.segmentsPerPixel()
                    << std::string(w->rs.projections[0].model.raysAreStraight() ? "yes" : "no")
                    << double(shaded.stats.walkedRays) / double(std::max(1L, shaded.stats.subsetRays))
                    << shaded.cpu << shaded.cpu / baseCpu << vis.cpu << vis.cpu / baseCpuVis;
                csv.end();
                say("baseline: %-11s %-11s %.4f s (x%.2f), visibility %.4f s (x%.2f), %.2f chords/ray; "
                    "CPU %.4f s (x%.2f), visibility %.4f s (x%.2f)\n",
                    name.c_str(), proj.name.c_str(), shaded.seconds, shaded.seconds / base,
                    vis.seconds, vis.seconds / baseVis, shaded.stats.chordsPerRay(), shaded.cpu,
                    shaded.cpu / baseCpu, vis.cpu, vis.cpu / baseCpuVis);
            }
        }
    }

    // --- cezanne against bare Embree ---------------------------------------------
    void embree() {
        Csv csv(opt_.out / "embree.csv",
                {"scene", "width", "height", "threads", "scene_triangles", "scene_spheres",
                 "cezanne_visibility_s", "cezanne_shaded_s", "bare16_s", "bare8_s", "bare1_s",
                 "embree_scene_rtc1_s", "bare16_two_level_s", "cezanne_throughput_over_bare16",
                 "cezanne_throughput_over_best_bare16", "bare16_mrays_per_s",
                 "cezanne_mrays_per_s", "id_agreement", "native_ray16", "bare_scene_bytes",
                 "cezanne_scene_bytes", "bare16_gbuffer_s", "cezanne_throughput_over_bare16_gbuffer",
                 "gbuffer_id_agreement", "gbuffer_depth_rel_diff_max", "cezanne_visibility_cpu_s",
                 "best_bare16_cpu_s", "bare16_gbuffer_cpu_s", "cpu_cezanne_over_best_bare16",
                 "cpu_cezanne_over_bare16_gbuffer"});
        for (const std::string& name : scenes_) {
            auto w = world(name, mode_.embreeWidth, mode_.embreeHeight);
            const TraceRun vis = traceRun(mode_, *w, mode_.baselineTol, false, mode_.repeats, mode_.budget);
            const TraceRun shaded = traceRun(mode_, *w, mode_.baselineTol, true, mode_.repeats, mode_.budget);
            const BareEmbreeScene bare(w->rs);
            const auto range = w->embree->subsetDepthRange(0);
            const double z0 = std::max(range[0], w->rs.nearClip), z1 = range[1];
            BareTrace ids;
            long hitsFlat = -1, hitsTwoLevel = -1;
            auto bareBest = [&](int packet, RTCScene over = nullptr, double* cpu = nullptr) {
                return bestOf(mode_.repeats, mode_.budget, [&] {
                    BareTrace t = bare.trace(packet, z0, z1, packet == 16 && ids.ids.empty(), over);
                    if (packet == 16) (over ? hitsTwoLevel : hitsFlat) = t.hits;
                    if (!t.ids.empty()) ids = std::move(t);
                    return t.seconds;
                }, cpu);
            };
            double cpu16 = 0, cpu16two = 0;
            const double b16 = bareBest(16, nullptr, &cpu16), b8 = bareBest(8), b1 = bareBest(1);
            // The same packets over cezanne's own two-level scene: the layout the
            // renderer traces, so the faster of the two is the limit to compare with.
            const double b16two = bareBest(16, w->embree->subsetScene(0), &cpu16two);
            if (hitsTwoLevel != hitsFlat)
                throw RenderError("bench: the flat and two-level bare loops disagree on " + name);
            const double bestBare = std::min(b16, b16two);
            const double thru = bestOf(mode_.repeats, mode_.budget, [&] {
                return traceThroughEmbreeScene(w->rs, *w->embree, z0, z1).seconds;
            });
            // Do the bare loop and cezanne see the same thing?
            long same = 0;
            const Image& img = vis.image;
            for (size_t k = 0; k < img.pixels.size(); ++k) {
                const Pixel& p = img.pixels[k];
                const int64_t id = p.objectId < 0 ? -1
                                                  : int64_t(p.objectId) * (int64_t(1) << 32) +
                                                        int64_t(p.instanceId);
                same += id == ids.ids[k];
            }
            const double agree = double(same) / double(img.pixels.size());
            // The bare loop that writes cezanne's G-buffer, and how close its pixels are.
            Image gbuf;
            double cpuG = 0;
            const double bG = bestOf(mode_.repeats, mode_.budget, [&] {
                return traceBareGBuffer(w->rs, *w->embree, z0, z1, gbuf).seconds;
            }, &cpuG);
            const double cpuBare = std::min(cpu16, cpu16two);
            long sameG = 0;
            double depthDiff = 0.0;
            for (size_t k = 0; k < img.pixels.size(); ++k) {
                const Pixel &p = img.pixels[k], &q = gbuf.pixels[k];
                const bool match = p.objectId == q.objectId && p.instanceId == q.instanceId;
                sameG += match;
                if (match && p.objectId >= 0)
                    depthDiff = std::max(depthDiff, double(std::abs(p.z - q.z)) / std::max(1e-30, double(std::abs(q.z))));
            }
            const double agreeG = double(sameG) / double(img.pixels.size());
            const double mrays = double(img.pixels.size()) / 1e6;
            csv << name << w->rs.width << w->rs.height << threadsNow() << sceneTriangles(w->scene)
                << sceneSpheres(w->scene) << vis.seconds << shaded.seconds << b16 << b8 << b1 << thru
                << b16two << b16 / vis.seconds << bestBare / vis.seconds << mrays / b16 << mrays / vis.seconds
                << agree
                << std::string(bare.nativePacket16() ? "yes" : "no") << bare.memoryBytes()
                << w->embree->memoryBytes() << bG << bG / vis.seconds << agreeG << depthDiff << vis.cpu
                << cpuBare << cpuG << cpuBare / vis.cpu << cpuG / vis.cpu;
            csv.end();
            say("embree: %-11s bare16 writing the G-buffer %.4f s (cezanne at %.2fx of it), ids agree %.5f, "
                "depth within %.1e\n",
                name.c_str(), bG, bG / vis.seconds, agreeG, depthDiff);
            say("embree: %-11s CPU: cezanne visibility %.4f s, bare16 %.4f s (cezanne at %.2fx), "
                "bare16 writing the G-buffer %.4f s (cezanne at %.2fx)\n",
                name.c_str(), vis.cpu, cpuBare, cpuBare / vis.cpu, cpuG, cpuG / vis.cpu);
            say("embree: %-11s cezanne visibility %.4f s, bare16 %.4f s (cezanne at %.2fx of bare), "
                "over the two-level scene %.4f s, bare8 %.4f, bare1 %.4f, through EmbreeScene %.4f s, "
                "ids agree %.5f\n",
                name.c_str(), vis.seconds, b16, b16 / vis.seconds, b16two, b8, b1, thru, agree);
        }
    }

    // --- scaling -----------------------------------------------------------------
    void pixels() {
        Csv csv(opt_.out / "scaling_pixels.csv",
                {"scene", "projection", "method", "width", "height", "megapixels", "threads",
                 "tol_px", "seconds", "seconds_per_megapixel"});
        const std::string name = "still-life";
        for (double mp : mode_.megapixels) {
            const int W = int(std::lround(std::sqrt(mp * 1e6 * 4.0 / 3.0)));
            const int H = int(std::lround(W * 0.75));
            auto w = world(name, W, H);
            const double actual = double(W) * H / 1e6;
            auto row = [&](const std::string& proj, const std::string& method, double s) {
                csv << name << proj << method << W << H << actual << threadsNow()
                    << mode_.baselineTol << s << s / actual;
                csv.end();
                say("pixels: %dx%d %-11s %-6s %.3f s (%.3f s/MP)\n", W, H, proj.c_str(),
                    method.c_str(), s, s / actual);
            };
            row("perspective", "trace", traceRun(mode_, *w, mode_.baselineTol, true, 1, 0.0).seconds);
            {
                const BareEmbreeScene bare(w->rs);
                const auto range = w->embree->subsetDepthRange(0);
                row("perspective", "bare16",
                    bare.trace(16, std::max(range[0], w->rs.nearClip), range[1], false).seconds);
            }
            if (opt_.raster)
                row("perspective", "raster", rasterRun(*w, mode_.baselineTol, true, 1, 0.0).seconds);
            for (const BenchProjection& p : benchProjections())
                if (p.name == "inverse") {
                    w->setProjections({projectionFor(w->scene, p)});
                    row("inverse", "trace", traceRun(mode_, *w, mode_.baselineTol, true, 1, 0.0).seconds);
                    if (opt_.raster)
                        row("inverse", "raster", rasterRun(*w, mode_.baselineTol, true, 1, 0.0).seconds);
                }
        }
    }

    void triangles() {
        Csv csv(opt_.out / "scaling_triangles.csv",
                {"scene", "triangles", "width", "height", "threads", "generate_s", "embree_build_s",
                 "embree_bytes", "rss_scene_bytes", "peak_rss_bytes", "trace_perspective_s",
                 "trace_inverse_s", "raster_perspective_s", "raster_triangles",
                 "peak_rss_after_raster_bytes"});
        BenchProjection inverse;
        for (const BenchProjection& p : benchProjections())
            if (p.name == "inverse") inverse = p;
        for (long n : mode_.triangleCounts) {
            const size_t rss0 = currentRssBytes();
            const auto t0 = std::chrono::steady_clock::now();
            Scene s = makeBenchScene("knot", mode_.width, mode_.height, n);
            const double gen = secondsSince(t0);
            auto w = BenchWorld::make(std::move(s));
            const size_t rss1 = currentRssBytes(), peak = peakRssBytes();
            const long tris = sceneTriangles(w->scene);
            const double tp = traceRun(mode_, *w, mode_.baselineTol, true, 2, 0.0).seconds;
            double rp = kNaN();
            long rtris = 0;
            if (opt_.raster) {
                const RasterRun r = rasterRun(*w, mode_.baselineTol, true, 1, 0.0);
                rp = r.seconds, rtris = r.stats.triangles;
            }
            const size_t peak2 = peakRssBytes();
            w->setProjections({projectionFor(w->scene, inverse)});
            const double ti = traceRun(mode_, *w, mode_.baselineTol, true, 1, 0.0).seconds;
            csv << std::string("knot") << tris << mode_.width << mode_.height << threadsNow() << gen
                << w->buildSeconds << w->embree->memoryBytes()
                << long(rss1 > rss0 ? rss1 - rss0 : 0) << peak << tp << ti << rp << rtris << peak2;
            csv.end();
            say("triangles: %8ld  build %.3f s, Embree %.1f MB, +RSS %.1f MB, trace %.4f s, "
                "inverse %.4f s, raster %.4f s\n",
                tris, w->buildSeconds, w->embree->memoryBytes() / 1e6,
                (rss1 > rss0 ? rss1 - rss0 : 0) / 1e6, tp, ti, rp);
        }
    }

    void subsets() {
        Csv csv(opt_.out / "scaling_subsets.csv",
                {"scene", "projection", "subsets", "width", "height", "threads", "tol_px", "seconds",
                 "ratio_to_one_subset", "subset_rays_per_pixel", "segments_per_pixel"});
        for (const std::string& name : mode_.subsetScenes) {
            if (std::find(scenes_.begin(), scenes_.end(), name) == scenes_.end()) continue;
            auto one = world(name, mode_.width, mode_.height);
            Scene s4 = makeBenchScene(name, mode_.width, mode_.height, mode_.knotTriangles);
            for (size_t k = 0; k < s4.objects.size(); ++k) s4.objects[k].projection = int(k % 4);
            s4.projections.resize(4);
            for (int k = 0; k < 4; ++k) {
                s4.projections[size_t(k)] = ProjectionDesc{};
                s4.projections[size_t(k)].name = std::string("subset").append(std::to_string(k));
            }
            auto four = BenchWorld::make(std::move(s4));
            for (const BenchProjection& proj : benchProjections()) {
                if (proj.name != "perspective" && proj.name != "inverse") continue;
                ProjectionDesc d = projectionFor(one->scene, proj);
                d.fit = false;  // same projection on every subset: no placement
                one->setProjections({d});
                std::vector<ProjectionDesc> ds(4, d);
                for (int k = 0; k < 4; ++k) ds[size_t(k)].name = proj.name + std::to_string(k);
                four->setProjections(ds);
                const TraceRun a = traceRun(mode_, *one, mode_.baselineTol, true, mode_.repeats, mode_.budget);
                const TraceRun b = traceRun(mode_, *four, mode_.baselineTol, true, mode_.repeats, mode_.budget);
                for (const auto* r : {&a, &b}) {
                    const int n = r == &a ? 1 : 4;
                    csv << name << proj.name << n << mode_.width << mode_.height << threadsNow()
                        << mode_.baselineTol << r->seconds << r->seconds / a.seconds
                        << double(r->stats.subsetRays) / double(std::max(1L, r->stats.pixels))
                        << r->stats.segmentsPerPixel();
                    csv.end();
                }
                say("subsets: %-11s %-11s 1 subset %.4f s, 4 subsets %.4f s (x%.2f)\n", name.c_str(),
                    proj.name.c_str(), a.seconds, b.seconds, b.seconds / a.seconds);
            }
        }
    }

    static double kNaN() { return std::nan(""); }

    const BenchOptions& opt_;
    Mode mode_;
    std::vector<std::string> scenes_;
    std::vector<BenchProjection> projections_;  // the sweep's and the baseline's, perspective first
};

}  // namespace

int runBench(const BenchOptions& options) {
    Bench(options).run();
    return 0;
}

}  // namespace cz
