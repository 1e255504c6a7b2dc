#!/usr/bin/env bash
# The footprint study (docs/textures.md): a checkerboard floor at 1 spp under five
# projections, its texture lookups filtered by the warped ray's true footprint, by
# a straight pinhole camera's footprint, and by none, each against a supersampled
# reference (REF_SPP samples a pixel, box-filtered, lookups unfiltered). Writes the
# RMSE table (results/textures/footprint.md and .csv) and, per projection, the
# pictures reference | true | pinhole | none side by side (results/textures/<name>.png).
#   scripts/footprint-study.sh            # 200 x 150, reference at 1024 spp
#   W=96 H=72 REF_SPP=256 scripts/footprint-study.sh   # a quick look
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${CEZANNE:-$root/build/cezanne}
out=${OUT_DIR:-$root/results/textures}
W=${W:-200}
H=${H:-150}
REF_SPP=${REF_SPP:-1024}
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

projection() {
    case $1 in
    perspective) echo 'preset = "perspective"' ;;
    spherical) echo 'preset = "spherical"' ;;
    inverse) echo 'preset = "inverse"' ;;
    nblend) echo 'n = [1, 0, -1, -1]' ;;
    bezier) printf '%s\n' 'n = 1' 'surface = { kind = "bezier", depths = [[8, 8, 8, 8], [8, 5, 5, 8], [8, 5, 5, 8], [8, 8, 8, 8]] }' ;;
    esac
}

rmse() {  # the colour RMSE of render $1 against the reference $2
    "$bin" compare --quiet --json "$2" "$1" | sed -n 's/.*"color_rmse": *\([0-9.eE+-]*\).*/\1/p'
}

csv=$out/footprint.csv
md=$out/footprint.md
echo "projection,true,pinhole,none" > "$csv"
{
    echo "| projection | true footprint | pinhole footprint | none |"
    echo "| --- | --- | --- | --- |"
} > "$md"
for name in perspective spherical inverse nblend bezier; do
    scene=$work/$name.toml
    cat > "$scene" <<TOML
# The footprint study's floor under the $name projection (scripts/footprint-study.sh).
[image]
width = $W
height = $H
spp = 1
background = [0.5, 0.5, 0.5]

[camera]
eye = [0, 1, 6]
look_at = [0, 0, 0]
fov = 50

[[material]]
name = "checker"
texture = "$root/scenes/textures/checker.png"
uv_scale = [40, 40]

[[light]]
type = "ambient"
color = [1, 1, 1]

[[object]]
shape = "plane"
size = [40, 40]
material = "checker"

[[projection]]
name = "$name"
$(projection $name)
TOML
    "$bin" render --quiet "$scene" --spp "$REF_SPP" --footprint none --seed 7 -o "$work/$name-ref.exr"
    row=$name
    mdrow="| $name"
    for mode in true pinhole none; do
        "$bin" render --quiet "$scene" --footprint $mode -o "$work/$name-$mode.exr"
        e=$(rmse "$work/$name-$mode.exr" "$work/$name-ref.exr")
        row="$row,$e"
        mdrow="$mdrow | $e"
    done
    echo "$row" >> "$csv"
    echo "$mdrow |" >> "$md"
    # reference | true | pinhole | none, side by side.
    oiiotool "$work/$name-ref.png" "$work/$name-true.png" "$work/$name-pinhole.png" "$work/$name-none.png" \
        --mosaic:pad=4 4x1 -o "$out/$name.png"
    echo "$name done" >&2
done
cat "$md"
