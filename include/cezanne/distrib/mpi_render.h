// `cezanne render --mpi`: one frame's tiles split over the ranks of an MPI job and
// gathered on rank 0 into the image a single process renders, bit for bit.
#pragma once

#include "cezanne/cli/scene_setup.h"
#include "cezanne/distrib/mpi.h"
#include "cezanne/image/pixel.h"
#include "cezanne/trace/render.h"

#include <chrono>
#include <filesystem>
#include <memory>

namespace cz {

// loadAndResolve on every rank (each builds its own Embree scenes); the fitting
// runs on rank 0 alone and its placements are broadcast, so every rank traces
// with rank 0's bits. A failure on rank 0 is thrown there (the other ranks end
// quietly with its exit code); one on another rank alone is printed naming the
// rank, and every rank ends with its code.
std::unique_ptr<LoadedScene> mpiLoadAndResolve(MpiSession& session, const std::filesystem::path& file,
                                               const SceneOverrides& overrides);

struct MpiRenderReport {
    int tilesPerJob = 0;
    std::vector<long> tilesPerRank;  // rank 0 only
    double gatherSeconds = 0.0;      // rank 0 receiving tiles and copying them into the image
    std::vector<double> cpuSecondsPerRank;  // each rank's process CPU time in the render
    std::chrono::steady_clock::time_point gathered;  // when the image was whole on rank 0
};

// The render of renderImage, its tiles handed out to the ranks in jobs of a few
// consecutive tiles (distributeJobs), gathered on rank 0. Returns the image on
// rank 0 and an empty one elsewhere; `stats` is the whole frame's, on rank 0.
// CZ_MPI_TILES_PER_JOB sets the job size (default: four per thread, fewer when
// there are under 8 jobs per rank).
Image mpiRenderImage(const MpiSession& session, const ResolvedScene& rs, const EmbreeScene& scene,
                     const RenderSettings& settings, RenderStats* stats, MpiRenderReport* report);

// On rank 0 unless quiet: the ranks, each one's tiles, the gather and what came
// after it (writing the outputs, and painting with --paint).
void printMpiReport(const MpiSession& session, const MpiRenderReport& report, bool quiet);

}  // namespace cz
