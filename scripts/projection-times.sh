#!/usr/bin/env bash
# Times one scene (the still life of scenes/perspective.toml) under several
# projections at 640x480, 1 spp, and writes results/projection-times.csv with
# each projection's time, chords per ray and ratio to perspective.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh > /dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
declare -A proj=(
  [perspective]='preset = "perspective"'
  [spherical]='preset = "spherical"'
  [inverse]='preset = "inverse"'
  [n-blend]='n = [1, 0, -1, -1]'
  [curved-C]='center = [[0, 0], [0.3, 0], [0.9, 0.4], [1.8, 1.0]]'
  [sphere-n-blend]=$'preset = "spherical"\nn = [1, 0, -1, -1]'
  [sphere-curved-C]=$'preset = "spherical"\ncenter = [[0, 0], [0.3, 0], [0.9, 0.4], [1.8, 1.0]]'
)
out=results/projection-times.csv
echo "projection,seconds,chords_per_ray,segments_per_pixel,residual_max_px,ratio_to_perspective" > "$out"
base=""
for name in perspective spherical inverse n-blend curved-C sphere-n-blend sphere-curved-C; do
  sed '/^\[\[projection\]\]/,$d' scenes/perspective.toml > "$tmp/$name.toml"
  printf '[[projection]]\nname = "%s"\n%s\n' "$name" "${proj[$name]}" >> "$tmp/$name.toml"
  best=""
  for run in 1 2 3; do   # best of three
    line=$(./build/cezanne render "$tmp/$name.toml" -o "$tmp/$name.exr" --width 640 --height 480 --spp 1 "$@")
    t=$(echo "$line" | sed -n 's/.* spp, \([0-9.]*\) s$/\1/p')
    if [ -z "$best" ] || awk "BEGIN{exit !($t < $best)}"; then best=$t; stats=$line; fi
  done
  cpr=$(echo "$stats" | sed -n 's/.*chords per ray \([0-9.]*\) .*,.*/\1/p')
  spp=$(echo "$stats" | sed -n 's/.*segments per pixel \([0-9.]*\)$/\1/p')
  rmax=$(echo "$stats" | sed -n 's/.*residual max \([0-9.e+-]*\) px.*/\1/p')
  [ -z "$base" ] && base=$best
  ratio=$(awk "BEGIN{printf \"%.2f\", $best / $base}")
  echo "$name,$best,$cpr,$spp,$rmax,$ratio" >> "$out"
done
column -s, -t < "$out"
