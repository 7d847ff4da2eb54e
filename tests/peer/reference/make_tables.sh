#!/bin/bash
# The peer table of docs/PEER.md: every case of cases/master_main.json (and the diagnostic runs
# of cases/master_diag.json) in both codes, then the tables. Runs that WORK already holds are
# reused; from nothing it takes about 3 h on 2 cores (two of these at once, one per core).
#   tests/peer/reference/make_tables.sh [WORK]      (from the repository root, after a build)
set -euo pipefail
cd "$(dirname "$0")/../../.."
WORK=${1:-/tmp/regimemap-peer}
R=tests/peer/reference
mkdir -p "$WORK"
for t in main diag; do
  out=$R/lammps_$([[ $t == main ]] && echo table || echo diagnostics)
  rm -f "$out.jsonl"
  /usr/bin/python3 tests/peer/lammps_peer.py table --regimemap build/regimemap \
    --cases $R/cases/master_$t.json --workdir "$WORK/runs" --out "$out.jsonl" --markdown "$out.md"
done
