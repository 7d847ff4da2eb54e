#!/usr/bin/env python3
"""Per row of the worked example: the ln sd of tau_yy and tau_xy between the run seeds at N 300
(seed_*.csv here), the run's own stated relative error, and where the committed data
(examples/calibration/data.csv, seed 77 of an older engine plus 0.04 lognormal noise) lie
against the seeds' mean in units of that spread."""
import csv
import glob
import math
import os
import statistics as st

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.join(here, "../../../..")


def rows(path):
    with open(path) as f:
        lines = [l for l in f if l.startswith("volume,")]
    out = []
    for r in csv.reader(lines):
        out.append({"nu": float(r[1]), "rate": float(r[3]), "yy": float(r[4]), "yy_u": float(r[5]),
                    "xy": float(r[6]), "xy_u": float(r[7])})
    return out


seeds = sorted(glob.glob(os.path.join(here, "seed_*.csv")))
runs = [rows(p) for p in seeds]
data = rows(os.path.join(root, "examples/calibration/data.csv"))
print(f"{len(seeds)} seeds; line = the row's line in data.csv (its 11th line is the first row)")
print("| line | nu | rate 1/s | ln sd tau_yy | ln sd tau_xy | run's own rel. s.e. (yy, xy) | data vs seeds' mean, in sd (yy, xy) |")
print("|---|---|---|---|---|---|---|")
for i, d in enumerate(data):
    vals = {q: [math.log(r[i][q]) for r in runs] for q in ("yy", "xy")}
    sd = {q: st.stdev(v) for q, v in vals.items()}
    mean = {q: st.mean(v) for q, v in vals.items()}
    own = {q: st.mean(r[i][q + "_u"] / r[i][q] for r in runs) for q in ("yy", "xy")}
    z = {q: (math.log(d[q]) - mean[q]) / sd[q] for q in ("yy", "xy")}
    print(f"| {11 + i} | {d['nu']} | {d['rate']:.0f} | {sd['yy']:.3f} | {sd['xy']:.3f} | "
          f"{own['yy']:.3f}, {own['xy']:.3f} | {z['yy']:+.1f}, {z['xy']:+.1f} |")
