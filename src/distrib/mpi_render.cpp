// Loading on every rank with rank 0's fitting broadcast, the tile jobs of a frame
// over the ranks, and the gather into rank 0's image.
#include "cezanne/distrib/mpi_render.h"

#include "cezanne/common/error.h"
#include "cezanne/common/progress.h"

#include <tbb/global_control.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <memory>
#include <mutex>

namespace cz {
namespace {

constexpr size_t kPlacementDoubles = 10;  // ci, cd, R (column-major), k, degenerate

void packPlacement(const Similarity& s, std::vector<double>& out) {
    out.insert(out.end(), {s.ci.x, s.ci.y, s.cd.x, s.cd.y, s.R[0][0], s.R[0][1], s.R[1][0], s.R[1][1], s.k,
                           s.degenerate ? 1.0 : 0.0});
}

Similarity unpackPlacement(const double* v) {
    Similarity s;
    s.ci = Vec2(v[0], v[1]);
    s.cd = Vec2(v[2], v[3]);
    s.R[0][0] = v[4], s.R[0][1] = v[5], s.R[1][0] = v[6], s.R[1][1] = v[7];
    s.k = v[8];
    s.degenerate = v[9] != 0.0;
    return s;
}

// RenderStats as sums and maxima, to add up over jobs and ranks.
struct StatSums {
    std::vector<double> sums = std::vector<double>(13, 0.0);
    std::vector<double> maxima = std::vector<double>(2, 0.0);

    void add(const RenderStats& s) {
        const double v[13] = {double(s.subsetRays), double(s.tracedRays), double(s.culledRays),
                              double(s.walkedRays), double(s.chords), double(s.segments),
                              double(s.hits), double(s.foldPixels), double(s.unrefinedPixels),
                              double(s.noInversePixels), s.residualMean * double(s.hits),
                              double(s.pixels), double(s.samples)};
        for (size_t k = 0; k < 13; ++k) sums[k] += v[k];
        maxima[0] = std::max(maxima[0], double(s.maxChords));
        maxima[1] = std::max(maxima[1], s.residualMax);
    }
    RenderStats stats() const {
        RenderStats s;
        s.subsetRays = long(sums[0]), s.tracedRays = long(sums[1]), s.culledRays = long(sums[2]);
        s.walkedRays = long(sums[3]), s.chords = long(sums[4]), s.segments = long(sums[5]);
        s.hits = long(sums[6]), s.foldPixels = long(sums[7]), s.unrefinedPixels = long(sums[8]);
        s.noInversePixels = long(sums[9]);
        s.residualMean = s.hits ? sums[10] / double(s.hits) : 0.0;
        s.pixels = long(sums[11]), s.samples = long(sums[12]);
        s.maxChords = int(maxima[0]), s.residualMax = maxima[1];
        return s;
    }
};

double processCpuSeconds() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

}  // namespace

std::unique_ptr<LoadedScene> mpiLoadAndResolve(MpiSession& session, const std::filesystem::path& file,
                                               const SceneOverrides& overrides) {
    std::unique_ptr<LoadedScene> loaded;
    std::exception_ptr error;
    std::string what;
    int code = 0;
    try {
        loaded = loadAndResolve(file, overrides, /*fit=*/session.root());
    } catch (const InputError& e) {
        error = std::current_exception(), what = e.what(), code = 2;
    } catch (const std::exception& e) {
        error = std::current_exception(), what = e.what(), code = 1;
    }
    // Every rank reads the same scene: rank 0's error is the one to print.
    if (const int rootCode = session.broadcast(code)) {
        if (session.root()) std::rethrow_exception(error);
        session.exitQuietly(rootCode);
    }
    if (const int worst = session.maxOverRanks(code)) {
        if (code)
            std::fprintf(stderr, "cezanne: %s: rank %d: %s\n", code == 2 ? "error" : "render failed",
                         session.rank(), what.c_str());
        session.exitQuietly(worst);
    }

    ResolvedScene& rs = loaded->resolved;
    std::vector<double> placements;
    if (session.root())
        for (const ResolvedProjection& rp : rs.projections) packPlacement(rp.placement, placements);
    session.broadcast(placements);
    if (placements.size() != rs.projections.size() * kPlacementDoubles)  // not the same scene
        session.abort(1, "rank 0 resolved " + std::to_string(placements.size() / kPlacementDoubles) +
                             " projections, this rank " + std::to_string(rs.projections.size()));
    for (size_t p = 0; p < rs.projections.size(); ++p)
        rs.projections[p].placement = unpackPlacement(placements.data() + p * kPlacementDoubles);
    return loaded;
}

Image mpiRenderImage(const MpiSession& session, const ResolvedScene& rs, const EmbreeScene& scene,
                     const RenderSettings& settings, RenderStats* stats, MpiRenderReport* report) {
    const auto start = std::chrono::steady_clock::now();
    const double cpuStart = processCpuSeconds();
    const TileGrid grid = tileGrid(rs, settings);
    const int tiles = grid.count();
    const int threads =
        int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
    int perJob = std::max(1, std::min(4 * threads, tiles / (8 * session.size())));
    if (const char* v = std::getenv("CZ_MPI_TILES_PER_JOB")) perJob = std::max(1, std::atoi(v));
    const int jobs = (tiles + perJob - 1) / perJob;
    auto jobTiles = [&](int job) {
        std::vector<int> list;
        for (int t = job * perJob; t < std::min(tiles, (job + 1) * perJob); ++t) list.push_back(t);
        return list;
    };

    RenderSettings jobSettings = settings;
    jobSettings.quiet = true;
    StatSums mine;  // this rank's jobs (one thread runs them: distributeJobs)
    // A job's bytes: its pixels, then (where the render ranks Cryptomatte names)
    // their kCryptoRanks ranks each, both packed tile after tile.
    const bool ranks = settings.cryptomatte && rs.spp > 1;
    auto jobBytes = [&](size_t n) { return n * (sizeof(Pixel) + (ranks ? kCryptoRanks * sizeof(CryptoRank) : 0)); };
    auto run = [&](int job) {
        const std::vector<int> list = jobTiles(job);
        size_t n = 0;
        for (int t : list) n += grid.pixels(t);
        std::vector<std::byte> bytes(jobBytes(n));
        Pixel* px = reinterpret_cast<Pixel*>(bytes.data());
        std::uninitialized_fill_n(px, n, Pixel{});
        CryptoRank* cr = ranks ? reinterpret_cast<CryptoRank*>(px + n) : nullptr;
        if (ranks) std::uninitialized_fill_n(cr, n * kCryptoRanks, CryptoRank{});
        RenderStats st;
        renderTiles(rs, scene, jobSettings, list, px, cr, TileLayout::Packed, &st);
        mine.add(st);
        return bytes;
    };

    Image image;
    if (session.root()) {
        image = Image(rs.width, rs.height);
        if (ranks) assignFrame(image.crypto, size_t(rs.width) * size_t(rs.height) * kCryptoRanks);
    }
    Progress progress("render", tiles, settings.quiet || !session.root());
    auto collect = [&](int job, std::span<const std::byte> bytes) {
        const std::vector<int> list = jobTiles(job);
        size_t n = 0;
        for (int t : list) n += grid.pixels(t);
        if (bytes.size() != jobBytes(n))
            throw RenderError("job " + std::to_string(job) + " came back with " + std::to_string(bytes.size()) +
                              " bytes, not the " + std::to_string(jobBytes(n)) + " of its pixels");
        const Pixel* px = reinterpret_cast<const Pixel*>(bytes.data());
        const CryptoRank* cr = reinterpret_cast<const CryptoRank*>(px + n);
        for (int t : list) {
            const int w = grid.tileWidth(t), h = grid.tileHeight(t);
            for (int y = 0; y < h; ++y, px += w) {
                const size_t at = size_t(grid.y0(t) + y) * size_t(rs.width) + size_t(grid.x0(t));
                std::memcpy(&image.pixels[at], px, size_t(w) * sizeof(Pixel));
                if (!ranks) continue;
                std::memcpy(&image.crypto[at * kCryptoRanks], cr, size_t(w) * kCryptoRanks * sizeof(CryptoRank));
                cr += size_t(w) * kCryptoRanks;
            }
            progress.advance();
        }
    };
    const JobsReport done = distributeJobs(session, jobs, run, collect);
    progress.finish();

    std::vector<double> cpu(size_t(session.size()), 0.0);
    cpu[size_t(session.rank())] = processCpuSeconds() - cpuStart;
    session.sumOverRanks(cpu);
    session.sumOverRanks(mine.sums);
    session.maxOverRanks(mine.maxima);
    if (stats) {
        *stats = mine.stats();
        stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    if (report) {
        report->tilesPerJob = perJob;
        report->gatherSeconds = done.collectSeconds;
        report->tilesPerRank.assign(done.jobsPerRank.size(), 0);
        for (size_t job = 0; job < done.rankOfJob.size(); ++job)
            report->tilesPerRank[size_t(done.rankOfJob[job])] += long(jobTiles(int(job)).size());
        report->cpuSecondsPerRank = cpu;
        report->gathered = std::chrono::steady_clock::now();
    }
    return image;
}

void printMpiReport(const MpiSession& session, const MpiRenderReport& report, bool quiet) {
    if (quiet || !session.root()) return;
    const double after =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - report.gathered).count();
    std::printf("  mpi: %d ranks, jobs of %d tiles, tiles per rank", session.size(), report.tilesPerJob);
    for (long n : report.tilesPerRank) std::printf(" %ld", n);
    std::printf("; rank 0 gathering %.4f s, writing %.4f s\n", report.gatherSeconds, after);
    std::printf("  mpi: render CPU seconds per rank");
    for (double s : report.cpuSecondsPerRank) std::printf(" %.3f", s);
    std::printf("\n");
}

}  // namespace cz
