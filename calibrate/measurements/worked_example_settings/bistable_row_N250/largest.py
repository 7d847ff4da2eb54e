#!/usr/bin/env python3
"""The base and candidate fits' evaluations with chi2 above 500, from each *_evaluations.jsonl
here: the rows of their two largest |z|, those z, the third |z| and the chi2 without the two."""
import glob
import json
import os

here = os.path.dirname(os.path.abspath(__file__))
for f in sorted(glob.glob(os.path.join(here, "*_evaluations.jsonl"))):
    evals = [json.loads(line) for line in open(f)]
    print(os.path.basename(f), len(evals), "evaluations")
    for e in evals:
        if not e["ok"] or e["chi2"] is None or e["phase"] not in ("base fit", "candidate fits"):
            continue
        if e["chi2"] <= 500:
            continue
        big = e["largest_residuals"]
        z = [abs(b["z"]) for b in big]
        print("  %-24s chi2 %7.1f  lines %s  z %.1f %.1f  third z %.1f  chi2 without the two %.1f"
              % (e["model"], e["chi2"], [b["line"] for b in big[:2]], z[0], z[1], z[2],
                 e["chi2"] - z[0] ** 2 - z[1] ** 2))
