// A progress bar on stderr for long work, shown only when stderr is a terminal.
#pragma once

#include <atomic>
#include <chrono>
#include <string>

namespace cz {

class Progress {
public:
    // `total` units of work; silent when `quiet` or stderr is not a tty.
    Progress(std::string label, long total, bool quiet);
    ~Progress();
    void advance(long units = 1);  // thread-safe
    void finish();

private:
    void draw(long done);
    std::string label_;
    long total_;
    bool enabled_;
    std::atomic<long> done_{0};
    std::atomic<long> lastDrawn_{-1};
    std::chrono::steady_clock::time_point start_;
    bool finished_ = false;
};

}  // namespace cz
