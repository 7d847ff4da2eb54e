#!/usr/bin/env bash
# The worked calibration example: a data set made with the 6 mm 0.12 g plastic spheres and a
# friction that falls with contact load (alpha = 0.25, Mullier et al.'s exponent -0.75), which the
# calibration is not told about, then the calibration of all six candidates against it.
# About 10 minutes on 2 cores. Run from the repository root after scripts/build.sh.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=examples/calibration
build/regimemap synthesize --material plastic-6mm-0.12g \
  --nu 0.50,0.55,0.58,0.61,0.63 --shear-rate 600,1200 \
  --hidden load_dependent_friction=0.25 --friction-fref 3e-4 \
  --noise 0.04 --particles 300 --seed 77 --max-strain 20 \
  --cache "$out/.cache" --out "$out/data.csv"
build/regimemap calibrate "$out/data.csv" --out "$out/report" \
  --particles 200 --max-strain 20 --target-se 0.04
