#!/usr/bin/env python3
"""Paired ratios of ab3.sh output for two of its builds (bench/ab_builds.py's method): per law,
AFTER/BEFORE of the median-block ns per particle-step in each round, the median over rounds and
the mean with a Student-t 95% interval. Usage: analyse.py OUT.jsonl BEFORE AFTER"""
import json, statistics, sys
from math import sqrt

T95 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45, 7: 2.36, 8: 2.31, 9: 2.26, 10: 2.23}
path, before, after = sys.argv[1:4]
rows = [json.loads(l) for l in open(path) if l.strip()]
out = {}
for law in sorted({r["result"]["law"] for r in rows}):
    for metric in ("ns_per_particle_step", "ns_per_particle_step_best"):
        by_round = {}
        for r in rows:
            if r["result"]["law"] == law and r["build"] in (before, after):
                by_round.setdefault(r["round"], {})[r["build"]] = r["result"][metric]
        pairs = [v for v in by_round.values() if len(v) == 2]
        ratios = [v[after] / v[before] for v in pairs]
        n = len(ratios)
        mean = statistics.mean(ratios)
        half = T95.get(n - 1, 2.0) * statistics.stdev(ratios) / sqrt(n) if n > 1 else float("nan")
        out[f"{law} {metric}"] = {
            "rounds": n,
            f"{before}_median": round(statistics.median(v[before] for v in pairs), 2),
            f"{after}_median": round(statistics.median(v[after] for v in pairs), 2),
            f"{before}_range": [round(min(v[before] for v in pairs), 1), round(max(v[before] for v in pairs), 1)],
            f"{after}_range": [round(min(v[after] for v in pairs), 1), round(max(v[after] for v in pairs), 1)],
            "ratio_median": round(statistics.median(ratios), 4), "ratio_mean": round(mean, 4),
            "ratio_mean_ci95": [round(mean - half, 4), round(mean + half, 4)],
            "ratios": [round(x, 4) for x in ratios]}
print(json.dumps(out, indent=1))
