#!/usr/bin/env bash
# Installs the Debian packages cezanne needs (only those missing), then configures
# and builds into build/. Safe to run again: each step is skipped when done.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(cmake g++ make pkg-config fonts-dejavu-core
  libembree-dev libopenimageio-dev openimageio-tools libopenexr-dev libtbb-dev
  libglm-dev libtomlplusplus-dev libcli11-dev libassimp-dev nlohmann-json3-dev
  libgtest-dev libbenchmark-dev python3-matplotlib clang libclang-rt-14-dev)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

BUILD_DIR=${CZ_BUILD_DIR:-build}
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=${CZ_BUILD_TYPE:-Release} ${CZ_CMAKE_ARGS:-}
fi
cmake --build "$BUILD_DIR" -j"$(nproc)"
