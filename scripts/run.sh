#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the regime-map service on
# http://127.0.0.1:8080 with an embedded SQLite database (data/regimemap.sqlite), HDF5 run
# files under data/runs and one local worker process per core. Extra arguments go to
# `regimemap serve` (e.g. --port 9000 --workers 1). Stop it with Ctrl-C (SIGINT): running runs
# are handed back to the queue and resume at the next start.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p data
# the defaults (host, port, database, results folder) are serve's own, so any of them can be
# given here once (scripts/run.sh --port 9000)
exec build/regimemap serve "$@"
