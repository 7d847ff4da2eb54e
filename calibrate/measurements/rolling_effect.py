#!/usr/bin/env python3
# How much a rolling resistance (constant_torque, M = mu_r R* F_n) moves the stresses at the 12
# rows of tests/test_calibration_power.cpp (soft linear spheres, mu 0.5, eps 0.7, sizes +-10%;
# k* 1e4, 2500, 625 = 10, 20, 40 /s; nu 0.50-0.63), at N 500 and 2 seeds per row and mu_r, as
# the power set's data are made. Run from the repository root after scripts/build.sh:
#   python3 calibrate/measurements/rolling_effect.py [mu_r ...]   (default 0.05 0.1)
# Prints each row's change of ln tau_xy and ln tau_yy and the RMS over the rows; progress as it
# goes, so a run cut short keeps its lines.
import json, subprocess, itertools, math, statistics as st, os, sys
from concurrent.futures import ThreadPoolExecutor
B = os.environ.get("REGIMEMAP", "build/regimemap")
def run(a):
    o = subprocess.run([B, "point", "--mode", "volume", "--quiet", "--target-se", "0.03",
                        "--max-strain", "20", "--mu", "0.5", "--eps", "0.7", "--law", "linear",
                        "--particles", "500", "--polydispersity", "0.1", "--threads", "1"] + a,
                       capture_output=True, text=True)
    return json.loads(o.stdout)
ks = ["1e4", "2500", "625"]; nus = ["0.50", "0.56", "0.60", "0.63"]; seeds = ["91", "92"]
mus = sys.argv[1:] or ["0.05", "0.1"]
jobs = [(k, n, s, m) for k, n, s, m in itertools.product(ks, nus, seeds, ["0"] + mus)]
def one(j):
    k, n, s, m = j
    extra = ["--rolling", "constant_torque", "--rolling-mu", m] if m != "0" else []
    return run(["--kstar", k, "--nu", n, "--seed", s] + extra)
with ThreadPoolExecutor(2) as ex:
    res = dict(zip(jobs, ex.map(one, jobs)))
allr = {m: [] for m in mus}
for k, n in itertools.product(ks, nus):
    line = f"k* {k:>5} nu {n}:"
    for q in ["xy", "yy"]:
        base = [math.log(res[(k, n, s, "0")]["stress"][q]) for s in seeds]
        for m in mus:
            d = [math.log(res[(k, n, s, m)]["stress"][q]) for s in seeds]
            diff = st.mean(d) - st.mean(base)
            line += f" {q} mu_r {m}: {diff:+.3f}"
            if q == "xy": allr[m].append(diff)
    print(line, flush=True)
for m, v in allr.items():
    print(f"mu_r {m}: tau_xy changes by {100*(math.exp(min(v))-1):+.1f}% to {100*(math.exp(max(v))-1):+.1f}% "
          f"(RMS ln change {math.sqrt(sum(x*x for x in v)/len(v)):.3f}) over the 12 rows", flush=True)
