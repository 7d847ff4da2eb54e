#!/bin/bash
# The cost of locating a map's boundaries (issue 20): a 5 x 9 map refined two levels along k*
# (brackets of 0.125 decade) against the uniform 5 x 33 grid of the same resolution, each run
# from an empty cache of its own so that both wall times are real. Progress goes to OUT/*.log as
# it runs; the comparison to OUT/summary.md and OUT/summary.json.
#
#   bench/refine_map.sh [OUT]            (default bench/results/refine)
#   env: EXE (build/regimemap), NU (0.5,0.54,0.57,0.59,0.61), KSTAR (1e2:1e6), PARTICLES (200),
#        REPLICAS (1), MAX_STRAIN (30), JOBS (2), LEVELS (2)
set -euo pipefail
cd "$(dirname "$0")/.."
EXE=${EXE:-build/regimemap}
OUT=${1:-bench/results/refine}
NU=${NU:-0.5,0.54,0.57,0.59,0.61}
KSTAR=${KSTAR:-1e2:1e6}
PARTICLES=${PARTICLES:-200}
REPLICAS=${REPLICAS:-1}
MAX_STRAIN=${MAX_STRAIN:-30}
JOBS=${JOBS:-2}
LEVELS=${LEVELS:-2}
COARSE=9
FINE=$(( (COARSE - 1) * (1 << LEVELS) + 1 ))
mkdir -p "$OUT"
rm -rf "$OUT/cache-refined" "$OUT/cache-uniform"
common=(--mode volume --nu "$NU" --mu 0.5 --eps 0.7 --particles "$PARTICLES" --replicas "$REPLICAS"
        --max-strain "$MAX_STRAIN" --jobs "$JOBS")
{
  echo "host: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
  echo "refined: $EXE map ${common[*]} --kstar $KSTAR:$COARSE --refine $LEVELS --refine-along kstar"
  echo "uniform: $EXE map ${common[*]} --kstar $KSTAR:$FINE"
} > "$OUT/command.txt"
cat "$OUT/command.txt"
start=$(date +%s.%N)
"$EXE" map "${common[@]}" --kstar "$KSTAR:$COARSE" --refine "$LEVELS" --refine-along kstar \
  --cache "$OUT/cache-refined" --out "$OUT/refined.json" 2> "$OUT/refined.log"
mid=$(date +%s.%N)
"$EXE" map "${common[@]}" --kstar "$KSTAR:$FINE" \
  --cache "$OUT/cache-uniform" --out "$OUT/uniform.json" 2> "$OUT/uniform.log"
end=$(date +%s.%N)
python3 bench/refine_compare.py "$OUT" "$(python3 -c "print($mid - $start)")" "$(python3 -c "print($end - $mid)")"
