#!/usr/bin/env bash
# Scaling of `cezanne render --mpi`: one process, then 1 and 2 ranks of mpirun,
# 1 thread each, interleaved round after round; prints each run, then the best
# and spread of each, the speed-up, rank 0's gathering and writing, the ranks'
# CPU seconds in the render (all ranks together), and checks
# that every output has the bytes of the one-process render (docs/mpi.md).
#
#   scripts/mpi-bench.sh [SCENE] [ROUNDS]      (default scenes/perspective.toml, 3)
#   env: WIDTH HEIGHT SPP (default 1920 1080 16), RANKS (default "1 2"),
#        CEZANNE (default build/cezanne), MPIRUN_FLAGS (extra mpirun flags)
set -euo pipefail
cd "$(dirname "$0")/.."

SCENE=${1:-scenes/perspective.toml}
ROUNDS=${2:-3}
WIDTH=${WIDTH:-1920} HEIGHT=${HEIGHT:-1080} SPP=${SPP:-16}
RANKS=${RANKS:-"1 2"}
CEZANNE=${CEZANNE:-build/cezanne}
MPIRUN="mpirun --allow-run-as-root --oversubscribe --mca btl self,vader ${MPIRUN_FLAGS:-}"
OUT=$(mktemp -d /tmp/cz-mpi-bench.XXXXXX)
trap 'rm -rf "$OUT"' EXIT

command -v mpirun > /dev/null || { echo "mpi-bench: mpirun is not installed" >&2; exit 2; }
ARGS=("$SCENE" --width "$WIDTH" --height "$HEIGHT" --spp "$SPP" --threads 1)
TILES=$(( ((WIDTH + 15) / 16) * ((HEIGHT + 15) / 16) ))
echo "mpi-bench: $SCENE at ${WIDTH}x${HEIGHT}, $SPP spp, $TILES tiles, 1 thread a rank, $ROUNDS rounds"
echo "mpi-bench: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"

# One run: "config wall render gather write" into $OUT/runs.
run() {  # run NAME COMMAND...
    local name=$1; shift
    local t0 t1 log="$OUT/$name.log"
    t0=$(date +%s.%N)
    "$@" -o "$OUT/$name.exr" > "$log" 2>&1 || { cat "$log" >&2; exit 1; }
    t1=$(date +%s.%N)
    local render gather write
    render=$(sed -n 's/.*spp, \([0-9.]*\) s$/\1/p' "$log" | head -1)
    gather=$(sed -n 's/.*gathering \([0-9.]*\) s.*/\1/p' "$log")
    write=$(sed -n 's/.*writing \([0-9.]*\) s.*/\1/p' "$log")
    cpu=$(sed -n 's/.*CPU seconds per rank //p' "$log")  # each rank's, summed below
    cpusum=$(echo "${cpu:-}" | awk '{ s = 0; for (i = 1; i <= NF; ++i) s += $i; print NF ? s : "-" }')
    echo "$name $(awk "BEGIN{print $t1 - $t0}") $render ${gather:--} ${write:--} $cpusum" >> "$OUT/runs"
    printf '  %-8s wall %7.2f s  render %7.3f s  gather %s s  write %s s  CPU per rank %s\n' "$name" \
        "$(awk "BEGIN{print $t1 - $t0}")" "$render" "${gather:--}" "${write:--}" "${cpu:--}"
    cmp -s "$OUT/$name.exr" "$OUT/one.exr" && cmp -s "$OUT/${name}.png" "$OUT/one.png" ||
        { echo "mpi-bench: $name differs from the one-process render" >&2; exit 1; }
}

for round in $(seq "$ROUNDS"); do
    echo "round $round (load $(cut -d' ' -f1 /proc/loadavg)):"
    run one "$CEZANNE" render "${ARGS[@]}"
    for r in $RANKS; do run "mpi$r" $MPIRUN -np "$r" "$CEZANNE" render "${ARGS[@]}" --mpi; done
done

# Best (smallest) render time of each, its spread, and the speed-up.
awk -v tiles="$TILES" -v ranks="$RANKS" '
{ n[$1]++; if (!($1 in best) || $3 < best[$1]) { best[$1] = $3; wall[$1] = $2; g[$1] = $4; w[$1] = $5; cpu[$1] = $6 }
  if (!($1 in worst) || $3 > worst[$1]) worst[$1] = $3 }
END {
  printf "\n%-8s %10s %10s %9s %10s %10s %9s %9s\n", "config", "render s", "worst s", "spread", "gather s", "write s", "CPU s", "speed-up"
  split("one " ranks, order, " ")
  for (k = 1; k in order; ++k) {
    c = (k == 1) ? "one" : "mpi" order[k]
    if (!(c in best)) continue
    printf "%-8s %10.3f %10.3f %8.1f%% %10s %10s %9s %8.2fx\n", c, best[c], worst[c],
           100 * (worst[c] - best[c]) / best[c], g[c], w[c], cpu[c], best["mpi1"] / best[c]
  }
  printf "\nper tile (1 rank, 1 thread): %.3f ms; rank 0 gathering per tile at 2 ranks: %.4f ms\n",
         1000 * best["mpi1"] / tiles, ("mpi2" in g) ? 1000 * g["mpi2"] / tiles : 0
}' "$OUT/runs"
