#!/usr/bin/env python3
"""Paired comparison of bench/ab_builds.sh output: per law, the ratio after/before of the
median-block and best-block ns per particle-step in each round, with the median over rounds and
the mean with a Student-t 95% interval. Usage: bench/ab_builds.py OUT.jsonl"""
import json, statistics, sys
from math import sqrt

T95 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45, 7: 2.36, 8: 2.31, 9: 2.26,
       10: 2.23, 11: 2.20, 12: 2.18, 13: 2.16, 14: 2.14, 15: 2.13}
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
out = {}
for law in sorted({r["result"]["law"] for r in rows}):
    for metric in ("ns_per_particle_step", "ns_per_particle_step_best"):
        by_round = {}
        for r in rows:
            if r["result"]["law"] == law:
                by_round.setdefault(r["round"], {})[r["build"]] = r["result"][metric]
        ratios = [v["after"] / v["before"] for v in by_round.values() if len(v) == 2]
        n = len(ratios)
        mean = statistics.mean(ratios)
        half = T95.get(n - 1, 2.0) * statistics.stdev(ratios) / sqrt(n) if n > 1 else float("nan")
        before = statistics.median(v["before"] for v in by_round.values())
        after = statistics.median(v["after"] for v in by_round.values())
        out[f"{law} {metric}"] = {
            "rounds": n, "before_median": round(before, 2), "after_median": round(after, 2),
            "ratio_median": round(statistics.median(ratios), 4), "ratio_mean": round(mean, 4),
            "ratio_mean_ci95": [round(mean - half, 4), round(mean + half, 4)],
            "ratios": [round(x, 4) for x in ratios]}
print(json.dumps(out, indent=1))
