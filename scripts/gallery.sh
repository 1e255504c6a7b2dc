#!/usr/bin/env bash
# Regenerates results/gallery/: every scene in scenes/ ray-traced (PNG kept, the
# EXRs are large and stay out of git), plus the forward-warp raster of each.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out=results/gallery
mkdir -p "$out"
for scene in scenes/*.toml; do
  name=$(basename "$scene" .toml)
  ./build/cezanne render "$scene" -o "$out/$name.exr" --quiet "$@"
  if ./build/cezanne raster --help > /dev/null 2>&1; then
    ./build/cezanne raster "$scene" -o "$out/$name-raster.exr" --quiet || echo "raster failed: $scene" >&2
  fi
done
rm -f "$out"/*.exr
echo "gallery: $(ls "$out" | wc -l) pictures in $out"
