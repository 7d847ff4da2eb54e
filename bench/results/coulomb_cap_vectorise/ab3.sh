#!/usr/bin/env bash
# Three regimemap builds taking turns (issue 34): each round runs the command once per
# build, the order rotating from round to round, so a slow spell of the shared VM falls on all
# alike; each record is appended to OUT as it is taken (the ab_builds.sh format, "build" = NAME).
# Usage: ab3.sh ROUNDS OUT.jsonl NAME=BIN NAME=BIN NAME=BIN
set -euo pipefail
rounds=$1 out=$2
shift 2
names=() bins=()
for nb in "$@"; do names+=("${nb%%=*}"); bins+=("${nb#*=}"); done
nb=${#names[@]}
for r in $(seq 1 "$rounds"); do
  for s in $(seq 0 $((nb - 1))); do
    q=$(((s + r - 1) % nb))
    "${bins[$q]}" bench --particles 8000 --threads 1 --law hertz,linear --nu 0.6 --steps 1500 \
      2>/dev/null | while read -r line; do
      echo "{\"round\":$r,\"build\":\"${names[$q]}\",\"result\":$line}" >>"$out"
    done
  done
done
