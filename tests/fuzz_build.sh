#!/usr/bin/env bash
# CTests fuzz_http_target_build and fuzz_targets_build: the libFuzzer targets must keep building
# (scripts/fuzz.sh broke once unseen: clang 14 rejected what GCC took). Configures
# BUILD_DIR/fuzz with clang and the fuzzer's sanitizers at -O0 (ccache when present, so a
# rebuild costs only what changed), builds WHICH and runs each target once over its seeds, the
# HTTP one also 10 s of fuzzing (issue 35's chunked-trailer attack is a seed). Exit 77
# (skipped) without clang++ and libFuzzer (scripts/install-deps.sh --test installs them).
# WHICH: http (the HTTP target alone, one file: label service) or all (both; the requests
# target compiles the engine, regime, calibrate, io and the store with the sanitizers, 14 min
# the first time on 2 busy cores: label long).
#   tests/fuzz_build.sh SOURCE_DIR BUILD_DIR [http|all]
set -euo pipefail
src="$1"
out="$2/fuzz"
which="${3:-all}"
targets=(regimemap_fuzz_http)
[[ "$which" == all ]] && targets+=(regimemap_fuzz_requests)
if ! command -v clang++ >/dev/null 2>&1 || ! compgen -G "/usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a" >/dev/null; then
  echo "skipped: clang++ or libFuzzer (libfuzzer-14-dev) missing"
  exit 77
fi
launcher=()
command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
# -O0, no debug info: this checks that the targets build and run; scripts/fuzz.sh fuzzes with
# an optimised build of its own (build-fuzz/)
CC=clang CXX=clang++ cmake -S "$src" -B "$out" -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O0 \
  -DREGIMEMAP_FUZZ=ON -DREGIMEMAP_NATIVE=OFF "${launcher[@]}" >"$out.configure.log" 2>&1 ||
  { cat "$out.configure.log"; exit 1; }
jobs="${REGIMEMAP_FUZZ_BUILD_JOBS:-2}"
if ! cmake --build "$out" -j"$jobs" --target "${targets[@]}" >"$out.build.log" 2>&1; then
  echo "a fuzz target did not build:"
  grep -E "error" -A3 "$out.build.log" | head -60
  exit 1
fi
seeds="$out/seeds"
rm -rf "$seeds"
bash "$src/tests/fuzz/http_seeds.sh" "$seeds/http"
mkdir -p "$seeds/requests" "$seeds/http-new"
printf '\x00{"mode":"volume","nu":0.55,"kstar":1000,"mu":0.5,"eps":0.7}' >"$seeds/requests/point"
{ printf '\x03'; cat "$src/examples/calibration/data.csv"; } >"$seeds/requests/csv"
export ASAN_OPTIONS=detect_leaks=1
if [[ "$which" == all ]]; then
  "$out/tests/fuzz/regimemap_fuzz_requests" -runs=0 "$seeds/requests" 2>&1 | tail -2
fi
"$out/tests/fuzz/regimemap_fuzz_http" -max_total_time=10 -max_len=200000 -timeout=10 \
  -artifact_prefix="$out/" "$seeds/http-new" "$seeds/http" 2>&1 | grep -E "DONE|ERROR|SUMMARY|deadly" || true
"$out/tests/fuzz/regimemap_fuzz_http" -runs=0 "$seeds/http" "$seeds/http-new" >/dev/null 2>&1 ||
  { echo "the HTTP fuzz target failed on its corpus"; exit 1; }
echo "fuzz targets build and pass their seeds"
