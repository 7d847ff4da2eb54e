#!/usr/bin/python3
"""Peer check: the same steady simple shear in regimemap and in LAMMPS.

One case = one set of run parameters. The driver runs `regimemap point`, writes a LAMMPS deck
from the same parameters (d = 1, rho = 1, gamma = 1; same N, nu, k*, mu, eps, kappa, time step),
runs `lmp`, and compares the steady tau_yy, tau_xy, Z and sliding fraction with their errors.

The LAMMPS side builds its own packing (nothing of the engine's state is passed over): random
sequential addition at nu0 = min(nu, 0.25), then one of two start-up protocols,
  grow-under-shear      particles grow to full size over the growth strain while sheared,
                        frictionless (the engine's protocol), then friction on;
  compress-then-shear   the box is compressed to nu without shear, frictionless, then sheared
                        with friction (the protocol of tests/peer/reference/peer_linear.json).
Contact laws, written in LAMMPS's own parameters:
  linear  pair gran/hooke/history Kn Kt gamma_n 0 mu 1: F_n = Kn delta + m_eff gamma_n v_n,
          gamma_n = alpha sqrt(k_n / m_eff) (our dashpot alpha sqrt(m_eff k_n)), Kt = kappa k_n,
          no tangential dashpot;
  hertz   pair granular hertz / damping tsuji / tangential mindlin: LAMMPS writes
          F_n = k a delta with a = sqrt(R* delta), R* = 1/4, so its k is 2 k_n; its tsuji alpha
          is a polynomial in the given "e", inverted here so that alpha equals the engine's
          (exact) alpha; Mindlin k_t a = kappa k_n delta^(1/2), so its k_t is kappa times its k.
Both cap the tangential force with mu times the total normal force: LAMMPS |F_n|, the engine
max(F_n, 0) by default (`--coulomb-cap abs` selects LAMMPS's choice, see docs/PEER.md).

Steady statistics, the same for both codes: the sampled series (every 0.01 strain; the engine's
from its HDF5 run file) from max(the engine's MSER cut, 3 strain) to the end, in 1-strain
blocks; mean and s.e. of the block means.

Usage:
  lammps_peer.py case --regimemap build/regimemap --law linear --nu 0.6 --kstar 1e5 \
      --particles 1000 --strain 12 --workdir DIR [--json OUT]
  lammps_peer.py table --regimemap build/regimemap --cases cases.json --workdir DIR \
      --out results.jsonl [--markdown table.md]
"""
import argparse
import json
import math
import os
import random
import subprocess
import sys
import time

LMP = os.environ.get("LMP", "lmp")


# ---------------------------------------------------------------- parameters

def tsuji_alpha_of_e(e):
    """LAMMPS's damping tsuji: the given coefficient e becomes this alpha."""
    return (1.2728 - 4.2783 * e + 11.087 * e ** 2 - 22.348 * e ** 3 + 27.467 * e ** 4
            - 18.022 * e ** 5 + 4.8218 * e ** 6)


def tsuji_e_for_alpha(alpha):
    """The e whose LAMMPS tsuji alpha is `alpha` (the polynomial falls monotonically on [0, 1])."""
    lo, hi = 0.0, 1.0
    if not (tsuji_alpha_of_e(hi) <= alpha <= tsuji_alpha_of_e(lo)):
        raise ValueError("alpha %g outside the tsuji polynomial's range" % alpha)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if tsuji_alpha_of_e(mid) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def box_edge(particles, nu):
    return (particles * math.pi / 6.0 / nu) ** (1.0 / 3.0)


# ---------------------------------------------------------------- the engine

def run_engine(exe, c, workdir):
    out = os.path.join(workdir, "engine.json")
    if os.path.exists(out) and os.path.exists(os.path.join(workdir, "engine.h5")):
        with open(out) as f:
            s = json.load(f)
        s["peer_series"] = engine_series(workdir)
        return s
    cmd = [exe, "point", "--mode", "volume", "--nu", repr(c["nu"]), "--kstar", repr(c["kstar"]),
           "--mu", repr(c["mu"]), "--eps", repr(c["eps"]), "--law", c["law"],
           "--particles", str(c["particles"]), "--seed", str(c["seed"]),
           "--threads", str(c.get("threads", 1)), "--target-se", "1e-6",
           "--max-strain", repr(c["strain"]), "--growth-strain", repr(c["growth_strain"]),
           "--out", os.path.join(workdir, "engine.h5"), "--quiet"]
    # the lever arm of the LAMMPS style the case runs against (docs/PEER.md): gran/hooke/history
    # takes the radius, pair granular the contact point (the engine's default)
    if c["law"] == "linear" and "--torque-arm" not in c.get("engine_args", []):
        cmd += ["--torque-arm", "radius"]
    cmd += c.get("engine_args", [])
    t0 = time.time()
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode not in (0, 3):
        raise RuntimeError("regimemap failed (%d): %s" % (res.returncode, res.stderr[-2000:]))
    s = json.loads(res.stdout)
    s["peer_wall_seconds"] = time.time() - t0
    s["peer_command"] = cmd
    with open(out, "w") as f:
        json.dump(s, f)
    s["peer_series"] = engine_series(workdir)
    return s


def engine_series(workdir):
    """The engine's sampled series (every 0.01 strain of the shear phase) from its run file, for
    statistics over the same window as LAMMPS's (the summary's own means start at its MSER cut)."""
    import h5py  # Debian's python3-h5py (scripts/install-deps.sh --test)
    with h5py.File(os.path.join(workdir, "engine.h5"), "r") as f:
        ts = f["timeseries"]
        return {"strain": ts["strain"][:].tolist(), "yy": ts["stress_yy"][:].tolist(),
                "xy": ts["stress_xy"][:].tolist(), "z": ts["coordination"][:].tolist(),
                "sliding": ts["sliding_fraction"][:].tolist()}


# ---------------------------------------------------------------- the LAMMPS deck

def random_packing(n, edge, seed):
    """Random sequential addition of n unit spheres in a cubic box of the given edge."""
    rng = random.Random(seed)
    nc = max(1, int(edge // 1.0))
    cell = edge / nc
    grid = {}
    pos = []
    tries = 0
    while len(pos) < n:
        tries += 1
        if tries > 2000 * n:
            raise RuntimeError("random sequential addition did not place %d spheres" % n)
        p = [rng.random() * edge for _ in range(3)]
        ci = [int(p[k] / cell) % nc for k in range(3)]
        ok = True
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    key = ((ci[0] + dx) % nc, (ci[1] + dy) % nc, (ci[2] + dz) % nc)
                    for q in grid.get(key, ()):
                        d2 = 0.0
                        for k in range(3):
                            d = p[k] - q[k]
                            d -= edge * round(d / edge)
                            d2 += d * d
                        if d2 < 1.0:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            grid.setdefault(tuple(ci), []).append(p)
            pos.append(p)
    return pos


def write_data(path, pos, edge, diameter):
    with open(path, "w") as f:
        f.write("regimemap peer start: random sequential addition\n\n")
        f.write("%d atoms\n1 atom types\n\n" % len(pos))
        f.write("0 %.17g xlo xhi\n0 %.17g ylo yhi\n0 %.17g zlo zhi\n0 0 0 xy xz yz\n\n"
                % (edge, edge, edge))
        f.write("Atoms # sphere\n\n")
        # density such that the mass is that of a unit sphere of density 1 at its final size
        rho = 1.0 / diameter ** 3
        for i, p in enumerate(pos):
            f.write("%d 1 %.17g %.17g %.17g %.17g %.17g\n" % (i + 1, diameter, rho, *p))


def pair_lines(c, summary, mu):
    """pair_style / pair_coeff for friction mu (0 during start-up)."""
    k = c["kstar"]
    alpha = summary["numerics"]["damping_alpha"]
    kappa = c.get("kt_ratio", 2.0 / 7.0)
    m_eff = math.pi / 12.0  # two unit spheres of density 1
    if c["law"] == "linear":
        gamma_n = alpha * math.sqrt(k / m_eff)
        return ["pair_style gran/hooke/history %.17g %.17g %.17g 0.0 %.17g 1"
                % (k, kappa * k, gamma_n, mu), "pair_coeff * *"]
    if c["law"] == "hertz":
        k_l = 2.0 * k  # F = k_l sqrt(R* delta) delta, R* = 1/4
        e_l = tsuji_e_for_alpha(alpha)
        return ["pair_style granular",
                "pair_coeff * * hertz %.17g %.17g damping tsuji tangential mindlin %.17g 0.0 %.17g"
                % (k_l, e_l, kappa * k_l, mu)]
    raise ValueError("law %s has no LAMMPS peer here" % c["law"])


def write_deck(path, c, summary, edge0, edge, protocol):
    dt = summary["numerics"]["dt"]
    sample = max(1, int(round(0.01 / dt)))  # every 0.01 strain (gamma = 1)
    growth_steps = int(math.ceil(c["growth_strain"] / dt))
    shear_steps = int(math.ceil(c["strain"] / dt))
    dump_every = max(1, int(round(0.5 / dt)))
    g0 = edge0 / edge  # the start-up's initial size relative to the final one
    lines = [
        "# regimemap peer deck: %s, generated by tests/peer/lammps_peer.py" % protocol,
        # (atom_style sphere 1: radii may change, which fix adapt needs for the growth)
        "units lj", "atom_style sphere 1" if protocol == "grow-under-shear" else "atom_style sphere",
        "atom_modify map array", "boundary p p p",
        "newton off", "comm_modify vel yes",
        "read_data start.data",
        "neighbor 0.1 bin", "neigh_modify delay 0 every 1 check yes",
        "timestep %.17g" % dt,
        "fix integ all nve/sphere",
        "compute tdef all temp/deform",
        "compute pdef all pressure tdef",
        "compute cn all contact/atom",
        "compute zavg all reduce ave c_cn",
    ]
    lines += pair_lines(c, summary, 0.0)
    if protocol == "grow-under-shear":
        # the box is final; spheres grow from g0 to 1 while the cell is sheared (remap v)
        lines += [
            "velocity all ramp vx 0.0 %.17g y 0.0 %.17g sum yes units box" % (edge, edge),
            "neighbor %.6g bin" % (0.1 + (1.0 - g0) + 0.05),
            "variable dia equal ramp(%.17g,1.0)" % g0,
            "fix grow all adapt 1 atom diameter v_dia reset no mass no",
            "fix shear all deform 1 xy erate 1.0 remap v flip yes",
            "thermo %d" % max(1, growth_steps // 10),
            "run %d" % growth_steps,
            "unfix grow",
            "neighbor 0.1 bin",
        ]
    else:
        # frictionless compression to the final box over the growth strain's time, no shear
        lines += [
            "fix comp all deform 1 x final 0 %.17g y final 0 %.17g z final 0 %.17g remap x"
            % (edge, edge, edge),
            "thermo %d" % max(1, growth_steps // 10),
            "run %d" % growth_steps,
            "unfix comp",
            "velocity all ramp vx 0.0 %.17g y 0.0 %.17g sum yes units box" % (edge, edge),
            "fix shear all deform 1 xy erate 1.0 remap v flip yes",
        ]
    lines += pair_lines(c, summary, c["mu"])
    lines += [
        "reset_timestep 0",
        "compute pl all pair/local force p4 cutoff radius",
        "dump pairs all local %d pairs.dump c_pl[1] c_pl[2]" % dump_every,
        "variable strain equal step*dt",
        "thermo_style custom step v_strain c_pdef[1] c_pdef[2] c_pdef[3] c_pdef[4] c_zavg",
        "thermo_modify norm no flush yes format float %.10g",
        "thermo %d" % sample,
        "run %d" % shear_steps,
    ]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def parse_thermo(log):
    """Rows of the last thermo block headed 'Step v_strain ...'."""
    rows, inside = [], False
    with open(log) as f:
        for line in f:
            w = line.split()
            if w[:2] == ["Step", "v_strain"]:
                inside, rows = True, []
                continue
            if inside:
                if w and w[0] == "Loop":
                    inside = False
                    continue
                try:
                    rows.append([float(x) for x in w])
                except ValueError:
                    pass
    return rows


def parse_pairs(path, mu):
    """Sliding fraction per dump: pairs whose tangential force is at the Coulomb limit.

    Within 2 %: the dump's normal force has its dashpot term from the end-of-step velocities,
    the cap was set from the half-step ones, so a sliding contact's |F_t| / mu |F_n| in the
    dump scatters about 1 (measured, Hertz nu 0.6: 7.7 % of the pairs at 1 - 1e-6, 22.9 % at
    0.99, 24.2 % at 0.98, 26.2 % at 0.95; the engine counts 24.2 % capped in the step)."""
    out = []
    with open(path) as f:
        lines = f.readlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: NUMBER OF ENTRIES"):
            n = int(lines[i + 1])
            while not lines[i].startswith("ITEM: ENTRIES"):
                i += 1
            slide = 0
            for row in lines[i + 1:i + 1 + n]:
                fn, ft = (float(x) for x in row.split()[:2])
                slide += ft >= 0.98 * mu * abs(fn) and ft > 0
            out.append(slide / n if n else 0.0)
            i += 1 + n
        else:
            i += 1
    return out


def run_lammps(c, summary, workdir, protocol):
    out = os.path.join(workdir, "lammps-%s.json" % protocol)
    if os.path.exists(out):
        with open(out) as f:
            r = json.load(f)
        if os.path.exists(os.path.join(workdir, "pairs.dump")):  # (the rule may have changed)
            r["sliding"] = parse_pairs(os.path.join(workdir, "pairs.dump"), c["mu"])
        return r
    edge = box_edge(c["particles"], c["nu"])
    nu0 = min(c["nu"], 0.25)
    if protocol == "grow-under-shear":
        g0 = (nu0 / c["nu"]) ** (1.0 / 3.0)
        # placed as unit spheres in a box 1/g0 larger, then shrunk with it: diameter g0
        pos = [[x * g0 for x in p] for p in random_packing(c["particles"], edge / g0, c["seed"])]
        write_data(os.path.join(workdir, "start.data"), pos, edge, g0)
        edge0 = g0 * edge
    else:
        edge0 = box_edge(c["particles"], nu0)
        pos = random_packing(c["particles"], edge0, c["seed"])
        write_data(os.path.join(workdir, "start.data"), pos, edge0, 1.0)
    write_deck(os.path.join(workdir, "in.shear"), c, summary, edge0, edge, protocol)
    t0 = time.time()
    res = subprocess.run([LMP, "-in", "in.shear", "-log", "log.lammps", "-screen", "none"],
                         cwd=workdir, capture_output=True, text=True)
    wall = time.time() - t0
    if res.returncode != 0:
        tail = ""
        try:
            with open(os.path.join(workdir, "log.lammps")) as f:
                tail = f.read()[-3000:]
        except OSError:
            pass
        raise RuntimeError("lmp failed (%d): %s %s" % (res.returncode, res.stderr[-2000:], tail))
    rows = parse_thermo(os.path.join(workdir, "log.lammps"))
    sliding = parse_pairs(os.path.join(workdir, "pairs.dump"), c["mu"])
    vol = edge ** 3
    series = {
        "strain": [r[1] for r in rows],
        # LAMMPS's pressure tensor is compressive positive; its xy is negative where the
        # stress resists the shear u = gamma y x (the engine's sign)
        "yy": [r[3] for r in rows], "xy": [-r[5] for r in rows],
        "z": [r[6] for r in rows],
    }
    r = {"series": series, "sliding": sliding, "wall_seconds": wall, "volume": vol,
         "protocol": protocol, "lammps_version": lammps_version()}
    with open(out, "w") as f:
        json.dump(r, f)
    return r


def lammps_version():
    try:
        res = subprocess.run([LMP, "-h"], capture_output=True, text=True, timeout=30)
        for line in res.stdout.splitlines():
            if line.startswith("Large-scale") or "LAMMPS (" in line:
                return line.strip()
            if line.strip().startswith("LAMMPS version"):
                return line.strip()
        return res.stdout.splitlines()[1].strip() if res.stdout else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# ---------------------------------------------------------------- statistics and comparison

def block_stats(strain, values, start, block=1.0):
    """Mean and s.e. of block means of `values` over strain >= start, blocks of `block`."""
    blocks, cur, edge = [], [], None
    for s, v in zip(strain, values):
        if s < start:
            continue
        if edge is None:
            edge = start + block
        while s >= edge:
            if cur:
                blocks.append(sum(cur) / len(cur))
            cur, edge = [], edge + block
        cur.append(v)
    nb = len(blocks)
    if nb < 2:
        return {"mean": float("nan"), "se": float("nan"), "blocks": nb}
    m = sum(blocks) / nb
    var = sum((b - m) ** 2 for b in blocks) / (nb - 1)
    return {"mean": m, "se": math.sqrt(var / nb), "blocks": nb}


def compare_case(c, summary, peer):
    transient = max(summary["transient_strain"], c.get("min_transient", 3.0))
    s = peer["series"]
    out = {"case": c, "transient_strain": transient, "protocol": peer["protocol"],
           "engine_version": summary["engine_version"], "lammps": peer["lammps_version"],
           "wall_seconds": {"engine": summary.get("peer_wall_seconds"),
                            "lammps": peer["wall_seconds"]}}
    kn = c["kstar"]
    e = summary["peer_series"]
    rows = {}
    # both codes over the same window [transient, end] in the same 1-strain blocks
    for name in ("tau_yy", "tau_xy"):
        ours = block_stats(e["strain"], e[name[-2:]], transient)
        st = block_stats(s["strain"], s[name[-2:]], transient)
        dev = ours["mean"] / st["mean"] - 1.0
        comb = math.hypot(ours["se"] / ours["mean"], st["se"] / st["mean"])
        rows[name] = {"ours": ours["mean"] / kn, "ours_se": ours["se"] / kn,
                      "lammps": st["mean"] / kn, "lammps_se": st["se"] / kn, "deviation": dev,
                      "combined_rel_se": comb, "blocks": st["blocks"],
                      "ours_summary": summary["stress"][name[-2:]] / kn}
    zo = block_stats(e["strain"], e["z"], transient)
    z = block_stats(s["strain"], s["z"], transient)
    rows["coordination"] = {"ours": zo["mean"], "ours_se": zo["se"],
                            "lammps": z["mean"], "lammps_se": z["se"],
                            "deviation": zo["mean"] / z["mean"] - 1.0}
    sl = peer["sliding"][int(math.ceil(transient / 0.5)):]
    if sl:
        m = sum(sl) / len(sl)
        so = [v for t, v in zip(e["strain"], e["sliding"]) if t >= transient]
        ours = sum(so) / len(so) if so else float("nan")
        rows["sliding_fraction"] = {"ours": ours, "lammps": m, "deviation": ours - m}
    out["quantities"] = rows
    return out


def agrees(result, rel_tol=0.03, n_se=2.0):
    """The issue's target for one case: each stress within rel_tol + n_se combined s.e."""
    for name in ("tau_yy", "tau_xy"):
        q = result["quantities"][name]
        if abs(q["deviation"]) > rel_tol + n_se * q["combined_rel_se"]:
            return False
    return True


def run_case(exe, c, workdir, protocol):
    os.makedirs(workdir, exist_ok=True)
    summary = run_engine(exe, c, workdir)
    peer = run_lammps(c, summary, workdir, protocol)
    return compare_case(c, summary, peer)


# ---------------------------------------------------------------- command line

DEFAULTS = {"mu": 0.5, "eps": 0.7, "seed": 1, "growth_strain": 3.0, "kt_ratio": 2.0 / 7.0}


def case_from_args(a):
    c = dict(DEFAULTS)
    c.update({"law": a.law, "nu": a.nu, "kstar": a.kstar, "particles": a.particles,
              "strain": a.strain, "seed": a.seed, "mu": a.mu, "eps": a.eps})
    if a.engine_args:
        c["engine_args"] = a.engine_args.split()
    return c


def markdown_row(r):
    c = r["case"]
    q = r["quantities"]
    sl = q.get("sliding_fraction", {"ours": float("nan"), "lammps": float("nan")})
    seeds = ("seeds " + ",".join(str(x) for x in r["seeds"]) if "seeds" in r
             else "seed %d" % c["seed"])
    if c.get("mu", 0.5) != 0.5:
        seeds += " μ=%g" % c["mu"]
    if c.get("engine_args"):
        seeds += " " + " ".join(c["engine_args"])
    return ("| %s ν=%.3g k*=%.0e N=%d %s | %.5g ± %.2g | %.5g ± %.2g | %+.2f%% ± %.2f%% | "
            "%.5g ± %.2g | %.5g ± %.2g | %+.2f%% ± %.2f%% | %.3f / %.3f | %.3f / %.3f | %s |"
            % (c["law"], c["nu"], c["kstar"], c["particles"], seeds,
               q["tau_yy"]["ours"], q["tau_yy"]["ours_se"], q["tau_yy"]["lammps"],
               q["tau_yy"]["lammps_se"], 100 * q["tau_yy"]["deviation"],
               100 * q["tau_yy"]["combined_rel_se"],
               q["tau_xy"]["ours"], q["tau_xy"]["ours_se"], q["tau_xy"]["lammps"],
               q["tau_xy"]["lammps_se"], 100 * q["tau_xy"]["deviation"],
               100 * q["tau_xy"]["combined_rel_se"],
               q["coordination"]["ours"], q["coordination"]["lammps"], sl["ours"], sl["lammps"],
               r["protocol"]))


def markdown_table(rs):
    head = ("| case | τ_yy/k ours | τ_yy/k LAMMPS | dev ± s.e. | τ_xy/k ours | τ_xy/k LAMMPS | "
            "dev ± s.e. | Z ours / LAMMPS | sliding ours / LAMMPS | start-up |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n")
    return head + "".join(markdown_row(r) + "\n" for r in rs)


def pooled(rs):
    """The seeds of one case pooled, per code: the mean over seeds, and its s.e., the larger of
    the batch-means one and the scatter between the seeds (independent packings) over sqrt(n).
    One run's batch-means error understates the scatter between packings in dense flow."""
    out = {"case": dict(rs[0]["case"]), "seeds": [r["case"]["seed"] for r in rs],
           "protocol": rs[0]["protocol"], "quantities": {}}
    n = len(rs)
    for name in ("tau_yy", "tau_xy", "coordination"):
        q = {}
        for code in ("ours", "lammps"):
            v = [r["quantities"][name][code] for r in rs]
            m = sum(v) / n
            batch = math.sqrt(sum(r["quantities"][name][code + "_se"] ** 2 for r in rs)) / n
            scatter = (math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1) / n) if n > 1 else 0.0)
            q[code], q[code + "_se"] = m, max(batch, scatter)
            q[code + "_scatter_se"] = scatter
        q["deviation"] = q["ours"] / q["lammps"] - 1.0
        q["combined_rel_se"] = math.hypot(q["ours_se"] / q["ours"], q["lammps_se"] / q["lammps"])
        out["quantities"][name] = q
    sl = [r["quantities"].get("sliding_fraction") for r in rs]
    if all(sl):
        out["quantities"]["sliding_fraction"] = {
            "ours": sum(x["ours"] for x in sl) / n, "lammps": sum(x["lammps"] for x in sl) / n}
    out["case"]["seed"] = 0
    return out


def pool_by_case(rs):
    groups = {}
    for r in rs:
        c = r["case"]
        key = (c["law"], c["nu"], c["kstar"], c["particles"], c["mu"], c["eps"],
               tuple(c.get("engine_args", [])), r["protocol"])
        groups.setdefault(key, []).append(r)
    return [pooled(g) for g in groups.values()]


def summary_lines(rs):
    """Mean signed deviation over the cases (equal weights) with its s.e., and the signs."""
    out = []
    for name in ("tau_yy", "tau_xy"):
        d = [r["quantities"][name]["deviation"] for r in rs]
        se = math.sqrt(sum(r["quantities"][name]["combined_rel_se"] ** 2 for r in rs)) / len(rs)
        pos = sum(x > 0 for x in d)
        out.append("%s: mean signed deviation %+.2f%% ± %.2f%% over %d cases (%d above LAMMPS, "
                   "%d below); %d of %d within 3%% + 2 combined s.e."
                   % (name, 100 * sum(d) / len(d), 100 * se, len(d), pos, len(d) - pos,
                      sum(abs(x) <= 0.03 + 2 * r["quantities"][name]["combined_rel_se"]
                          for x, r in zip(d, rs)), len(d)))
    return out


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    one = sub.add_parser("case")
    one.add_argument("--law", default="linear", choices=["linear", "hertz"])
    one.add_argument("--nu", type=float, required=True)
    one.add_argument("--kstar", type=float, required=True)
    one.add_argument("--mu", type=float, default=0.5)
    one.add_argument("--eps", type=float, default=0.7)
    one.add_argument("--particles", type=int, default=1000)
    one.add_argument("--strain", type=float, default=12.0)
    one.add_argument("--seed", type=int, default=1)
    one.add_argument("--engine-args", default="", help="extra regimemap point options")
    tab = sub.add_parser("table")
    tab.add_argument("--cases", required=True, help="JSON list of cases (see case options)")
    tab.add_argument("--out", required=True, help="results, one JSON line per case (appended)")
    tab.add_argument("--markdown")
    for p in (one, tab):
        p.add_argument("--regimemap", default="build/regimemap")
        p.add_argument("--workdir", required=True)
        p.add_argument("--protocol", default="grow-under-shear",
                       choices=["grow-under-shear", "compress-then-shear"])
    one.add_argument("--json")
    one.add_argument("--check", action="store_true",
                     help="exit 1 unless tau_yy and tau_xy agree within 3%% + 2 combined s.e.")
    a = ap.parse_args(argv)
    exe = os.path.abspath(a.regimemap)
    if a.cmd == "case":
        c = case_from_args(a)
        # one case is run afresh (a table reuses what its work directory holds)
        for stale in ("engine.json", "lammps-%s.json" % a.protocol):
            if os.path.exists(os.path.join(a.workdir, stale)):
                os.remove(os.path.join(a.workdir, stale))
        r = run_case(exe, c, a.workdir, a.protocol)
        r["agrees"] = agrees(r)
        text = json.dumps(r, indent=1)
        if a.json:
            with open(a.json, "w") as f:
                f.write(text + "\n")
        print(markdown_row(r))
        print(json.dumps({k: v for k, v in r["quantities"].items()}, indent=1))
        if a.check and not r["agrees"]:
            print("peer check FAILED: a stress differs from LAMMPS by more than 3% + 2 combined "
                  "s.e.", file=sys.stderr)
            return 1
        return 0
    with open(a.cases) as f:
        cases = json.load(f)
    done = set()
    if os.path.exists(a.out):
        with open(a.out) as f:
            for line in f:
                done.add(json.loads(line)["name"])
    for c0 in cases:
        c = dict(DEFAULTS)
        c.update(c0)
        name = c.get("name") or "%s_nu%g_k%g_N%d_s%d_%s" % (
            c["law"], c["nu"], c["kstar"], c["particles"], c["seed"], a.protocol)
        if name in done:
            continue
        t0 = time.time()
        r = run_case(exe, c, os.path.join(a.workdir, name), c.get("protocol", a.protocol))
        r["name"] = name
        r["agrees"] = agrees(r)
        with open(a.out, "a") as f:
            f.write(json.dumps(r) + "\n")
        print("%s done in %.0f s: %s" % (name, time.time() - t0, markdown_row(r)), flush=True)
    if a.markdown:
        with open(a.out) as f:
            rs = [json.loads(line) for line in f]
        with open(a.markdown, "w") as f:
            f.write(markdown_table(rs))
            f.write("\nEach run alone (batch-means errors):\n\n")
            f.write("\n".join("- " + x for x in summary_lines(rs)) + "\n")
            cases = pool_by_case(rs)
            f.write("\nSeeds pooled per case (s.e.: the larger of the batch-means one and the "
                    "scatter between seeds):\n\n")
            f.write(markdown_table(cases))
            f.write("\n" + "\n".join("- " + x for x in summary_lines(cases)) + "\n")
        print("\n".join(summary_lines(rs)))
        print("\n".join(summary_lines(pool_by_case(rs))))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
