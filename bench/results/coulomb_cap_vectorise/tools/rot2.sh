#!/usr/bin/env bash
# the difference method for both (issue 34): fix and 96e031d taking turns, Hertz
rounds=$1 out=$2
for r in $(seq 1 $rounds); do
  if ((r % 2)); then order="fix 96e031d"; else order="96e031d fix"; fi
  for n in $order; do
    if [[ $n == 96e031d ]]; then line=$(/tmp/cpu/cpu_96-96e031d hertz 8000 1500 6000)
    else line=$(/tmp/cpu/cpu_diff-fix hertz 8000 1500 6000); fi
    echo "{\"round\":$r,\"build\":\"$n\",\"load1\":$(cut -d' ' -f1 /proc/loadavg),\"result\":$line}" >> $out
  done
done
