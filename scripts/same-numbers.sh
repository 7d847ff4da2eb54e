#!/usr/bin/env bash
# Does the working tree compute the same numbers as REF? Builds REF (a git worktree) and the
# working tree with -ffp-contract=off (the default since 20 loops; refs older than that need it
# passed) into WORK, runs the same points (every contact slot,
# two threads, stress mode) with both, and compares their summaries field by field
# (scripts/same_numbers.py). For refactors of the engine: "the numbers are identical".
# Usage: scripts/same-numbers.sh REF [WORK=/tmp/regimemap-same-numbers]
set -euo pipefail
cd "$(dirname "$0")/.."
ref=$1
work=${2:-/tmp/regimemap-same-numbers}
mkdir -p "$work"
rm -rf "$work/ref"
git worktree add -f --detach "$work/ref" "$ref" >/dev/null
trap 'git worktree remove --force "$work/ref"' EXIT
for side in ref tree; do
  src=$PWD
  [[ $side == ref ]] && src=$work/ref
  cmake -S "$src" -B "$work/build-$side" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_CXX_FLAGS=-ffp-contract=off >/dev/null
  cmake --build "$work/build-$side" -j"$(nproc)" --target regimemap 2>&1 | grep -E "error" || true
done
/usr/bin/python3 scripts/same_numbers.py "$work/build-ref/regimemap" "$work/build-tree/regimemap"
