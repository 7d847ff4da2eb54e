#!/usr/bin/env python3
"""Compare two maps of bench/time_to_map.sh point by point: regime, slope and its error.

    bench/time_to_map_compare.py OUT A B   (OUT/A.json against OUT/B.json)
"""
import json
import math
import sys

out, a, b = sys.argv[1:4]
ma = json.load(open(f"{out}/{a}.json"))
mb = json.load(open(f"{out}/{b}.json"))
pa = {(p["row"], p["column"]): p for p in ma["points"]}
pb = {(p["row"], p["column"]): p for p in mb["points"]}
same = 0
z = []
differ = []
for key in sorted(pa):
    x, y = pa[key], pb.get(key)
    if y is None:
        differ.append((key, x["regime"], "missing"))
        continue
    if x["regime"] == y["regime"]:
        same += 1
    else:
        differ.append((key, x["regime"], y["regime"], x["reason"], y["reason"]))
    ex, ey = x["evidence"], y["evidence"]
    if all(k in e and e[k] is not None for e in (ex, ey) for k in ("slope", "slope_se")):
        z.append((ex["slope"] - ey["slope"]) / math.hypot(ex["slope_se"], ey["slope_se"]))
print(f"points: {len(pa)}; same regime: {same}")
if z:
    zs = sorted(z)
    print(f"slope difference / combined s.e. over {len(z)} points: mean {sum(z) / len(z):+.2f}, "
          f"median {zs[len(zs) // 2]:+.2f}, |z| > 2 at {sum(abs(v) > 2 for v in z)}, "
          f"positive {sum(v > 0 for v in z)}")
for d in differ:
    print("differs:", *d)
