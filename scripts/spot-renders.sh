#!/usr/bin/env bash
# Spot (scenes/spot.toml) in three projections, side by side, for docs/textures.md:
# perspective, spherical (the scene's own) and a spherical n blend
# (n = [0.5, 0, -1, -1]), at 480 x 360 and the scene's 4 spp, into
# results/textures/spot.png. Prints each render's summary line.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${CEZANNE:-$root/build/cezanne}
out=${OUT_DIR:-$root/results/textures}
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pngs=()
for name in perspective spherical nblend; do
    case $name in
    perspective) proj='preset = "perspective"' ;;
    spherical) proj='preset = "spherical"' ;;
    nblend) proj=$'preset = "spherical"\nn = [0.5, 0, -1, -1]' ;;
    esac
    scene=$root/scenes/.spot-$name-$$.toml  # beside spot.toml: its paths are relative
    { sed '/^\[\[projection\]\]/,$d' "$root/scenes/spot.toml"; printf '[[projection]]\nname = "%s"\n%s\n' "$name" "$proj"; } > "$scene"
    "$bin" render "$scene" --width 480 --height 360 -o "$work/$name.exr" 2>&1 | head -1
    rm -f "$scene"
    pngs+=("$work/$name.png")
done
oiiotool "${pngs[@]}" --mosaic:pad=4 3x1 -o "$out/spot.png"
