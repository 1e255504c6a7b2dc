#!/usr/bin/env bash
# Sets up (packages, configure, build) as needed, then runs the whole test suite.
# Fails when no test ran.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
ctest --test-dir "${CZ_BUILD_DIR:-build}" --output-on-failure --no-tests=error -j"$(nproc)" "$@"
