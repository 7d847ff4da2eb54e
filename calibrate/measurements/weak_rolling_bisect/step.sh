#!/usr/bin/env bash
# one bisect step: build the power tests at the checked-out commit, run the weak-rolling-with-scatter test
cd /work/bisect
sha=$(git rev-parse --short HEAD)
echo "=== $sha $(date -u +%T) building" >> /work/bisect-log/log.txt
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null 2>&1 || exit 125
cmake --build build -j2 --target regimemap_calibration_power_tests >/work/bisect-log/build_$sha.txt 2>&1 || { echo "$sha build failed" >> /work/bisect-log/log.txt; exit 125; }
echo "=== $sha $(date -u +%T) testing" >> /work/bisect-log/log.txt
build/tests/regimemap_calibration_power_tests --gtest_filter='CalibrationPower.WeakRollingResistanceIsNamedWhenTheDataStateTheirPackingScatter' > /work/bisect-log/test_$sha.txt 2>&1
rc=$?
grep -E "power_rolling_two|rolling_resistance  " /work/bisect-log/test_$sha.txt >> /work/bisect-log/log.txt
echo "=== $sha rc $rc $(date -u +%T)" >> /work/bisect-log/log.txt
[ $rc -eq 0 ] && exit 0 || exit 1
