#!/usr/bin/env bash
# CPU-time A/B/C rounds (issue 34): per round each build in rotating order, hertz then linear
rounds=$1 out=$2
names=(ae5c4be fix 96e031d)
for r in $(seq 1 $rounds); do
  for s in 0 1 2; do
    q=$(((s + r - 1) % 3)); n=${names[$q]}
    for law in hertz linear; do
      if [[ $n == 96e031d ]]; then line=$(/tmp/cpu/cpu_96-96e031d $law 8000 1500 6000)
      else line=$(/tmp/cpu/cpu_cell-$n $law 8000 1500 3); fi
      echo "{\"round\":$r,\"build\":\"$n\",\"load1\":$(cut -d' ' -f1 /proc/loadavg),\"result\":$line}" >> $out
    done
  done
done
