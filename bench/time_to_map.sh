#!/bin/bash
# Time to a map (issue 34 §4): the issue's map on this machine's cores from an empty cache,
# one build after another; wall time and the map's own summary go to OUT/BUILD.json, progress
# to OUT/BUILD.log as it runs (a long measurement must survive the session).
#
#   bench/time_to_map.sh OUT NAME=EXE [NAME=EXE ...]
#   env: MAP_ARGS (default: the issue's map)
set -euo pipefail
out=$1; shift
MAP_ARGS=${MAP_ARGS:---nu 0.5,0.55,0.58,0.6,0.62 --kstar 1e3:1e7:9 --particles 500}
mkdir -p "$out"
{
  echo "host: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
  echo "command: EXE map $MAP_ARGS --cache OUT/cache-NAME --out OUT/NAME.json (cache emptied first)"
} > "$out/command.txt"
for spec in "$@"; do
  name=${spec%%=*}; exe=${spec#*=}
  rm -rf "$out/cache-$name"
  echo "$name: $exe, started $(date -u +%FT%TZ), load $(cut -d" " -f1-3 /proc/loadavg)" >> "$out/command.txt"
  start=$(date +%s.%N)
  # shellcheck disable=SC2086
  "$exe" map $MAP_ARGS --cache "$out/cache-$name" --out "$out/$name.json" 2> "$out/$name.log"
  end=$(date +%s.%N)
  python3 -c "print('$name: wall %.1f s' % ($end - $start))" | tee -a "$out/command.txt"
done
