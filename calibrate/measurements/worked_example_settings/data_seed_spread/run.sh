#!/bin/bash
# How far one packing at N 300 (the worked example's data: examples/calibration/make.sh) moves each
# row: the example's synthesis at eight run seeds, without the added noise. Writes seed_S.csv and
# log.txt here; table.py compares them.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
out=calibrate/measurements/worked_example_settings/data_seed_spread
for s in 77 78 79 80 81 82 83 84; do
  build/regimemap synthesize --material plastic-6mm-0.12g \
    --nu 0.50,0.55,0.58,0.61,0.63 --shear-rate 600,1200 \
    --hidden load_dependent_friction=0.25 --friction-fref 3e-4 \
    --noise 1e-9 --particles 300 --seed $s --max-strain 20 \
    --cache "$out/.cache" --out "$out/seed_$s.csv" 2>> "$out/log.txt"
  echo "seed $s done $(date -u +%FT%TZ)" >> "$out/log.txt"
done
