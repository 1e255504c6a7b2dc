#!/usr/bin/env bash
# Builds the libFuzzer harnesses (clang, ASan + UBSan) in build-fuzz/ and runs each
# for SECONDS (default 600), one at a time under nice -n 19, seeded from fuzz/seeds/,
# scenes/, tests/bad_input/ and fuzz/regressions/. Prints executions, cov and ft per
# harness; exits 1 when a harness crashed (the input is in build-fuzz/artifacts/).
#   scripts/fuzz.sh [SECONDS] [HARNESS...]     harnesses: scene obj ply exr edit
# fuzz_edit needs the whole library: it is built in the clang sanitizer build
# (build-asan/, -DCZ_SANITIZE=ON -DCZ_FUZZ_EDIT=ON; the first build takes a while),
# or with CZ_FUZZ_EDIT_RELEASE=1 against the release library of build/ (weaker).
# CZ_FUZZ_ASAN=1 takes every harness from build-asan/ (the same build as the suite
# under the sanitizers: no second compile of the input code when it is built).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-600}
shift || true
HARNESSES=("$@")
[ ${#HARNESSES[@]} -gt 0 ] || HARNESSES=(scene obj ply exr edit)
JOBS=${CZ_FUZZ_JOBS:-1}
B=${CZ_FUZZ_BUILD_DIR:-build-fuzz}
EB=${CZ_FUZZ_EDIT_BUILD_DIR:-build-asan}

launcher=""
command -v ccache >/dev/null && launcher="-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
ASAN=${CZ_FUZZ_ASAN:-0}
targets=()
asan_targets=()
for h in "${HARNESSES[@]}"; do
  if [ "$h" != edit ] && [ "$ASAN" = 1 ]; then
    asan_targets+=("fuzz_$h")
  elif [ "$h" = edit ] && [ "${CZ_FUZZ_EDIT_RELEASE:-0}" = 1 ]; then
    # Quicker and weaker: only the harness (and the JSON parser it instantiates) is
    # instrumented, linked against the release library of build/ as the cezanne
    # binary is; the session's own code gets no coverage and no ASan checks.
    mkdir -p "$B/edit-release"
    libs=$(sed 's/.*-o cezanne //; s#libcezanne_core.a#build/libcezanne_core.a#' build/CMakeFiles/cezanne.dir/link.txt)
    # shellcheck disable=SC2086
    nice -n 19 clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -Iinclude \
      -I/usr/include/OpenEXR -I/usr/include/Imath fuzz/fuzz_edit.cpp -o "$B/edit-release/fuzz_edit" $libs -lpthread
  elif [ "$h" = edit ]; then
    asan_targets+=(fuzz_edit)
  else
    targets+=("fuzz_$h")
  fi
done
if [ ${#asan_targets[@]} -gt 0 ]; then
  if ! grep -q '^CZ_FUZZ_EDIT:BOOL=ON' "$EB/CMakeCache.txt" 2>/dev/null; then
    CC=clang CXX=clang++ cmake -S . -B "$EB" -DCZ_SANITIZE=ON -DCZ_FUZZ_EDIT=ON -DCZ_BUILD_PYTHON=OFF \
      -DCZ_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo $launcher >/dev/null
  fi
  nice -n 19 cmake --build "$EB" -j"$(nproc)" --target "${asan_targets[@]}" >/dev/null
fi
if [ ${#targets[@]} -gt 0 ]; then
  if [ ! -f "$B/CMakeCache.txt" ]; then
    CC=clang CXX=clang++ cmake -S . -B "$B" -DCZ_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo $launcher >/dev/null
  fi
  nice -n 19 cmake --build "$B" -j"$(nproc)" --target "${targets[@]}" >/dev/null
fi

# Working corpora (grown by the runs, not committed) start from the seeds.
# Copies the files of `dirs` named *.EXT into corpus folder `to` (missing dirs skipped).
take() {
  local ext=$1 to=$2; shift 2
  for d in "$@"; do
    [ -d "$d" ] && find "$d" -type f -name "*.$ext" -exec cp -n {} "$to/" \;
  done
  return 0
}

seed() {
  local h=$1 dir=$B/corpus/$1
  mkdir -p "$dir" "$B/artifacts/$h"
  case $h in
    scene) take toml "$dir" scenes tests/bad_input ;;
    edit) take json "$dir" fuzz/seeds/edit ;;
    *) take "$h" "$dir" "fuzz/seeds/$h" tests/bad_input ;;
  esac
  if [ -d "fuzz/regressions/$h" ]; then cp -n fuzz/regressions/"$h"/* "$dir/"; fi
  return 0
}

run() {
  local h=$1 log=$B/fuzz_$1.log t0=$SECONDS
  # -timeout: an input that takes 10 s is a hang; -rss_limit_mb: 2 GiB of the
  # 24 GiB machine each (the harnesses set the scene's memory limit below it).
  # Leaks are not checked in fuzz_obj: Debian's assimp has leaked (about 1.4 KB on a
  # PLY with normals and colours when it still read PLY); cezanne's PLY reader is.
  local leaks=1 bin=$B/fuzz/fuzz_$h
  case $h in obj) leaks=0 ;; esac
  # The sanitizer build reports UB and goes on; a harness must stop at it.
  if [ "$h" = edit ] || [ "$ASAN" = 1 ]; then bin=$EB/fuzz_$h; fi
  [ "$h" = edit ] && [ "${CZ_FUZZ_EDIT_RELEASE:-0}" = 1 ] && bin=$B/edit-release/fuzz_edit
  # The outer timeout ends a run that stops making progress without libFuzzer noticing.
  ASAN_OPTIONS=detect_leaks=$leaks UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    timeout -k 10 $((SECONDS_EACH + 120)) nice -n 19 \
    "$bin" -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 \
    -detect_leaks=$leaks \
    -print_final_stats=1 -artifact_prefix="$B/artifacts/$h/" "$B/corpus/$h" >"$log" 2>&1 || true
  local last execs crashes
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  execs=$(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}')
  crashes=$(find "$B/artifacts/$h" -type f | wc -l)
  # The time it ran: a finding stops it before SECONDS_EACH.
  echo "fuzz_$h: ${execs:-?} executions in $((SECONDS - t0)) s; $(echo "$last" | grep -oE 'cov: [0-9]+ ft: [0-9]+'); artifacts: $crashes"
}

for h in "${HARNESSES[@]}"; do seed "$h"; done
running=0
for h in "${HARNESSES[@]}"; do
  run "$h" &
  running=$((running + 1))
  if [ "$running" -ge "$JOBS" ]; then wait -n; running=$((running - 1)); fi
done
wait

found=0
for h in "${HARNESSES[@]}"; do
  n=$(find "$B/artifacts/$h" -type f | wc -l)
  if [ "$n" -gt 0 ]; then
    echo "fuzz_$h: $n crashing input(s) in $B/artifacts/$h (log $B/fuzz_$h.log)" >&2
    found=1
  fi
done
exit $found
