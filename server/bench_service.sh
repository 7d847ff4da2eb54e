#!/usr/bin/env bash
# Service benchmark (issue 5; not a test): cached POST /points, GET /points/{id} and
# GET /runs/{key} from keep-alive clients while 2 workers are busy with a map.
# Usage: server/bench_service.sh BUILD_DIR [seconds=5] [clients=4]
set -euo pipefail
build=${1:?build dir}; secs=${2:-5}; clients=${3:-4}
dir=$(mktemp -d); trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; rm -rf "$dir"' EXIT
"$build/regimemap" serve --port 0 --workers 2 --db "$dir/db.sqlite" --results "$dir/runs" \
  >"$dir/out" 2>"$dir/log" &
pid=$!
for _ in $(seq 100); do grep -q listening "$dir/out" 2>/dev/null && break; sleep 0.1; done
url=$(grep -o 'http://[0-9.]*:[0-9]*' "$dir/out")
point='{"nu":0.55,"kstar":1000,"mu":0.5,"eps":0.7,"particles":100,"max_strain":2,"growth_strain":0.5,"min_blocks":4}'
curl -s -XPOST "$url/api/v1/points" -H 'content-type: application/json' -d "$point" >/dev/null
for _ in $(seq 300); do
  [[ $(curl -s -o /dev/null -w '%{http_code}' -XPOST "$url/api/v1/points" -H 'content-type: application/json' -d "$point") == 200 ]] && break
  sleep 0.2
done
# keep both workers busy: a map of larger runs
curl -s -XPOST "$url/api/v1/maps" -H 'content-type: application/json' -d '{"nu":[0.5,0.6],"kstar":{"min":1e4,"max":1e6,"count":5},"mu":0.5,"eps":0.7,"particles":2000,"max_strain":50}' >/dev/null
sleep 1
"$build/tests/server/regimemap_service_load" "$url" "$point" "$secs" "$clients"
