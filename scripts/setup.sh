#!/usr/bin/env bash
# Installs the Debian packages cezanne needs (only those missing), then configures
# and builds into build/. Safe to run again: each step is skipped when done.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(cmake g++ make pkg-config fonts-dejavu-core
  libembree-dev libopenimageio-dev openimageio-tools libopenexr-dev libpng-dev libtbb-dev
  libglm-dev libtomlplusplus-dev libcli11-dev libassimp-dev nlohmann-json3-dev
  libgtest-dev libbenchmark-dev python3-matplotlib libopenmpi-dev openmpi-bin
  pybind11-dev python3-dev python3-numpy python3-pytest
  libcpp-httplib-dev chromium chromium-driver python3-selenium
  clang libclang-rt-14-dev)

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

# The Python module: build/python goes on the path of Debian's python3, and of the
# python3 on PATH where it takes the same extension, through cezanne.pth in the
# user's site-packages (no pip; remove the file to undo).
PYDIR="$(cd "$BUILD_DIR" && pwd)/python"
if [ -f "$PYDIR/cezanne/__init__.py" ]; then
  for py in /usr/bin/python3 "$(command -v python3 || true)"; do
    [ -n "$py" ] && [ -x "$py" ] || continue
    info=$("$py" -c 'import site, sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX") or ""); print(site.getusersitepackages() if site.ENABLE_USER_SITE else "")' 2>/dev/null) || continue
    suffix=$(sed -n 1p <<<"$info"); usersite=$(sed -n 2p <<<"$info")
    [ -n "$suffix" ] && [ -f "$PYDIR/cezanne/_cezanne$suffix" ] || continue
    if [ -z "$usersite" ]; then
      echo "setup: $py has no user site-packages; use PYTHONPATH=$PYDIR" >&2
      continue
    fi
    if [ "$(cat "$usersite/cezanne.pth" 2>/dev/null)" != "$PYDIR" ]; then
      mkdir -p "$usersite"
      echo "$PYDIR" > "$usersite/cezanne.pth"
      echo "setup: $py imports cezanne from $PYDIR ($usersite/cezanne.pth)" >&2
    fi
  done
fi
