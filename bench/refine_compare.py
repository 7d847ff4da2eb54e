#!/usr/bin/env python3
"""Compares a refined map with the uniform grid of the same resolution (bench/refine_map.sh).

usage: refine_compare.py OUT REFINED_WALL_S UNIFORM_WALL_S
Reads OUT/refined.json, OUT/uniform.json and the run summaries in OUT/cache-*/; writes
OUT/summary.json and OUT/summary.md (and prints the latter).
"""
import glob
import json
import math
import os
import sys


def load(path):
    with open(path) as f:
        return json.load(f)


def run_seconds(cache):
    """Summed wall time of the runs in a cache, and their engine versions."""
    total, versions, n = 0.0, set(), 0
    for f in glob.glob(os.path.join(cache, "*.json")):
        s = load(f)
        total += s.get("wall_seconds") or 0
        versions.add(s.get("engine_version"))
        n += 1
    return total, sorted(v for v in versions if v), n


def crossings(m):
    """{(row value, pair): [(lo k*, hi k*), ...]} of the boundary crossings along k*."""
    out = {}
    for b in m["boundaries"]:
        pair = tuple(b["regimes"])
        for line in b["brackets"]:
            for br in line:
                if br and br["along"] == "kstar":
                    out.setdefault((br["lo"][0], pair), []).append((br["lo"][1], br["hi"][1]))
    return out


def main():
    out, wall_refined, wall_uniform = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    refined, uniform = load(os.path.join(out, "refined.json")), load(os.path.join(out, "uniform.json"))
    sec_r, ver_r, n_r = run_seconds(os.path.join(out, "cache-refined"))
    sec_u, ver_u, n_u = run_seconds(os.path.join(out, "cache-uniform"))
    cr, cu = crossings(refined), crossings(uniform)
    widths = [math.log10(hi / lo) for v in cr.values() for lo, hi in v]
    # a refined crossing whose bracket is the uniform grid's ("same"), or shares an end with one
    # of its brackets ("adjacent": one fine step apart); uniform crossings with neither near them
    # are the ones refinement did not look for
    eq = lambda u, v: abs(math.log10(u / v)) < 1e-9
    same = overlap = missed = 0
    rows = []
    for key in sorted(set(cr) | set(cu), key=lambda k: (k[0], k[1])):
        a, b = sorted(cr.get(key, [])), sorted(cu.get(key, []))
        for x in a:
            if any(eq(x[0], y[0]) and eq(x[1], y[1]) for y in b):
                same += 1
            elif any(eq(x[0], y[1]) or eq(x[1], y[0]) for y in b):
                overlap += 1
        for y in b:
            if not any((eq(x[0], y[0]) and eq(x[1], y[1])) or eq(x[0], y[1]) or eq(x[1], y[0]) for x in a):
                missed += 1
        rows.append({"nu": key[0], "regimes": list(key[1]),
                     "refined": [[lo, hi] for lo, hi in a], "uniform": [[lo, hi] for lo, hi in b]})
    n_refined_pts = len(refined["points"]) + len(refined.get("refined", []))
    summary = {
        "refined": {"points": n_refined_pts, "midpoints": len(refined.get("refined", [])),
                    "runs_executed": refined["batch"]["executed"], "runs_in_cache": n_r,
                    "wall_seconds": wall_refined, "run_seconds_summed": sec_r,
                    "crossings": sum(len(v) for v in cr.values()),
                    "bracket_decades_max": max(widths) if widths else None,
                    "bracket_decades_min": min(widths) if widths else None},
        "uniform": {"points": len(uniform["points"]), "runs_executed": uniform["batch"]["executed"],
                    "runs_in_cache": n_u, "wall_seconds": wall_uniform, "run_seconds_summed": sec_u,
                    "crossings": sum(len(v) for v in cu.values())},
        "brackets_identical": same, "brackets_adjacent": overlap, "uniform_crossings_not_found": missed,
        "engine_versions": sorted(set(ver_r) | set(ver_u)),
        "crossings_by_row": rows,
    }
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    r, u = summary["refined"], summary["uniform"]
    md = [
        "# Locating the boundaries of a 5 x 9 map: refinement against a uniform grid",
        "",
        open(os.path.join(out, "command.txt")).read().strip().replace("\n", "  \n"),
        "",
        f"engine: {', '.join(summary['engine_versions'])}",
        "",
        "| | points | runs executed | wall time (s) | run time summed (s) | crossings along k* |",
        "|---|---|---|---|---|---|",
        f"| refined (9 columns, 2 levels) | {r['points']} ({r['midpoints']} midpoints) | {r['runs_executed']} | "
        f"{r['wall_seconds']:.0f} | {r['run_seconds_summed']:.0f} | {r['crossings']} |",
        f"| uniform (33 columns) | {u['points']} | {u['runs_executed']} | {u['wall_seconds']:.0f} | "
        f"{u['run_seconds_summed']:.0f} | {u['crossings']} |",
        "",
        f"Ratio uniform / refined: runs {u['runs_executed'] / max(1, r['runs_executed']):.2f}, "
        f"wall time {u['wall_seconds'] / max(1e-9, r['wall_seconds']):.2f}.",
        "",
        f"Refined brackets along k*: {r['bracket_decades_min']:.3f} to {r['bracket_decades_max']:.3f} decade "
        "(a bracket wider than 0.125 is one whose midpoint failed, or one not between the grid's disagreeing neighbours).",
        f"Of the refined map's {r['crossings']} crossings, {same} have the uniform grid's bracket exactly and "
        f"{overlap} more lie one fine step (0.125 decade) from one of its brackets. {missed} of the uniform "
        f"grid's {u['crossings']} crossings have no refined crossing at or next to them: refinement looks only "
        "between grid points that disagree, so a boundary that crosses a row twice within one grid step, or "
        "flickers between two classes near a threshold, is not searched for.",
        "",
        "| nu | regimes | refined brackets (k*) | uniform brackets (k*) |",
        "|---|---|---|---|",
    ]
    fmt = lambda bs: "; ".join(f"{lo:.4g}-{hi:.4g}" for lo, hi in bs) or "-"
    for row in rows:
        md.append(f"| {row['nu']} | {' / '.join(row['regimes'])} | {fmt(row['refined'])} | {fmt(row['uniform'])} |")
    text = "\n".join(md) + "\n"
    with open(os.path.join(out, "summary.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
