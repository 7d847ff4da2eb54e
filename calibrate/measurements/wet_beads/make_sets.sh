#!/bin/bash
# Issue 33's acceptance sets: glass 0.5 mm, mu 0.3, 5 preshear levels 2-10 kPa x 4 sigma_S,
# 3e-3 /s, 3 % noise; wet: water bridges on 0.5 mm glass, F_cap = 2 pi R gamma cos(theta)
# = 2 pi 0.25e-3 m 0.072 N/m = 1.13e-4 N = 2.05e-8 k_n d^1.5 (k_n d^1.5 = 5.51e3 N); dry: none.
# Made at N 500 and seed 77 (the calibration runs N 250, seed 1: another packing), each point
# the mean of 4 packings (a level's shear test decided on their mean trace; round 3 on): one
# packing's point carries a structural scatter of ~0.15 in ln that its stated error omits.
set -e
B=${B:-../../../build/regimemap}
for set in ${SETS:-wet dry}; do
  # the liquid declared: the engine's bridge volume 1e-3 d^3 per bridge is a liquid content
  # of 1e-3 x (Z/2 = 3) / (pi/6) = 0.0057 at Z 6 (engine/contact/cohesion_capillary.hpp)
  extra=(--liquid-content 0)
  [ $set = wet ] && extra=(--hidden capillary_cohesion=2.05e-8 --liquid-content 0.0057)
  /usr/bin/time -v $B synthesize --material glass-0.5mm --preshear-pa 2000,4000,6000,8000,10000 \
    --load-ratios 0.25,0.45,0.65,0.85 --shear-rate 3e-3 "${extra[@]}" --noise 0.03 \
    --particles 500 --seed 77 --packings 4 --jobs 2 --out $set.csv --tester-export $set.rheocompass.txt \
    > $set.synth.log 2>&1
done
