// The MPI session, its collectives and the dynamic job scheduler (Open MPI's C API);
// without CZ_HAVE_MPI only the refusal to start.
#include "cezanne/distrib/mpi.h"

#include "cezanne/common/error.h"

#ifdef CZ_HAVE_MPI
#define OMPI_SKIP_MPICXX 1
#include <mpi.h>

#include <atomic>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>
#include <utility>
#endif

namespace cz {

#ifndef CZ_HAVE_MPI

bool mpiAvailable() { return false; }

MpiSession::MpiSession() {
    throw InputError("--mpi: this build of cezanne has no MPI (Open MPI was not found when it was "
                     "configured: install libopenmpi-dev and openmpi-bin, then reconfigure)");
}
MpiSession::~MpiSession() = default;
int MpiSession::broadcast(int value) const { return value; }
void MpiSession::broadcast(std::vector<double>&) const {}
int MpiSession::maxOverRanks(int value) const { return value; }
void MpiSession::sumOverRanks(std::vector<double>&) const {}
void MpiSession::maxOverRanks(std::vector<double>&) const {}
void MpiSession::abort(int code, const std::string&) const { std::exit(code); }
void MpiSession::exitQuietly(int code) { std::exit(code); }
JobsReport distributeJobs(const MpiSession&, int, const JobRunner&, const JobCollector&) { return {}; }

#else

namespace {

constexpr int kTagJob = 1;     // rank 0 -> rank: one int, the job, or -1: no more
constexpr int kTagResult = 2;  // rank -> rank 0: {job, size} then the bytes

// CZ_MPI_TEST_KILL=R:K: the K-th result sent by rank R is its last (the fault tests).
int killAfter(int rank) {
    const char* v = std::getenv("CZ_MPI_TEST_KILL");
    int r = -1, k = -1;
    if (!v || std::sscanf(v, "%d:%d", &r, &k) != 2 || r != rank || r == 0) return -1;
    return k;
}

std::string describe(std::exception_ptr e, int* code) {
    try {
        std::rethrow_exception(e);
    } catch (const InputError& x) {
        *code = 2;
        return x.what();
    } catch (const std::bad_alloc&) {
        *code = 1;
        return "out of memory";
    } catch (const std::exception& x) {
        *code = 1;
        return x.what();
    } catch (...) {
        *code = 1;
        return "unknown error";
    }
}

int messageSize(size_t bytes) {
    if (bytes > size_t(INT_MAX)) throw RenderError("a job's result is over 2 GB, more than one MPI message");
    return int(bytes);
}

}  // namespace

bool mpiAvailable() { return true; }

MpiSession::MpiSession() {
    int provided = 0;
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
    if (!finalized_) MPI_Finalize();
}

int MpiSession::broadcast(int value) const {
    MPI_Bcast(&value, 1, MPI_INT, 0, MPI_COMM_WORLD);
    return value;
}

void MpiSession::broadcast(std::vector<double>& values) const {
    int n = broadcast(int(values.size()));
    values.resize(size_t(n));
    MPI_Bcast(values.data(), n, MPI_DOUBLE, 0, MPI_COMM_WORLD);
}

int MpiSession::maxOverRanks(int value) const {
    MPI_Allreduce(MPI_IN_PLACE, &value, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    return value;
}

void MpiSession::sumOverRanks(std::vector<double>& values) const {
    MPI_Allreduce(MPI_IN_PLACE, values.data(), int(values.size()), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
}

void MpiSession::maxOverRanks(std::vector<double>& values) const {
    MPI_Allreduce(MPI_IN_PLACE, values.data(), int(values.size()), MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
}

void MpiSession::abort(int code, const std::string& what) const {
    std::fprintf(stderr, "cezanne: %s: rank %d: %s\n", code == 2 ? "error" : "render failed", rank_,
                 what.c_str());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);  // not reached
}

void MpiSession::exitQuietly(int code) {
    MPI_Finalize();
    finalized_ = true;
    std::exit(code);
}

JobsReport distributeJobs(const MpiSession& session, int count, const JobRunner& run,
                          const JobCollector& collect) {
    JobsReport report;
    const int R = session.size();
    if (!session.root()) {  // take jobs until rank 0 says there are none
        const int lastResult = killAfter(session.rank());
        int sent = 0;
        for (;;) {
            int job = -1;
            MPI_Recv(&job, 1, MPI_INT, 0, kTagJob, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            if (job < 0) break;
            std::vector<std::byte> bytes;
            try {
                bytes = run(job);
            } catch (...) {
                int code = 1;
                const std::string what = describe(std::current_exception(), &code);
                session.abort(code, what);
            }
            const int header[2] = {job, messageSize(bytes.size())};
            MPI_Send(header, 2, MPI_INT, 0, kTagResult, MPI_COMM_WORLD);
            MPI_Send(bytes.data(), header[1], MPI_BYTE, 0, kTagResult, MPI_COMM_WORLD);
            if (++sent == lastResult) std::raise(SIGKILL);
        }
        return report;
    }

    report.jobsPerRank.assign(size_t(R), 0);
    report.rankOfJob.assign(size_t(std::max(count, 0)), -1);
    std::atomic<int> next{0};
    auto take = [&] {
        const int j = next.fetch_add(1);
        return j < count ? j : -1;
    };
    std::vector<char> doneSent(size_t(R), 0);
    auto feed = [&](int rank) {  // the rank's next job, or no more (once)
        if (doneSent[size_t(rank)]) return;
        int job = take();
        if (job < 0) doneSent[size_t(rank)] = 1;
        MPI_Send(&job, 1, MPI_INT, rank, kTagJob, MPI_COMM_WORLD);
    };
    for (int r = 1; r < R; ++r) feed(r), feed(r);  // one to run, one queued

    // Rank 0's own share, on a second thread: MPI stays on this one.
    std::mutex mutex;
    std::condition_variable ready;
    std::deque<std::pair<int, std::vector<std::byte>>> localDone;
    std::exception_ptr localError;
    std::thread local([&] {
        try {
            for (int job; (job = take()) >= 0;) {
                std::vector<std::byte> bytes = run(job);
                std::lock_guard lock(mutex);
                localDone.emplace_back(job, std::move(bytes));
                ready.notify_one();
            }
        } catch (...) {
            std::lock_guard lock(mutex);
            localError = std::current_exception();
            ready.notify_one();
        }
    });

    using Clock = std::chrono::steady_clock;
    auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
    int collected = 0;
    bool idle = false;
    std::vector<std::byte> buffer;
    try {
        while (collected < count) {
            std::deque<std::pair<int, std::vector<std::byte>>> mine;
            {
                std::unique_lock lock(mutex);
                // Nothing came last time: wait a little, woken at once by our own
                // results; a rank's result can wait that long, as its next job is
                // queued at it already.
                if (idle)
                    ready.wait_for(lock, std::chrono::microseconds(500),
                                   [&] { return !localDone.empty() || localError; });
                if (localError) std::rethrow_exception(localError);
                mine.swap(localDone);
            }
            idle = mine.empty();
            for (auto& [job, bytes] : mine) {
                const auto t = Clock::now();
                collect(job, bytes);
                report.collectSeconds += since(t);
                ++report.jobsPerRank[0], ++collected;
                report.rankOfJob[size_t(job)] = 0;
            }
            int flag = 0;
            MPI_Status status;
            MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, &status);
            if (!flag) continue;
            idle = false;
            const auto t = Clock::now();
            const int from = status.MPI_SOURCE;
            int header[2];
            MPI_Recv(header, 2, MPI_INT, from, kTagResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            buffer.resize(size_t(header[1]));
            MPI_Recv(buffer.data(), header[1], MPI_BYTE, from, kTagResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            feed(from);  // before collecting: the rank has its next job sooner
            collect(header[0], buffer);
            report.collectSeconds += since(t);
            ++report.jobsPerRank[size_t(from)], ++collected;
            report.rankOfJob[size_t(header[0])] = from;
        }
    } catch (...) {
        int code = 1;
        const std::string what = describe(std::current_exception(), &code);
        session.abort(code, what);
    }
    local.join();
    for (int r = 1; r < R; ++r) feed(r);  // ranks whose last result came before the jobs ran out
    return report;
}

#endif

}  // namespace cz
