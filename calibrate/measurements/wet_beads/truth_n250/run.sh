#!/bin/bash
# The wet set's truth (mu 0.3, capillary force 2.05e-8 k_n d^1.5) at the calibration's own
# settings (N 250, seed 1, 4 packings per level, as calibrate_sets.sh runs its shear tests),
# noise-free: what the calibration's fit would meet at the truth (README, fifth round).
set -e
B=${B:-../../../../build/regimemap}
cd "$(dirname "$0")"
(time $B synthesize --material glass-0.5mm --preshear-pa 2000,4000,6000,8000,10000 \
  --load-ratios 0.25,0.45,0.65,0.85 --shear-rate 3e-3 --hidden capillary_cohesion=2.05e-8 \
  --liquid-content 0.0057 --noise 1e-6 --particles 250 --seed 1 --packings 4 --jobs 2 \
  --preshear-nu-target 1e-3 --max-strain ${MAX_STRAIN:-40} --out wet_truth_n250.csv) > synth.log 2>&1
