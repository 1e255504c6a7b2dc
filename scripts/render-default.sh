#!/usr/bin/env bash
# Sets up (packages, configure, build) as needed, then renders the default scene
# into results/default.exr and results/default.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
./build/cezanne render scenes/default.toml -o results/default.exr "$@"
