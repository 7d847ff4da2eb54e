#!/usr/bin/env bash
# The worked example at N 250, seeds 1 and 2, max strain 20 and 30 (settings 4-7 of the long
# test WorkedExample.FindsTheLoadDependentFrictionItHides), through the CLI, so that each
# evaluation's largest residuals land in evaluations.jsonl. Run from the repository root after
# scripts/build.sh: calibrate/measurements/worked_example_settings/bistable_row_N250/run.sh
set -euo pipefail
here=$(dirname "$0")
git rev-parse --short=12 HEAD >"$here/engine.txt"
for seed in 1 2; do
  for strain in 20 30; do
    out=$(mktemp -d)
    /usr/bin/time -f "%e s" build/regimemap calibrate examples/calibration/data.csv --particles 250 \
      --seed $seed --max-strain $strain --target-se 0.04 --jobs 2 --quiet --out "$out" \
      >"$here/N250_seed${seed}_strain${strain}.json" 2>"$here/N250_seed${seed}_strain${strain}.time"
    cp "$out/evaluations.jsonl" "$here/N250_seed${seed}_strain${strain}_evaluations.jsonl"
    rm -rf "$out"
  done
done
