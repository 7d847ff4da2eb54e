#!/usr/bin/env python3
"""The 12 settings' verdicts from the reports the long test wrote (build/test-artifacts/
calibration/example_N*_seed*_strain*/report.json, or DIR/reports/ given as the argument): alpha
and its s.e., runs, the rows raised after the error model (where and how), and the runs that
took."""
import glob
import json
import os
import sys

root = sys.argv[1] if len(sys.argv) > 1 else "build/test-artifacts/calibration"
order = [(n, s, m) for n in (200, 250, 500) for (s, m) in ((1, 20), (2, 20), (1, 30), (2, 30))]
print("| setting | N | seed | max strain | effect | alpha (truth 0.25) | |alpha-0.25|/se | runs "
      "| raised after the error model (line: where) | their runs |")
print("|---|---|---|---|---|---|---|---|---|---|")
for i, (n, s, m) in enumerate(order):
    name = "example_N%d_seed%d_strain%d" % (n, s, m)
    path = os.path.join(root, name, "report.json")
    if not os.path.exists(path):
        path = os.path.join(root, name + ".json")
    if not os.path.exists(path):
        print("| %d | %d | %d | %d | not run | | | | | |" % (i, n, s, m))
        continue
    r = json.load(open(path))
    a = r.get("parameters", {}).get("alpha", {})
    alpha = "%.3f ± %.3f" % (a["value"], a["se"]) if a.get("se") else "–"
    z = "%.2f" % (abs(a["value"] - 0.25) / a["se"]) if a.get("se") else "–"
    raised = []
    for x in r["replicate"].get("rows_raised_after_it", []):
        where = "trial" if "trial" in x.get("seen", "") else "pair"
        tag = "%s: %s of %s" % (",".join(map(str, x.get("lines", []))), where, x.get("model"))
        if "failure" in x:
            tag += " (not raised: %s)" % x["failure"]
        raised.append(tag)
    rr = r.get("runs_by_phase", {}).get("error model (rows raised after it)", 0)
    print("| %d | %d | %d | %d | %s | %s | %s | %d | %s | %d |" % (
        i, n, s, m, r.get("effect") or "none", alpha, z, r["runs"], "; ".join(raised) or "–", rr))
