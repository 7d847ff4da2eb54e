#!/usr/bin/env python3
"""CPU-time rounds of rot.sh (issue 34): per law and build the median over rounds of cpu_ns
(ns of this thread's CPU time per particle-step), and for two builds the paired per-round ratio
AFTER/BEFORE with the mean and its Student-t 95% interval. Usage: analyse_cpu.py OUT.jsonl"""
import itertools, json, statistics, sys
from math import sqrt

T95 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45}
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
builds = list(dict.fromkeys(r["build"] for r in rows))
for law in ("hertz", "linear"):
    by = {}
    for r in rows:
        if r["result"]["law"] == law:
            by.setdefault(r["round"], {})[r["build"]] = r["result"]["cpu_ns"]
    for b in builds:
        v = [x[b] for x in by.values() if b in x]
        print(f"{law:6s} {b:8s} median {statistics.median(v):6.1f} ns  rounds {[round(x, 1) for x in v]}")
    for a, b in [("ae5c4be", "fix"), ("96e031d", "fix"), ("96e031d", "ae5c4be")]:
        rat = [x[b] / x[a] for x in by.values() if a in x and b in x]
        if len(rat) < 2: continue
        m = statistics.mean(rat)
        h = T95[len(rat) - 1] * statistics.stdev(rat) / sqrt(len(rat))
        print(f"{law:6s} {b}/{a}: mean {m:.3f} (95% {m - h:.3f}-{m + h:.3f}), per round {[round(x, 3) for x in rat]}")
