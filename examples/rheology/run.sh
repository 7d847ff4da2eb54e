#!/usr/bin/env bash
# The critical-state measurement of issue 19: mu(I) and phi(I) at mu = 0.5, eps = 0.7, linear
# law, t* = 1e-4 (rigid), I = 0.003 .. 0.3 (5 values), N = 1000, 2 seeds; the collapse on I
# (t* = 1e-5, 1e-3 and 1e-2 at I = 0.03), finite size (N = 4000 at I = 0.0095), the N = 250
# runs behind the earlier observation, and the sweep at twice the density (9 levels). Then
# examples/rheology/check.py judges the acceptance.
#   examples/rheology/run.sh [BIN] [OUT]   (defaults: build/regimemap, examples/rheology)
# Runs are cached in OUT/cache (one summary per run key), so a killed measurement resumes where
# it stopped; progress lines go to OUT/progress.log.
set -euo pipefail
BIN=${1:-build/regimemap}
OUT=${2:-examples/rheology}
mkdir -p "$OUT/cache"
# one thread per run, two runs at a time (the default on 2 cores)
common=(--mu 0.5 --eps 0.7 --law linear --cache "$OUT/cache" --max-strain 60 --quiet)
step() {  # name, then rheology arguments
  local name=$1
  shift
  echo "$(date -u +%FT%TZ) start $name: $*" >> "$OUT/progress.log"
  "$BIN" rheology "${common[@]}" "$@" --out "$OUT/$name" --json > /dev/null
  echo "$(date -u +%FT%TZ) done $name" >> "$OUT/progress.log"
}
# cheap points first, so a partial measurement already says something
step tstar_1e-2 --tstar 1e-2 --inertial 0.03 --particles 1000 --replicas 2
step tstar_1e-3 --tstar 1e-3 --inertial 0.03 --particles 1000 --replicas 2
step sweep --tstar 1e-4 --inertial 0.003:0.3:5 --particles 1000 --replicas 2
step tstar_1e-5 --tstar 1e-5 --inertial 0.03 --particles 1000 --replicas 2
step n250 --tstar 1e-4 --inertial 0.003:0.03:3 --particles 250 --replicas 2
# one thread (the run key includes the thread count: the committed cache has threads = 1)
step n4000 --tstar 1e-4 --inertial 0.0094868329805051 --particles 4000 --replicas 1 --threads 1
# the same range at twice the density: the 5 levels above plus 4 between them (0.0053, 0.017,
# 0.053, 0.17), then its part up to I = 0.095 (no new runs)
step sweep_dense --tstar 1e-4 --inertial 0.003:0.3:9 --particles 1000 --replicas 2
step sweep_dense_low --tstar 1e-4 --inertial 0.003:0.094868329805051:7 --particles 1000 --replicas 2
/usr/bin/python3 "$(dirname "$0")/check.py" "$OUT" > "$OUT/acceptance.md"
echo "$(date -u +%FT%TZ) acceptance written" >> "$OUT/progress.log"
