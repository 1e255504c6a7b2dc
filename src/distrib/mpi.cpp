// The MPI session, its collectives and the dynamic job scheduler (Open MPI's C API);
// without CZ_HAVE_MPI only the refusal to start.
#include "cezanne/distrib/mpi.h"

#include "cezanne/common/error.h"
#include <algorithm>
#include <cstring>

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

namespace {

// A barrier that sleeps while it waits: MPI's own spin, and a rank that has
// finished would take a core from rank 0 while it writes the outputs.
void sleepingBarrier() {
    MPI_Request request;
    MPI_Ibarrier(MPI_COMM_WORLD, &request);
    for (int done = 0;;) {
        MPI_Test(&request, &done, MPI_STATUS_IGNORE);
        if (done) return;
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
}

}  // namespace

MpiSession::~MpiSession() {
    if (finalized_) return;
    sleepingBarrier();
    MPI_Finalize();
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
    sleepingBarrier();
    MPI_Finalize();
    finalized_ = true;
    std::exit(code);
}

namespace {

using Clock = std::chrono::steady_clock;
using Result = std::pair<int, std::vector<std::byte>>;

// A rank's jobs run on a thread of their own, so that they never wait for MPI,
// which stays on the calling thread: it feeds `next` and takes the results.
class JobThread {
public:
    // `next` blocks until there is a job, or returns -1 when there are no more.
    JobThread(const JobRunner& run, std::function<int()> next)
        : thread_([this, &run, next = std::move(next)] {
              try {
                  for (int job; (job = next()) >= 0;) {
                      std::vector<std::byte> bytes = run(job);
                      std::lock_guard lock(mutex_);
                      results_.emplace_back(job, std::move(bytes));
                      ready_.notify_one();
                  }
              } catch (...) {
                  std::lock_guard lock(mutex_);
                  error_ = std::current_exception();
              }
              std::lock_guard lock(mutex_);
              finished_ = true;
              ready_.notify_one();
          }) {}
    ~JobThread() {
        if (thread_.joinable()) thread_.join();
    }

    // The results so far; waits up to `wait` for one when there are none.
    // Rethrows a job's exception.
    std::deque<Result> take(std::chrono::microseconds wait) {
        std::unique_lock lock(mutex_);
        if (wait.count() > 0 && results_.empty() && !finished_)
            ready_.wait_for(lock, wait, [&] { return !results_.empty() || finished_; });
        if (error_) std::rethrow_exception(error_);
        std::deque<Result> out;
        out.swap(results_);
        return out;
    }
    bool finished() {
        std::lock_guard lock(mutex_);
        return finished_ && results_.empty();
    }

private:
    std::mutex mutex_;
    std::condition_variable ready_;
    std::deque<Result> results_;
    std::exception_ptr error_;
    bool finished_ = false;
    std::thread thread_;  // last: starts when the rest is made
};

// How long the MPI thread sleeps when nothing came: a result can wait that long,
// as the rank's next jobs are queued at it already.
constexpr std::chrono::microseconds kIdleWait(500);
// Jobs handed to a rank and not yet back: one running, the rest queued, so a
// rank does not wait when rank 0 is slow to answer (on a busy machine, whole
// scheduler slices).
constexpr int kJobsAhead = 3;

[[noreturn]] void abortWith(const MpiSession& session, std::exception_ptr e) {
    int code = 1;
    const std::string what = describe(e, &code);
    session.abort(code, what);
}

// A rank other than 0: jobs come from rank 0, results go back, until it says
// there are no more.
void workerJobs(const MpiSession& session, const JobRunner& run) {
    const int lastResult = killAfter(session.rank());
    std::mutex queue;  // jobs and noMore
    std::deque<int> jobs;
    bool noMore = false;
    std::condition_variable jobReady;
    // Declared before the try: a failure aborts with the job thread still running
    // (joining it would wait for jobs that never come).
    JobThread worker(run, [&]() -> int {
        std::unique_lock lock(queue);
        jobReady.wait(lock, [&] { return !jobs.empty() || noMore; });
        if (jobs.empty()) return -1;
        const int job = jobs.front();
        jobs.pop_front();
        return job;
    });

    struct Sending {
        Result result;
        int header[2];
        MPI_Request requests[2];
    };
    std::deque<Sending> sending;
    int sent = 0;
    try {
        bool idle = false;
        for (;;) {
            idle = true;
            int flag = 0;
            MPI_Iprobe(0, kTagJob, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
            while (flag) {
                int job = -1;
                MPI_Recv(&job, 1, MPI_INT, 0, kTagJob, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
                {
                    std::lock_guard lock(queue);
                    if (job < 0) noMore = true;
                    else jobs.push_back(job);
                }
                jobReady.notify_all();
                idle = false;
                MPI_Iprobe(0, kTagJob, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
            }
            for (Result& r : worker.take(idle && sending.empty() ? kIdleWait : std::chrono::microseconds(0))) {
                Sending& s = sending.emplace_back();
                s.result = std::move(r);
                s.header[0] = s.result.first, s.header[1] = messageSize(s.result.second.size());
                MPI_Isend(s.header, 2, MPI_INT, 0, kTagResult, MPI_COMM_WORLD, &s.requests[0]);
                MPI_Isend(s.result.second.data(), s.header[1], MPI_BYTE, 0, kTagResult, MPI_COMM_WORLD,
                          &s.requests[1]);
                idle = false;
            }
            while (!sending.empty()) {  // in order: the kill hook counts whole results
                int complete = 0;
                MPI_Testall(2, sending.front().requests, &complete, MPI_STATUSES_IGNORE);
                if (!complete) break;
                sending.pop_front();
                if (++sent == lastResult) std::raise(SIGKILL);
            }
            if (noMore && sending.empty() && worker.finished()) break;
            if (idle && !sending.empty()) std::this_thread::sleep_for(std::chrono::microseconds(100));
        }
    } catch (...) {
        abortWith(session, std::current_exception());
    }
}

}  // namespace

JobsReport distributeJobs(const MpiSession& session, int count, const JobRunner& run,
                          const JobCollector& collect) {
    JobsReport report;
    if (!session.root()) {
        workerJobs(session, run);
        return report;
    }
    const int R = session.size();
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
    for (int k = 0; k < kJobsAhead; ++k)
        for (int r = 1; r < R; ++r) feed(r);

    auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
    int collected = 0;
    auto done = [&](int job, int rank, std::span<const std::byte> bytes) {
        const auto t = Clock::now();
        collect(job, bytes);
        report.collectSeconds += since(t);
        ++report.jobsPerRank[size_t(rank)], ++collected;
        report.rankOfJob[size_t(job)] = rank;
    };
    struct Receiving {
        int job, from;
        std::vector<std::byte> bytes;
        MPI_Request request;
    };
    std::deque<Receiving> receiving;
    JobThread mine(run, take);  // rank 0's own share; before the try, as in workerJobs
    try {
        bool idle = false;
        while (collected < count) {
            for (auto& [job, bytes] : mine.take(idle ? kIdleWait : std::chrono::microseconds(0)))
                done(job, 0, bytes);
            idle = true;
            int flag = 0;
            MPI_Status status;
            MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, &status);
            while (flag) {  // a header: post the receive of its bytes, give the rank its next job
                const auto t = Clock::now();
                int header[2];
                const int from = status.MPI_SOURCE;
                MPI_Recv(header, 2, MPI_INT, from, kTagResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
                if (header[0] < 0 || header[0] >= count || header[1] < 0)
                    throw RenderError("rank " + std::to_string(from) + " sent a result for no job");
                Receiving& r = receiving.emplace_back(Receiving{header[0], from, {}, MPI_REQUEST_NULL});
                r.bytes.resize(size_t(header[1]));
                MPI_Irecv(r.bytes.data(), header[1], MPI_BYTE, from, kTagResult, MPI_COMM_WORLD, &r.request);
                feed(from);
                report.collectSeconds += since(t);
                idle = false;
                MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, &status);
            }
            for (auto it = receiving.begin(); it != receiving.end();) {
                int complete = 0;
                MPI_Test(&it->request, &complete, MPI_STATUS_IGNORE);
                if (!complete) {
                    ++it;
                    continue;
                }
                done(it->job, it->from, it->bytes);
                it = receiving.erase(it);
                idle = false;
            }
        }
    } catch (...) {
        abortWith(session, std::current_exception());
    }
    for (int r = 1; r < R; ++r) feed(r);  // ranks whose last result came before the jobs ran out
    return report;
}

#endif

std::vector<std::byte> packImage(const Image& image) {
    const int32_t head[3] = {image.width, image.height, int32_t(!image.crypto.empty())};
    const size_t px = image.pixels.size() * sizeof(Pixel), cr = image.crypto.size() * sizeof(CryptoRank);
    std::vector<std::byte> bytes(sizeof head + px + cr);
    std::memcpy(bytes.data(), head, sizeof head);
    std::memcpy(bytes.data() + sizeof head, image.pixels.data(), px);
    if (cr) std::memcpy(bytes.data() + sizeof head + px, image.crypto.data(), cr);
    return bytes;
}

Image unpackImage(std::span<const std::byte> bytes) {
    int32_t head[3] = {0, 0, 0};
    if (bytes.size() >= sizeof head) std::memcpy(head, bytes.data(), sizeof head);
    const size_t n = size_t(std::max(head[0], 0)) * size_t(std::max(head[1], 0));
    const size_t px = n * sizeof(Pixel), cr = head[2] ? n * kCryptoRanks * sizeof(CryptoRank) : 0;
    if (head[0] <= 0 || head[1] <= 0 || bytes.size() != sizeof head + px + cr)
        throw RenderError("a rank sent " + std::to_string(bytes.size()) + " bytes, not a packed image");
    Image image(head[0], head[1]);
    std::memcpy(image.pixels.data(), bytes.data() + sizeof head, px);
    if (cr) {
        image.crypto.resize(n * kCryptoRanks);
        std::memcpy(image.crypto.data(), bytes.data() + sizeof head + px, cr);
    }
    return image;
}

}  // namespace cz
