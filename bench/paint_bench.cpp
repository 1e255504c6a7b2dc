// Speed of the painterly pass: seconds per megapixel for each style on a
// synthetic 1920x1080 render, with the strokes of each layer as counters.
// Threads: CZ_BENCH_THREADS (default 2, the figure the issue asks for).
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cstdlib>
#include <ctime>
#include <string>

#include "cezanne/paint/painter.h"
#include "cezanne/paint/params.h"
#include "cezanne/paint/synthetic.h"

namespace {

const cz::LoadedRender& render1080p() {
    static const cz::LoadedRender r = cz::makeSyntheticRender({1920, 1080, true, true, 8});
    return r;
}

double processCpuSeconds() {
    timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

int benchThreads() {
    const char* env = std::getenv("CZ_BENCH_THREADS");
    return env && std::atoi(env) > 0 ? std::atoi(env) : 2;
}

void paintStyle(benchmark::State& state, const std::string& style) {
    const cz::LoadedRender& in = render1080p();
    cz::PaintParams p;
    cz::applyStyle(p, style);
    tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                                size_t(benchThreads()));
    cz::PaintStats stats;
    double cpu = 0;
    for (auto _ : state) {
        const double c0 = processCpuSeconds();
        cz::PaintResult r = cz::paintRender(in, p);
        cpu += processCpuSeconds() - c0;
        stats = r.stats;
        benchmark::DoNotOptimize(r.painting.pixels.data());
    }
    const double mp = double(in.image.width) * in.image.height / 1e6;
    state.counters["s_per_MP"] = benchmark::Counter(
        mp, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
    state.counters["threads"] = benchThreads();
    // CPU seconds of all threads: on a shared machine, where wall time is inflated
    // by other load, this over the thread count is what wall time would be.
    state.counters["cpu_s_per_MP"] = cpu / double(state.iterations()) / mp;
    state.counters["filter_s"] = stats.filterSeconds;
    state.counters["plan_s"] = stats.planSeconds;
    state.counters["draw_s"] = stats.drawSeconds;
    for (size_t l = 0; l < stats.strokesPerLayer.size(); ++l)
        state.counters["strokes_L" + std::to_string(l)] = stats.strokesPerLayer[l];
    state.counters["gap_fill"] = stats.gapFillStrokes.empty() ? 0 : stats.gapFillStrokes[0];
}

}  // namespace

BENCHMARK_CAPTURE(paintStyle, impressionist, std::string("impressionist"))
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(2);
BENCHMARK_CAPTURE(paintStyle, expressionist, std::string("expressionist"))
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(2);
BENCHMARK_CAPTURE(paintStyle, colorist_wash, std::string("colorist-wash"))
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(2);
BENCHMARK_CAPTURE(paintStyle, pointillist, std::string("pointillist"))
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(2);
