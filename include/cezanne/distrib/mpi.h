// Work over the ranks of an MPI job (Open MPI's mpirun): the session, a few
// collectives, and a dynamic "N jobs over the ranks" scheduler that any command
// can use (docs/mpi.md). Compiles without MPI: then MpiSession refuses to start.
#pragma once

#include "cezanne/image/pixel.h"

#include <cstddef>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace cz {

// Whether this build has MPI (CMake found it when it was configured).
bool mpiAvailable();

// MPI_Init on construction (threads: only the calling thread calls MPI), MPI_Finalize
// on destruction. One per process. Without MPI, the constructor throws InputError
// (exit 2) saying that this build has no MPI.
class MpiSession {
public:
    MpiSession();
    ~MpiSession();
    MpiSession(const MpiSession&) = delete;
    MpiSession& operator=(const MpiSession&) = delete;

    int rank() const { return rank_; }
    int size() const { return size_; }
    bool root() const { return rank_ == 0; }

    // Collectives: every rank calls them, in the same order.
    int broadcast(int value) const;                  // rank 0's value
    void broadcast(std::vector<double>& values) const;  // rank 0's values (resized)
    int maxOverRanks(int value) const;
    void sumOverRanks(std::vector<double>& values) const;  // element by element, in place
    void maxOverRanks(std::vector<double>& values) const;

    // Prints "cezanne: error: rank R: what" (code 2) or "cezanne: render failed:
    // rank R: what" (other codes) and ends the whole job with `code`.
    [[noreturn]] void abort(int code, const std::string& what) const;
    // Ends this rank quietly with `code` after MPI_Finalize; every rank must call
    // it or reach the session's end (for a failure already reported by rank 0).
    [[noreturn]] void exitQuietly(int code);

private:
    int rank_ = 0, size_ = 1;
    bool finalized_ = false;
};

// What distributeJobs did, as rank 0 saw it (empty on the other ranks).
struct JobsReport {
    std::vector<int> jobsPerRank;  // how many jobs each rank ran
    std::vector<int> rankOfJob;    // the rank that ran each job
    double collectSeconds = 0.0;   // rank 0's time receiving results and in `collect`
};

// Runs jobs 0 .. count-1 once each, over every rank of `session`. Rank 0 hands
// the next job to whichever rank has finished one (three handed ahead to each
// rank, so none waits for rank 0 to answer), and runs jobs itself, so ranks that
// finish first take more. On every rank the jobs run one after another on a
// thread of their own while the calling thread does the MPI: `run(job)` runs on
// the rank given the job, must not call MPI, and returns bytes for rank 0;
// `collect(job, bytes)` is called on rank 0, on its calling thread, once per job,
// in the order results arrive (not job order). Every rank calls distributeJobs
// with the same count. A job that throws ends the whole job (MpiSession::abort)
// with a message naming its rank.
// For `cezanne sweep --mpi`: one job per cell (a whole render), `collect`
// writing or keeping the cell on rank 0.
//
// Test hook: CZ_MPI_TEST_KILL=R:K makes rank R (R > 0) kill itself with SIGKILL
// after sending its K-th result (the fault tests).
using JobRunner = std::function<std::vector<std::byte>(int job)>;
using JobCollector = std::function<void(int job, std::span<const std::byte> bytes)>;
JobsReport distributeJobs(const MpiSession& session, int count, const JobRunner& run,
                          const JobCollector& collect);

// A whole render as bytes (width, height, pixels, Cryptomatte ranks) and back: what
// a job of whole renders (sweep --mpi) sends to rank 0. unpackImage throws
// RenderError on bytes that are not a packed image.
std::vector<std::byte> packImage(const Image& image);
Image unpackImage(std::span<const std::byte> bytes);

}  // namespace cz
