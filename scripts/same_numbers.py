#!/usr/bin/env python3
"""Same numbers from two builds: runs the same points with both and compares every summary
field (the engine version, key and timings aside). Build both with -ffp-contract=off
(scripts/same-numbers.sh does): with the default contraction the compiler fuses multiplies and
adds differently when unrelated code changes its inlining, so a pure refactor changes the last
digit, and shear flow, being chaotic, turns that into a different trajectory.
Usage: scripts/same_numbers.py BEFORE_BIN AFTER_BIN"""
import json, subprocess, sys
a, b = sys.argv[1], sys.argv[2]
base = "--nu 0.58 --kstar 1e4 --mu 0.5 --eps 0.7 --particles 300 --max-strain 6 --threads 1 --quiet".split()
cases = ["", "--law hertz", "--law power --exponent 1.3",
         "--friction load_dependent --friction-alpha 0.7 --friction-fref 0.002",
         "--cohesion constant --cohesion-force 0.001",
         "--rolling constant_torque --rolling-mu 0.05",
         "--law hertz --cohesion constant --cohesion-force 0.0005 --rolling constant_torque --rolling-mu 0.02",
         "--rolling constant_torque --rolling-mu 0",
         "--law hertz --friction load_dependent --friction-alpha 0.8 --cohesion constant --cohesion-force 0.0002",
         "--threads 2 --particles 3200 --max-strain 3",
         "--threads 2 --particles 3200 --max-strain 3 --rolling constant_torque --rolling-mu 0.05",
         "--mode stress --tstar 0.002 --law hertz"]
skip = {"engine_version", "key", "wall_seconds", "particle_steps_per_second"}
def flat(x, p=""):
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            if k not in skip: out.update(flat(v, p + "/" + k))
        return out
    return {p: x}
bad = 0
for c in cases:
    args = base + c.split()
    if "--mode" in c: args = [x for x in args if x not in ("--nu", "0.58")]
    if "--threads 2" in c:
        i = args.index("--threads"); del args[i:i + 2]
        i = args.index("--particles"); del args[i:i + 2]
        i = args.index("--max-strain"); del args[i:i + 2]
    ra = flat(json.loads(subprocess.run([a, "point"] + args, capture_output=True, text=True).stdout))
    rb = flat(json.loads(subprocess.run([b, "point"] + args, capture_output=True, text=True).stdout))
    diff = [k for k in sorted(set(ra) | set(rb)) if ra.get(k) != rb.get(k)]
    print(("same      " if not diff else "DIFFERENT ") + (c or "(defaults)"),
          "" if not diff else f"{len(diff)} fields, e.g. {diff[0]}: {ra.get(diff[0])} vs {rb.get(diff[0])}")
    bad += bool(diff)
sys.exit(1 if bad else 0)
