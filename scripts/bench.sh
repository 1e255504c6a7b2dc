#!/usr/bin/env bash
# Builds cezanne with the micro-benchmarks, runs `cezanne bench` (the speed
# against error sweep, baseline ratios, scaling) and bench/projection_bench, and
# turns the CSVs into plots with results/plot.py.
#
#   scripts/bench.sh            full sweep into results/bench/ (~8 min on 2 cores)
#   scripts/bench.sh --quick    reduced sweep into results/bench/quick/ (~1 min)
# Other arguments go to `cezanne bench` (e.g. --threads 2, --no-raster,
# --sections sweep,baseline). CZ_BUILD_DIR picks the build folder (build-bench).
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD_DIR=${CZ_BUILD_DIR:-build-bench}
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DCZ_BUILD_BENCH=ON
fi
cmake --build "$BUILD_DIR" -j"$(nproc)" --target cezanne cezanne_bench

out=results/bench
for a in "$@"; do [ "$a" = "--quick" ] && out=results/bench/quick; done
prev=""; given=""
for a in "$@"; do [ "$prev" = "--out" ] && out=$a && given=1; prev=$a; done
mkdir -p "$out"

if [ -n "$given" ]; then
  "$BUILD_DIR/cezanne" bench "$@"
else
  "$BUILD_DIR/cezanne" bench --out "$out" "$@"
fi

# Nanoseconds per call of T, T^-1 and det J (the cezanne_bench binary may hold
# other helpers' benchmarks too: keep to the projection's).
min_time=0.5
for a in "$@"; do [ "$a" = "--quick" ] && min_time=0.05; done
"$BUILD_DIR/cezanne_bench" --benchmark_filter='^(forward|inverse|detJ)/' \
  --benchmark_min_time="$min_time" --benchmark_out="$out/projection_bench.csv" \
  --benchmark_out_format=csv

# Seconds per megapixel of the painterly pass per style at 1920x1080 (issue 5).
reps=3
for a in "$@"; do [ "$a" = "--quick" ] && reps=1; done
"$BUILD_DIR/cezanne_bench" --benchmark_filter='^paintStyle/' --benchmark_repetitions="$reps" \
  --benchmark_out="$out/paint_bench.csv" --benchmark_out_format=csv

# matplotlib from Debian's python3-matplotlib (scripts/setup.sh installs it).
PY=python3
python3 -c 'import matplotlib' 2>/dev/null || PY=/usr/bin/python3
"$PY" results/plot.py "$out"
