#!/bin/bash
# Issue 33: does the yield point depend on N? The wet-bead acceptance's base model (dry glass in
# the rate-independent limit) split into peak and plateau between packings at N 1000 (ln sd
# 0.19-0.56 between 2 packings) where N 250 showed no peaks. The same protocol as
# ../yield_point_scatter/run.sh (sigma_p 2 kPa, sigma_S/sigma_p 0.25 and 0.65, failure rate x1,
# traces kept) at N 1000, 3 packings; analyse.py applies each yield-point rule to these traces
# and to ../yield_point_scatter/rate_1.json (N 250, 4 packings).
set -e
B=${B:-../../../build/regimemap}
$B yieldlocus --simulate --material glass-0.5mm --shear-rate 3e-3 --sigma-p 2000 \
  --sigma-s 500,1300 --particles 1000 --replicas 3 --jobs 2 --threads 1 --seed 1 \
  --target-se-nu 1e-3 --target-se 0.05 --max-strain 40 --json --traces --quiet \
  --json-file n_1000.json
