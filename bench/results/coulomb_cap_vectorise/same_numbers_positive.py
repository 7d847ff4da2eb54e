import json, subprocess, sys
a, b = sys.argv[1], sys.argv[2]
skip = {"engine_version", "key", "wall_seconds", "particle_steps_per_second"}
def flat(x, p=""):
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            if k not in skip: out.update(flat(v, p + "/" + k))
        return out
    return {p: x}
base = "--nu 0.58 --kstar 1e4 --mu 0.5 --eps 0.7 --particles 300 --max-strain 6 --threads 1 --quiet --coulomb-cap positive".split()
bad = 0
for c in ["", "--law hertz", "--law hertz --friction load_dependent --friction-alpha 0.8 --friction-fref 0.002"]:
    args = base + c.split()
    ra = flat(json.loads(subprocess.run([a, "point"] + args, capture_output=True, text=True).stdout))
    rb = flat(json.loads(subprocess.run([b, "point"] + args, capture_output=True, text=True).stdout))
    diff = [k for k in sorted(set(ra) | set(rb)) if ra.get(k) != rb.get(k)]
    print(("same      " if not diff else "DIFFERENT ") + "--coulomb-cap positive " + c, len(ra), "fields",
          "" if not diff else f"{len(diff)} fields differ, e.g. {diff[0]}")
    bad += bool(diff)
sys.exit(1 if bad else 0)
