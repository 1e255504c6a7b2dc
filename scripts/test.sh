#!/usr/bin/env bash
# Sets up (packages, configure, build) as needed, then runs the whole test suite.
# Fails when no test ran. Where clang and libFuzzer are present it then builds the
# fuzz harnesses and runs each briefly (CZ_FUZZ_SECONDS, default 30; 0 skips).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
ctest --test-dir "${CZ_BUILD_DIR:-build}" --output-on-failure --no-tests=error -j"$(nproc)" "$@"

FUZZ_SECONDS=${CZ_FUZZ_SECONDS:-30}
if [ "$FUZZ_SECONDS" != 0 ] && command -v clang++ >/dev/null &&
   echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, long) { return 0; }' |
     clang++ -x c++ -fsanitize=fuzzer - -o /dev/null 2>/dev/null; then
  # A brief run explores at random: what it finds is reported here, not failed on
  # (the crashers found before are fixed and replayed by the suite's
  # fuzz_regressions tests; docs/fuzzing.md lists what is still open).
  # fuzz_edit is left to the long runs: it needs the whole library built under the
  # sanitizers, longer than the brief runs themselves.
  bash scripts/fuzz.sh "$FUZZ_SECONDS" scene obj ply exr ||
    echo "test: the brief fuzz runs found new inputs (above); they are not regressions" >&2
else
  echo "test: clang with libFuzzer not found, fuzz harnesses skipped" >&2
fi
