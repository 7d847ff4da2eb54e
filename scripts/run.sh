#!/usr/bin/env bash
# The main job: installs what is missing, builds, runs one steady-shear point at the default
# (nu = 0.58, k* = 1e5, mu = 0.5, eps = 0.7, linear law), prints its summary JSON and writes
# data/point.h5. Extra arguments go to `regimemap point` and replace the defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p data
if [[ $# -eq 0 ]]; then
  set -- --mode volume --nu 0.58 --kstar 1e5 --mu 0.5 --eps 0.7 --particles 1000 --out data/point.h5
fi
exec build/regimemap point "$@"
