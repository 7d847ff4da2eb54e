#!/usr/bin/env bash
# Mindlin's two forms in one oblique elastic impact (issue 34 section 3): this engine's mindlin and
# mindlin_rescale_force against LAMMPS pair granular's mindlin and mindlin_rescale/force, the
# relative change of the kinetic energy (translation + rotation) after the pair has parted.
# Two unit spheres, k_n = 1e5 (Hertz), kappa 2/7, eps = 1 (no dashpot), dt = 2e-5, 20000 steps;
# centres (-0.52, -0.3, 0) and (0.52, 0.3, 0), velocities +-(1.5, 0.2, 0), omega_z -2 on the
# second. Needs build/ (scripts/build.sh) and lmp. Writes results.txt here.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/../../../.."
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
g++ -O2 -std=gnu++20 -fopenmp -I"$root" -I"$root/tests" -I/usr/include/hdf5/serial \
  "$here/two_sphere.cpp" "$root/build/libregimemap_engine.a" -o "$tmp/two_sphere"
lammps() {  # input tangential mu -> relative change of the kinetic energy
  lmp -in "$here/$1" -var tang "$2" -var mu "$3" -var yoff 0.3 -var nyoff -0.3 -var w -2 \
    -log none -echo none |
    grep -E '^ +[0-9]+ +[0-9.eE+-]+ *$' | awk 'NR == 1 {e0 = $2} END {printf "%.6e\n", $2 / e0 - 1}'
}
{
  echo "# $(date -u +%F) engine $(git -C "$root" describe --always --dirty --abbrev=7), LAMMPS $(lmp -h | sed -n 's/^LAMMPS (\(.*\))$/\1/p;s/^Large-scale Atomic\/Molecular Massively Parallel Simulator - \(.*\)$/\1/p' | head -1)"
  echo "# case | this engine dKE/KE | LAMMPS dKE/KE"
  for mu in 0.5 5; do
    for pair in "mindlin mindlin" "mindlin_rescale_force mindlin_rescale/force"; do
      set -- $pair
      ours=$("$tmp/two_sphere" "$1" "$mu" 0.3 -2 | sed 's/.*dKE\/KE //')
      echo "$1 mu $mu | $ours | $(lammps two_sphere.lmp "$2" "$mu")"
    done
  done
  # LAMMPS 29 Sep 2021's dmt runs are not reproducible run to run (the same input gave two
  # different ends): four runs each, all printed
  for pair in "mindlin mindlin" "mindlin_rescale_force mindlin_rescale/force"; do
    set -- $pair
    ours=$("$tmp/two_sphere" "$1" 0.5 0.3 -2 20 | sed 's/.*dKE\/KE //')
    runs=""
    for _ in 1 2 3 4; do runs="$runs $(lammps two_sphere_dmt.lmp "$2" 0.5)"; done
    echo "$1 mu 0.5 pull-off 20 (LAMMPS: dmt, 4 runs) | $ours |$runs"
  done
} | tee "$here/results.txt"
