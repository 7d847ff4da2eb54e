#!/usr/bin/env bash
# A/B benchmark of two regimemap builds on the same steady-shear cases (issue 17: fewer
# compiled force loops, the harness moved to bench/). The builds alternate which
# goes first from round to round, so a slow spell of the shared VM falls on both alike; each
# measurement is appended to OUT as it is taken.
# Usage: bench/ab_builds.sh BEFORE_BIN AFTER_BIN ROUNDS OUT.jsonl
set -euo pipefail
before=$1 after=$2 rounds=$3 out=$4
: >"$out"
for r in $(seq 1 "$rounds"); do
  if ((r % 2)); then order="before after"; else order="after before"; fi
  for which in $order; do
    bin=$before
    [[ $which == after ]] && bin=$after
    for law in linear hertz; do
      line=$("$bin" bench --particles 8000 --law "$law" --nu 0.6 --threads 1 --steps 1200 2>/dev/null)
      echo "{\"round\":$r,\"build\":\"$which\",\"result\":$line}" >>"$out"
    done
    # a run with one of the rare slots on (cohesion; rolling then rides along at zero):
    # a whole point run, its own particle-steps per second
    line=$("$bin" point --nu 0.6 --kstar 1e5 --mu 0.5 --eps 0.7 --particles 8000 --threads 1 \
      --cohesion constant --cohesion-force 0.0005 --growth-strain 1 --max-strain 1 --min-blocks 4 \
      --quiet 2>/dev/null | /usr/bin/python3 -c 'import json,sys; j=json.load(sys.stdin);
print(json.dumps({"law": "linear+cohesion", "ns_per_particle_step": 1e9 / j["particle_steps_per_second"],
                  "ns_per_particle_step_best": 1e9 / j["particle_steps_per_second"]}))')
    echo "{\"round\":$r,\"build\":\"$which\",\"result\":$line}" >>"$out"
  done
done
