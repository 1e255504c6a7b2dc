// Progress bar drawing: redraws at most once per percent.
#include "cezanne/common/progress.h"

#include <cstdio>
#include <unistd.h>

namespace cz {

Progress::Progress(std::string label, long total, bool quiet)
    : label_(std::move(label)), total_(total > 0 ? total : 1),
      enabled_(!quiet && isatty(fileno(stderr))), start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { finish(); }

void Progress::advance(long units) {
    const long done = done_.fetch_add(units) + units;
    if (!enabled_) return;
    const long pct = done * 100 / total_;
    long last = lastDrawn_.load();
    if (pct > last && lastDrawn_.compare_exchange_strong(last, pct)) draw(done);
}

void Progress::draw(long done) {
    const int width = 40;
    const int filled = int(double(done) / total_ * width);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::string bar(size_t(filled), '#');
    bar.resize(width, ' ');
    std::fprintf(stderr, "\r%s [%s] %3ld%% %.1fs", label_.c_str(), bar.c_str(),
                 done * 100 / total_, secs);
    std::fflush(stderr);
}

void Progress::finish() {
    if (finished_) return;
    finished_ = true;
    if (enabled_) {
        draw(total_);
        std::fprintf(stderr, "\n");
    }
}

}  // namespace cz
