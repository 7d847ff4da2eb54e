#!/bin/bash
# Is the calibration's N 250 against the data's N 500 a bias at the dilute rows of the power set?
# Row 5 (nu 0.50 at 20 /s: k* 2500) and row 2 (nu 0.56 at 10 /s: k* 1e4) of tests/test_calibration_power.cpp,
# the declared soft test material (linear, mu 0.5, eps 0.7, polydispersity 0.1), the calibration's
# run settings (max strain 20, target s.e. 0.04, one thread), 4 seeds at N 250 and at N 500.
out=${1:-calibrate/measurements/finite_size_power_rows_2026-12-24.jsonl}
: > $out
for row in "0.50 2500" "0.56 10000"; do
  set -- $row
  for n in 250 500; do
    for seed in 1 2 3 4; do
      build/regimemap point --mode volume --nu $1 --kstar $2 --mu 0.5 --eps 0.7 --law linear \
        --polydispersity 0.1 --particles $n --seed $seed --max-strain 20 --target-se 0.04 --threads 1 --quiet \
        | python3 -c "import json,sys; r=json.load(sys.stdin); print(json.dumps({'nu':$1,'kstar':$2,'N':$n,'seed':$seed,'tau_xy':r['stress']['xy'],'tau_xy_se':r['stress_se']['xy'],'tau_yy':r['stress']['yy'],'tau_yy_se':r['stress_se']['yy'],'status':r['status']}))" >> $out
    done
  done
done
