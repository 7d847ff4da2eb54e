#!/usr/bin/env bash
# Fuzz the server's parsing of strangers' input (request JSON, point, map and runs validation,
# calibration CSV; and the HTTP bytes of a connection as a session reads them: header, body,
# chunked trailers) with libFuzzer, address and UB sanitizers, MINUTES each (default 10).
#   scripts/fuzz.sh [MINUTES]
# Builds build-fuzz/ with clang (Debian: clang, libfuzzer-14-dev, libomp-dev), seeds the corpus
# from examples/ and the API's own test bodies, prints executions and any crash; crashing
# inputs are left in build-fuzz/crashes/. The CTests fuzz_http_target_build
# (default run) and fuzz_targets_build (label long) keep them building.
set -euo pipefail
cd "$(dirname "$0")/.."
minutes="${1:-10}"
for p in clang libfuzzer-14-dev libomp-dev; do
  dpkg -s "$p" >/dev/null 2>&1 || { echo "installing $p"; apt-get install -y -q "$p" >/dev/null; }
done
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DREGIMEMAP_FUZZ=ON -DREGIMEMAP_NATIVE=OFF >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target regimemap_fuzz_requests regimemap_fuzz_http
corpus=build-fuzz/corpus
mkdir -p "$corpus" build-fuzz/crashes
# seeds: route byte 0 (point), 1 (map), 2 (a client's runs), 3 (calibration CSV)
printf '\x00{"mode":"volume","nu":0.55,"kstar":1000,"mu":0.5,"eps":0.7}' >"$corpus/point"
printf '\x00{"mode":"stress","tstar":0.001,"kstar":1e5,"mu":0.5,"eps":0.7,"law":"hertz"}' \
  >"$corpus/point-stress"
printf '\x01{"nu":[0.5,0.55],"kstar":{"min":1000,"max":100000,"count":3},"mu":0.5,"eps":0.7}' \
  >"$corpus/map"
printf '\x02{"runs":[{"nu":0.55,"kstar":1000,"mu":0.5,"eps":0.7},{"mode":"stress","tstar":0.001,"kstar":1e5,"mu":0.5,"eps":0.7,"seed":3}],"priority":"map"}' \
  >"$corpus/runs"
{ printf '\x03'; cat examples/calibration/data.csv; } >"$corpus/csv"
ASAN_OPTIONS=detect_leaks=1 build-fuzz/tests/fuzz/regimemap_fuzz_requests "$corpus" \
  -max_total_time=$((minutes * 60)) -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
  -artifact_prefix=build-fuzz/crashes/ -print_final_stats=1 2>&1 | tee build-fuzz/fuzz.log |
  grep -E "^#[0-9]+ +(DONE|pulse)|stat::|ERROR|SUMMARY|crash-|Test unit written" || true
# the HTTP parser: inputs up to 256 KiB, so trailers and headers can pass every limit
bash tests/fuzz/http_seeds.sh build-fuzz/corpus-http
ASAN_OPTIONS=detect_leaks=1 build-fuzz/tests/fuzz/regimemap_fuzz_http build-fuzz/corpus-http \
  -max_total_time=$((minutes * 60)) -max_len=262144 -timeout=10 -rss_limit_mb=2048 \
  -artifact_prefix=build-fuzz/crashes/ -print_final_stats=1 2>&1 | tee build-fuzz/fuzz-http.log |
  grep -E "^#[0-9]+ +(DONE|pulse)|stat::|ERROR|SUMMARY|crash-|Test unit written" || true
echo "crashes: $(find build-fuzz/crashes -type f | wc -l) (build-fuzz/crashes/); logs build-fuzz/fuzz*.log"
