#!/usr/bin/env bash
# Issue 32 ask 5: the worked example (examples/calibration/data.csv, hidden load-dependent
# friction alpha = 0.25) at N 200, 250 and 500, seeds 1 and 2, max strain 20 and 30: the long
# test WorkedExample.FindsTheLoadDependentFrictionItHides, one setting at a time, each
# setting's output appended to log.txt as it finishes. Run from the repository root after
# scripts/build.sh: calibrate/measurements/worked_example_settings/run.sh [FIRST LAST]
set -uo pipefail
here=$(dirname "$0")
first=${1:-0} last=${2:-11}
bin=build/tests/regimemap_calibration_power_tests
git rev-parse --short=12 HEAD >"$here/engine.txt"
for i in $(seq "$first" "$last"); do
  start=$(date +%s)
  "$bin" --gtest_filter="Settings/WorkedExample.FindsTheLoadDependentFrictionItHides/$i" \
    >"$here/setting_$i.txt" 2>&1
  rc=$?
  echo "setting $i rc $rc wall $(( $(date +%s) - start )) s" >>"$here/log.txt"
  grep -E "^example_|dQAICc|Failure|Expected|Which is|actual|OK \]|FAILED \]" "$here/setting_$i.txt" \
    >>"$here/log.txt"
done
