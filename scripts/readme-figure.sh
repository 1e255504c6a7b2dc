#!/usr/bin/env bash
# Builds results/presets.png, the README's figure: one still life under each
# preset, labelled, plus the default scene's n blend.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tiles=()
for p in perspective orthographic oblique inverse accelerated spherical cylindrical default; do
  ./build/cezanne render "scenes/$p.toml" -o "$tmp/$p.exr" --width 320 --height 240 --spp 4 --quiet
  oiiotool "$tmp/$p.png" --text:x=8:y=22:size=18:color=0,0,0:font=/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf "$p" -o "$tmp/$p-label.png"
  tiles+=("$tmp/$p-label.png")
done
oiiotool "${tiles[@]}" --mosaic:pad=4 4x2 -o results/presets.png
echo "wrote results/presets.png"
