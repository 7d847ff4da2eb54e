#!/usr/bin/env python3
"""Checks the layout of a regimemap HDF5 run file (io/run_file.hpp) with h5py.

Usage: python3 tests/check_run_file.py FILE.h5
Exits 0 and prints "ok" when the layout matches, else prints every problem found and exits 1.
"""
import json
import os
import sys
import xml.etree.ElementTree as ET

try:
    import h5py
except ImportError:  # e.g. a pyenv python3 ahead of Debian's python3-h5py on PATH
    sys.exit(f"check_run_file.py: h5py is not importable by {sys.executable}; "
             "run it with a python3 that has h5py (Debian: /usr/bin/python3)")


def text(value):
    """An h5py string attribute as str (fixed-length ones come back as bytes)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if hasattr(value, "tobytes") and getattr(value, "dtype", None) is not None and value.dtype.kind == "S":
        return value.tobytes().decode("utf-8").rstrip("\0")
    return str(value)


def check(path):
    problems = []

    def need(ok, message):
        if not ok:
            problems.append(message)
        return ok

    with h5py.File(path, "r") as f:
        need(text(f.attrs.get("created_by", b"")) == "regimemap", "root attr created_by != regimemap")
        need("engine_version" in f.attrs, "root attr engine_version missing")

        # H5MD 1.1 metadata
        if need("h5md" in f, "/h5md missing"):
            h5md = f["h5md"]
            need(list(h5md.attrs.get("version", [])) == [1, 1], "/h5md attr version != [1, 1]")
            for sub in ("author", "creator"):
                need(sub in h5md and "name" in h5md[sub].attrs, f"/h5md/{sub} attr name missing")
            if "creator" in h5md:
                need("version" in h5md["creator"].attrs, "/h5md/creator attr version missing")

        # parameters
        if need("parameters" in f, "/parameters missing"):
            p = f["parameters"].attrs
            try:
                json.loads(text(p["json"]))
            except (KeyError, ValueError) as e:
                problems.append(f"/parameters attr json does not parse: {e}")
            for key in ("mode", "nu", "tstar", "kstar", "mu", "eps", "law", "exponent", "kt_ratio",
                        "particles", "seed", "target_se", "max_strain", "polydispersity",
                        "dt_fraction"):
                need(key in p, f"/parameters attr {key} missing")

        # time series
        if need("timeseries" in f, "/timeseries missing"):
            ts = f["timeseries"]
            need("stress_yy" in ts, "/timeseries/stress_yy missing")
            need("steady_start_row" in ts.attrs, "/timeseries attr steady_start_row missing")
            for name, ds in ts.items():
                need(isinstance(ds, h5py.Dataset) and ds.ndim == 1 and ds.dtype == "f8",
                     f"/timeseries/{name} is not a 1-D double dataset")

        # summary
        if need("summary" in f, "/summary missing"):
            s = f["summary"]
            try:
                summary = json.loads(text(s.attrs["json"]))
                need(isinstance(summary, dict), "/summary attr json is not an object")
            except (KeyError, ValueError) as e:
                problems.append(f"/summary attr json does not parse: {e}")
            for key in ("status", "reason"):
                need(key in s.attrs, f"/summary attr {key} missing")
            names = ["stress_" + c + se for c in ("yy", "xy", "xx", "zz", "yx") for se in ("", "_se")]
            names += ["stress_ratio", "coordination", "contact_time_ratio", "granular_temperature",
                      "overlap_mean", "overlap_max", "sliding_fraction", "strain",
                      "transient_strain"]
            for name in names:
                need(name in s and s[name].shape == (), f"/summary/{name} is not a scalar dataset")

        # particles (H5MD time-dependent elements, one frame)
        n = None
        if need("particles/all" in f, "/particles/all missing"):
            a = f["particles/all"]
            if need("position/value" in a, "/particles/all/position/value missing"):
                shape = a["position/value"].shape
                if need(len(shape) == 3 and shape[0] == 1 and shape[2] == 3,
                        f"/particles/all/position/value shape {shape} is not (1, N, 3)"):
                    n = shape[1]
            if n is not None:
                for name, shape in (("position", (1, n, 3)), ("velocity", (1, n, 3)),
                                    ("angular_velocity", (1, n, 3)), ("diameter", (1, n)),
                                    ("id", (1, n))):
                    if not need(name in a, f"/particles/all/{name} missing"):
                        continue
                    g = a[name]
                    need("value" in g and g["value"].shape == shape,
                         f"/particles/all/{name}/value shape is not {shape}")
                    need("step" in g and g["step"].shape == (1,) and g["step"].dtype.kind == "i",
                         f"/particles/all/{name}/step is not an integer dataset of length 1")
                    need("time" in g and g["time"].shape == (1,) and g["time"].dtype == "f8",
                         f"/particles/all/{name}/time is not a double dataset of length 1")
                if "id" in a and "value" in a["id"]:
                    need(a["id/value"].dtype.kind == "i", "/particles/all/id/value is not integer")
            if need("box" in a, "/particles/all/box missing"):
                box = a["box"]
                need(int(box.attrs.get("dimension", 0)) == 3, "/particles/all/box attr dimension != 3")
                boundary = [text(b) for b in box.attrs.get("boundary", [])]
                need(boundary == ["periodic"] * 3, f"box attr boundary {boundary} != periodic x3")
                if need("edges" in box and box["edges"].shape == (3, 3),
                        "/particles/all/box/edges shape is not (3, 3)"):
                    e = box["edges"][()]
                    need(e[0, 1] == 0 and e[0, 2] == 0 and e[1, 2] == 0 and e[2, 0] == 0
                         and e[2, 1] == 0, f"box edges are not rows a=(lx,0,0) b=(tilt,ly,0) "
                         f"c=(0,0,lz): {e.tolist()}")
                    need("lees_edwards_offset" in box.attrs
                         and box.attrs["lees_edwards_offset"] == e[1, 0],
                         "box attr lees_edwards_offset != edges[1, 0] (the tilt)")

    # XDMF sidecar: parses, references this file by basename
    xdmf = path + ".xdmf"
    if need(os.path.exists(xdmf), f"XDMF sidecar {xdmf} missing"):
        try:
            root = ET.parse(xdmf).getroot()
            refs = [d.text.strip() for d in root.iter("DataItem")
                    if d.get("Format") == "HDF" and d.text]
            base = os.path.basename(path)
            for element in ("position", "velocity", "angular_velocity", "diameter", "id"):
                need(f"{base}:/particles/all/{element}/value" in refs,
                     f"XDMF does not reference {base}:/particles/all/{element}/value")
            topo = root.find("./Domain/Grid/Topology")
            need(topo is not None and topo.get("TopologyType") == "Polyvertex"
                 and (n is None or topo.get("NumberOfElements") == str(n)),
                 "XDMF topology is not Polyvertex of N points")
        except ET.ParseError as e:
            problems.append(f"XDMF sidecar does not parse: {e}")
    return problems


def main():
    if len(sys.argv) != 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    path = sys.argv[1]
    try:
        problems = check(path)
    except (OSError, KeyError) as e:
        problems = [f"cannot read: {e}"]
    if problems:
        for p in problems:
            print(f"{path}: {p}", file=sys.stderr)
        return 1
    print(f"{path}: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
