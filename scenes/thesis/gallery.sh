#!/bin/sh
# Renders every figure of scenes/thesis/ into results/gallery/thesis/ (the PNGs;
# the EXRs beside them are deleted) and prints the numbers docs/gallery.md quotes,
# as the thesis tests measure them. Run from anywhere: scenes/thesis/gallery.sh
# (BUILD=folder for another build than build/).
set -e
cd "$(dirname "$0")/../.."
B=${BUILD:-build}
out=results/gallery/thesis
mkdir -p "$out"
for f in scenes/thesis/*.toml; do
    n=$(basename "$f" .toml)
    case "$n" in
    4-2 | 4-3) ;;  # sheets, below
    5-2d)  # painted, as the thesis's
        "$B/cezanne" render "$f" --paint -o "$out/$n.exr" --quiet
        mv "$out/$n.paint.png" "$out/$n.png" ;;
    *) "$B/cezanne" render "$f" -o "$out/$n.exr" --quiet ;;
    esac
done
"$B/cezanne" sweep scenes/thesis/4-2.toml --param 'projection.field.n[0]=-1,-0.333,0.333,1' \
    --param 'projection.field.n[3]=-1,-0.333,0.333,1' -o "$out/4-2.png" --quiet
S=projection.field.surface.depths
C=projection.field.center
"$B/cezanne" sweep scenes/thesis/4-3.toml \
    --param "surface center depth:$S[1][1],$S[1][2],$S[2][1],$S[2][2]=11,8,4,2.75" \
    --param "far C x:$C[2][0],$C[3][0]=-1,-0.33,0.33,1" -o "$out/4-3.png" --quiet
rm -f "$out"/*.exr
"$B/cezanne_tests" --gtest_filter='Thesis.*' | grep -E '^[0-9]-[0-9]|FAILED'
