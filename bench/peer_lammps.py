#!/usr/bin/python3
# (Debian's python3: it has python3-h5py, which a pyenv python3 earlier on PATH may lack.)
"""Throughput of regimemap against LAMMPS on the same steady shear, interleaved.

The problem: Hertz contact with Mindlin tangential spring, N spheres (d = 1, rho = 1) at
nu = 0.6, k* = 1e5, mu = 0.5, eps = 0.7, steady simple shear (Lees-Edwards) at gamma-dot = 1.

  ours    `regimemap bench --law hertz --threads 1,2`: its own start-up and warm-up, then
          interleaved blocks of one and two threads and of two independent one-thread copies
          (the machine's two-thread ceiling); ns per particle-step per thread count.
  LAMMPS  from a steady state of ours: `regimemap point` is run once, its final snapshot
          (positions, velocities, angular velocities, sheared cell) becomes a LAMMPS data file,
          and each measurement reads it, warms up (the contact history builds up) and times
          `run S`: "Loop time" / (S N). Serial, then on two cores (OpenMP threads when the lmp
          binary has the OPENMP package, else two MPI processes).

Each round runs both codes, in alternating order, so a slow spell of the shared machine falls
on both; the medians over rounds and the ratios LAMMPS / ours are printed and written as JSON.
Every measurement is appended to WORKDIR/progress.jsonl as it is taken.

The contact parameters in LAMMPS's own terms (pair_lines of tests/peer/lammps_peer.py):
pair granular `hertz 2k e_L damping tsuji tangential mindlin (2/7)2k 0 mu`, where e_L is the
coefficient whose tsuji polynomial gives the engine's damping alpha; time step = the engine's.

Usage:
  bench/peer_lammps.py [--regimemap build/regimemap] [--particles 8000] [--steps 600]
      [--ours-steps S] [--rounds 5] [--serial-only] [--min-ratio R] [--workdir DIR]
      [--out results.json]
With --min-ratio it is the speed guard (CTest peer_speed_ratio): exit 1 when LAMMPS / ours on
one thread falls below R.
The lmp executable is $LMP, else `lmp` on PATH.
"""
import argparse
import datetime
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time

try:
    import h5py
    import numpy as np
except ImportError:
    sys.exit("peer_lammps.py: h5py and numpy are not importable by %s; run it with a python3 "
             "that has them (Debian: /usr/bin/python3, packages python3-h5py python3-numpy)"
             % sys.executable)

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
# the LAMMPS parameter conversions live with the physics peer check; one copy of them
sys.path.insert(0, os.path.join(REPO, "tests", "peer"))
import lammps_peer  # noqa: E402  (needs the path above)

# the problem of issue 15 (the bench command's own defaults for mu and eps are these)
PROBLEM = {"law": "hertz", "nu": 0.6, "kstar": 1e5, "mu": 0.5, "eps": 0.7,
           "shear_rate": 1.0, "kt_ratio": 2.0 / 7.0}
LOOP_TIME = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")
NEIGHBOR_BUILDS = re.compile(r"^Neighbor list builds = (\d+)")
DANGEROUS_BUILDS = re.compile(r"^Dangerous builds = (\d+)")
# LAMMPS's own CPU time over wall time: below 100% the process waited for a core
CPU_USE = re.compile(r"^(\S+)% CPU use with")


def log_progress(workdir, record):
    """One line per measurement, flushed at once: a run that dies still leaves what it took."""
    record = dict(record, utc=datetime.datetime.utcnow().isoformat(timespec="seconds") + "Z")
    with open(os.path.join(workdir, "progress.jsonl"), "a") as f:
        f.write(json.dumps(record) + "\n")


def load_average():
    """The 1-minute load: the other work on the machine when a measurement was taken."""
    return os.getloadavg()[0]


# ---------------------------------------------------------------- ours

def bench_command(exe, particles, steps, threads=(1, 2)):
    return [exe, "bench", "--particles", str(particles), "--law", PROBLEM["law"],
            "--nu", repr(PROBLEM["nu"]), "--kstar", repr(PROBLEM["kstar"]),
            "--threads", ",".join(str(t) for t in threads), "--steps", str(steps)]


def run_ours(cmd, workdir, tag, threads=(1, 2)):
    """One `regimemap bench`: its JSON records by thread count."""
    res = subprocess.run(cmd, capture_output=True, text=True)
    with open(os.path.join(workdir, tag + ".out"), "w") as f:
        f.write(res.stdout)
    with open(os.path.join(workdir, tag + ".err"), "w") as f:
        f.write(res.stderr)
    if res.returncode != 0:
        raise RuntimeError("regimemap bench failed (%d): %s"
                           % (res.returncode, res.stderr[-2000:]))
    records = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    by_threads = {r["threads"]: r for r in records}
    if set(by_threads) != set(threads):
        raise RuntimeError("regimemap bench gave thread counts %s, not %s"
                           % (sorted(by_threads), sorted(threads)))
    return by_threads


# ---------------------------------------------------------------- the steady state for LAMMPS

def point_command(exe, particles, h5_path):
    return [exe, "point", "--mode", "volume", "--nu", repr(PROBLEM["nu"]),
            "--kstar", repr(PROBLEM["kstar"]), "--mu", repr(PROBLEM["mu"]),
            "--eps", repr(PROBLEM["eps"]), "--law", PROBLEM["law"],
            "--particles", str(particles), "--threads", "1", "--target-se", "1e-6",
            "--max-strain", "2", "--growth-strain", "3", "--quiet", "--out", h5_path]


def steady_state(exe, particles, workdir):
    """Runs `regimemap point` once per work directory; its summary JSON and run file."""
    h5_path = os.path.join(workdir, "steady.h5")
    summary_path = os.path.join(workdir, "steady.json")
    cmd = point_command(exe, particles, h5_path)
    if os.path.exists(summary_path) and os.path.exists(h5_path):
        with open(summary_path) as f:
            summary = json.load(f)
        if summary.get("peer_command") == cmd:  # a rerun in the same directory reuses it
            return summary
    t0 = time.time()
    res = subprocess.run(cmd, capture_output=True, text=True)
    # exit 3: the (deliberately unreachable) s.e. target was not met by --max-strain; the run
    # and its final snapshot are complete all the same
    if res.returncode not in (0, 3):
        raise RuntimeError("regimemap point failed (%d): %s"
                           % (res.returncode, res.stderr[-2000:]))
    summary = json.loads(res.stdout)
    summary["peer_command"] = cmd
    summary["peer_wall_seconds"] = time.time() - t0
    with open(summary_path, "w") as f:
        json.dump(summary, f)
    return summary


def read_snapshot(h5_path):
    """The final snapshot of a run file (H5MD layout, io/run_file.hpp), as numpy arrays."""
    with h5py.File(h5_path, "r") as f:
        part = f["particles/all"]

        def last(name):
            return np.asarray(part[name]["value"][-1], dtype=float)

        edges = np.asarray(part["box/edges"], dtype=float)
        return {
            "pos": last("position"), "vel": last("velocity"), "omega": last("angular_velocity"),
            "diameter": last("diameter"), "id": last("id").astype(int),
            "lx": edges[0, 0], "tilt": edges[1, 0], "ly": edges[1, 1], "lz": edges[2, 2],
            "offset": np.asarray(part["box/offset"], dtype=float),
        }


def to_lammps_cell(snap, shear_rate):
    """Positions, velocities and box of the snapshot in a cell LAMMPS accepts.

    LAMMPS wants |xy| <= lx/2. The tilt is taken to the nearest multiple of lx (b - k a spans
    the same lattice), the cell is re-centred on 0 as the engine's is, and every particle is
    wrapped into it. A particle moved by one +y image takes that layer's velocity, -gamma ly
    in x (Lees-Edwards); moves along a or c change no velocity.
    """
    lx, ly, lz = snap["lx"], snap["ly"], snap["lz"]
    tilt = snap["tilt"] - lx * round(snap["tilt"] / lx)
    lower = np.array([-0.5 * (lx + tilt), -0.5 * ly, -0.5 * lz])
    pos = snap["pos"].copy()
    vel = snap["vel"].copy()
    ny = np.floor((pos[:, 1] - lower[1]) / ly)
    pos[:, 0] -= ny * tilt
    pos[:, 1] -= ny * ly
    vel[:, 0] -= ny * shear_rate * ly
    # x after y: the x extent of the cell at a height depends on y through the tilt
    sx = (pos[:, 0] - lower[0] - tilt * (pos[:, 1] - lower[1]) / ly) / lx
    pos[:, 0] -= np.floor(sx) * lx
    pos[:, 2] -= np.floor((pos[:, 2] - lower[2]) / lz) * lz
    return {"pos": pos, "vel": vel, "omega": snap["omega"], "diameter": snap["diameter"],
            "id": snap["id"], "lower": lower, "lx": lx, "ly": ly, "lz": lz, "tilt": tilt,
            "tilt_engine": snap["tilt"]}


def write_sheared_data(path, cell):
    """LAMMPS data file (atom_style sphere, triclinic) with velocities and angular velocities.

    Density 1: a unit sphere weighs pi/6, the engine's rho = 1. (lammps_peer.write_data writes
    an unsheared cubic box at rest, so it does not serve here.)
    """
    lo = cell["lower"]
    n = len(cell["id"])
    with open(path, "w") as f:
        f.write("regimemap steady state (final snapshot of regimemap point)\n\n")
        f.write("%d atoms\n1 atom types\n\n" % n)
        f.write("%.17g %.17g xlo xhi\n" % (lo[0], lo[0] + cell["lx"]))
        f.write("%.17g %.17g ylo yhi\n" % (lo[1], lo[1] + cell["ly"]))
        f.write("%.17g %.17g zlo zhi\n" % (lo[2], lo[2] + cell["lz"]))
        f.write("%.17g 0 0 xy xz yz\n\n" % cell["tilt"])
        f.write("Atoms # sphere\n\n")
        for k in range(n):
            f.write("%d 1 %.17g 1 %.17g %.17g %.17g\n"
                    % (cell["id"][k] + 1, cell["diameter"][k], *cell["pos"][k]))
        f.write("\nVelocities\n\n")
        for k in range(n):
            f.write("%d %.17g %.17g %.17g %.17g %.17g %.17g\n"
                    % (cell["id"][k] + 1, *cell["vel"][k], *cell["omega"][k]))


def write_bench_deck(path, summary, warmup_steps, steps):
    """The deck: read the steady state, warm up, then one timed run of `steps`."""
    case = {"law": PROBLEM["law"], "kstar": PROBLEM["kstar"], "kt_ratio": PROBLEM["kt_ratio"]}
    lines = [
        "# regimemap throughput peer, generated by bench/peer_lammps.py",
        "units lj", "atom_style sphere", "boundary p p p",
        "newton off", "comm_modify vel yes",
        "read_data steady.data",
        "neighbor 0.1 bin", "neigh_modify delay 0 every 1 check yes",
        "timestep %.17g" % summary["numerics"]["dt"],
    ]
    lines += lammps_peer.pair_lines(case, summary, PROBLEM["mu"])
    lines += [
        "fix integ all nve/sphere",
        "fix shear all deform 1 xy erate %.17g remap v flip yes" % PROBLEM["shear_rate"],
        # thermo output only at the ends of the runs: it is not part of the work timed
        "thermo %d" % max(warmup_steps, steps),
        "run %d" % warmup_steps,
        "run %d" % steps,
    ]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return lines


# ---------------------------------------------------------------- LAMMPS

def lammps_packages():
    res = subprocess.run([lammps_peer.LMP, "-h"], capture_output=True, text=True, timeout=60)
    words = res.stdout.split("Installed packages:", 1)[-1].split("List of", 1)[0].split()
    return set(words)


def lammps_commands():
    """The serial command and the two-core one (None when the binary has no way to use two)."""
    log_args = ["-in", "in.bench", "-screen", "none", "-log"]
    serial = [lammps_peer.LMP] + log_args
    if "OPENMP" in lammps_packages():
        return serial, serial[:1] + ["-sf", "omp", "-pk", "omp", "2"] + log_args, "openmp"
    mpirun = shutil.which("mpirun")
    if mpirun:
        # Open MPI refuses to start as root unless told
        root = ["--allow-run-as-root"] if os.geteuid() == 0 else []
        return serial, [mpirun] + root + ["-np", "2"] + serial, "mpi"
    return serial, None, None


def run_lammps(cmd, workdir, tag, particles, steps):
    """One LAMMPS measurement: ns per particle-step of the timed (last) run."""
    log = tag + ".log"
    # one OpenMP thread per MPI process unless -pk omp says otherwise (and no warning about it)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run(cmd + [log], cwd=workdir, capture_output=True, text=True, env=env)
    text = ""
    if os.path.exists(os.path.join(workdir, log)):
        with open(os.path.join(workdir, log)) as f:
            text = f.read()
    if res.returncode != 0:
        raise RuntimeError("lmp failed (%d): %s %s" % (res.returncode, res.stderr[-2000:],
                                                       text[-3000:]))
    loops, builds, dangerous, cpu = [], [], [], []
    for line in text.splitlines():
        m = LOOP_TIME.match(line)
        if m:
            loops.append((float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))))
        m = NEIGHBOR_BUILDS.match(line)
        if m:
            builds.append(int(m.group(1)))
        m = DANGEROUS_BUILDS.match(line)
        if m:
            dangerous.append(int(m.group(1)))
        m = CPU_USE.match(line)
        if m:
            cpu.append(float(m.group(1)))
    if not loops:
        raise RuntimeError("no 'Loop time' line in %s" % os.path.join(workdir, log))
    seconds, procs, timed_steps, atoms = loops[-1]
    if timed_steps != steps or atoms != particles:
        raise RuntimeError("LAMMPS timed %d steps of %d atoms, not %d of %d"
                           % (timed_steps, atoms, steps, particles))
    out = {"seconds": seconds, "procs": procs, "steps": timed_steps,
           "ns_per_particle_step": seconds / (timed_steps * atoms) * 1e9}
    if builds:
        out["steps_per_neighbor_build"] = timed_steps / max(1, builds[-1])
        out["dangerous_builds"] = dangerous[-1] if dangerous else None
    if cpu:
        out["cpu_use_percent"] = cpu[-1]
    return out


# ---------------------------------------------------------------- the interleaved rounds

def machine():
    model = "unknown"
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return {"nproc": len(os.sched_getaffinity(0)), "cpu_model": model,
            "kernel": platform.release(), "hostname": platform.node()}


def median_of(rounds, key):
    values = [r[key] for r in rounds if r.get(key) is not None]
    return statistics.median(values) if values else None


def summarise(rounds):
    """Medians over rounds, ratios of the medians and the median of each round's ratio."""
    med = {k: median_of(rounds, k) for k in (
        "ours_1", "ours_2", "lammps_1", "lammps_2", "ours_speedup", "ours_ceiling",
        "ours_share_of_ceiling", "lammps_speedup")}
    out = {"median_ns_per_particle_step": {k: med[k] for k in
                                           ("ours_1", "ours_2", "lammps_1", "lammps_2")},
           "ours_speedup": med["ours_speedup"], "ours_speedup_ceiling": med["ours_ceiling"],
           "ours_share_of_ceiling": med["ours_share_of_ceiling"],
           "lammps_speedup": med["lammps_speedup"], "ratio_lammps_over_ours": {}}
    for t in (1, 2):
        lam, ours = med["lammps_%d" % t], med["ours_%d" % t]
        per_round = [r["lammps_%d" % t] / r["ours_%d" % t] for r in rounds
                     if r.get("lammps_%d" % t) and r.get("ours_%d" % t)]
        out["ratio_lammps_over_ours"]["%d_threads" % t] = {
            "of_medians": lam / ours if lam and ours else None,
            "median_of_rounds": statistics.median(per_round) if per_round else None}
    return out


def fmt(x, spec):
    return format(x, spec) if x is not None else "-"


def print_table(result):
    rounds, s = result["rounds"], result["summary"]
    two = {"openmp": "2 OpenMP threads", "mpi": "2 MPI processes",
           None: "not run"}[result["lammps"]["two_core_mode"]]
    print("ns per particle-step, N = %d, %d timed steps; LAMMPS on two cores: %s"
          % (result["particles"], result["steps"], two))
    print("order O/L: ours first, L/O: LAMMPS first; speedup, ceiling, share: ours (bench); "
          "load: 1-minute load average before the round")
    print("%-7s %6s %9s %9s %10s %10s %8s %8s %6s %6s" % (
        "round", "order", "ours T=1", "ours T=2", "LAMMPS P=1", "LAMMPS P=2", "speedup",
        "ceiling", "share", "load"))
    for r in rounds:
        print("%-7d %6s %9s %9s %10s %10s %8s %8s %6s %6s" % (
            r["round"], r["order"], fmt(r["ours_1"], ".1f"), fmt(r["ours_2"], ".1f"),
            fmt(r["lammps_1"], ".1f"), fmt(r.get("lammps_2"), ".1f"),
            fmt(r["ours_speedup"], ".2f"), fmt(r["ours_ceiling"], ".2f"),
            fmt(r["ours_share_of_ceiling"], ".2f"), fmt(r["load_before"], ".2f")))
    m = s["median_ns_per_particle_step"]
    print("%-7s %6s %9s %9s %10s %10s %8s %8s %6s" % (
        "median", "", fmt(m["ours_1"], ".1f"), fmt(m["ours_2"], ".1f"),
        fmt(m["lammps_1"], ".1f"), fmt(m["lammps_2"], ".1f"), fmt(s["ours_speedup"], ".2f"),
        fmt(s["ours_speedup_ceiling"], ".2f"), fmt(s["ours_share_of_ceiling"], ".2f")))
    for t in (1, 2):
        q = s["ratio_lammps_over_ours"]["%d_threads" % t]
        print("LAMMPS / ours, %d %s: %s (of the medians), %s (median of the rounds)"
              % (t, "thread" if t == 1 else "threads", fmt(q["of_medians"], ".2f"),
                 fmt(q["median_of_rounds"], ".2f")))
    print("LAMMPS speed-up on two cores: %s" % fmt(s["lammps_speedup"], ".2f"))
    print("ours: %s; LAMMPS: %s" % (result["ours"]["engine_version"],
                                     result["lammps"]["version"]))


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--regimemap", default=os.path.join(REPO, "build", "regimemap"))
    ap.add_argument("--particles", type=int, default=8000)
    ap.add_argument("--steps", type=int, default=600, help="timed steps per measurement")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--lammps-warmup", type=int, default=500,
                    help="LAMMPS steps before the timed run (the contact history builds up)")
    ap.add_argument("--workdir", default="peer_lammps_work")
    ap.add_argument("--out", help="results JSON (also kept as WORKDIR/result.json)")
    ap.add_argument("--ours-steps", type=int,
                    help="timed steps of ours (default --steps): ours is several times faster, "
                         "so as many steps as LAMMPS time it for a fraction of LAMMPS's seconds")
    ap.add_argument("--serial-only", action="store_true",
                    help="one thread and one LAMMPS process only (the speed guard)")
    ap.add_argument("--min-ratio", type=float,
                    help="exit 1 when LAMMPS / ours on one thread (median of the rounds) is "
                         "below this: the speed guard of issue 34 (a ratio of two codes timed "
                         "in the same run holds across machines; an absolute time does not)")
    a = ap.parse_args(argv)
    if a.rounds < 1 or a.steps < 1 or a.lammps_warmup < 0 or (a.ours_steps or 1) < 1:
        ap.error("--rounds, --steps and --ours-steps must be >= 1, --lammps-warmup >= 0")
    threads = (1,) if a.serial_only else (1, 2)
    exe = os.path.abspath(a.regimemap)
    if not os.access(exe, os.X_OK):
        ap.error("no regimemap executable at %s" % exe)
    workdir = os.path.abspath(a.workdir)
    os.makedirs(workdir, exist_ok=True)
    # a private copy: a rebuild of the tree during the rounds must not mix two builds
    exe_given = exe
    exe = os.path.join(workdir, "regimemap")
    shutil.copy2(exe_given, exe)

    summary = steady_state(exe, a.particles, workdir)
    cell = to_lammps_cell(read_snapshot(os.path.join(workdir, "steady.h5")),
                          PROBLEM["shear_rate"])
    write_sheared_data(os.path.join(workdir, "steady.data"), cell)
    deck = write_bench_deck(os.path.join(workdir, "in.bench"), summary, a.lammps_warmup,
                            a.steps)
    serial, two_core, two_mode = lammps_commands()
    if a.serial_only:
        two_core, two_mode = None, None
    ours_cmd = bench_command(exe, a.particles, a.ours_steps or a.steps, threads)

    result = {
        "what": "regimemap bench against LAMMPS, interleaved rounds (bench/peer_lammps.py)",
        "started_utc": datetime.datetime.utcnow().isoformat(timespec="seconds") + "Z",
        "command": [sys.executable, os.path.abspath(__file__)] + argv,
        "problem": PROBLEM, "particles": a.particles, "steps": a.steps,
        "ours_steps": a.ours_steps or a.steps, "rounds_asked": a.rounds,
        "machine": machine(),
        "ours": {"command": ours_cmd, "executable_copied_from": exe_given,
                 "engine_version": summary.get("engine_version")},
        "lammps": {
            "version": lammps_peer.lammps_version(), "executable": shutil.which(lammps_peer.LMP),
            "serial_command": serial + ["LOG"], "two_core_mode": two_mode,
            "two_core_command": two_core + ["LOG"] if two_core else None,
            "warmup_steps": a.lammps_warmup, "skin": 0.1,
            "deck": deck,
            "steady_state": {"command": summary["peer_command"],
                             "wall_seconds": summary.get("peer_wall_seconds"),
                             "dt": summary["numerics"]["dt"],
                             "damping_alpha": summary["numerics"]["damping_alpha"],
                             "tilt_engine": cell["tilt_engine"], "tilt_lammps": cell["tilt"]},
        },
        "rounds": [],
    }
    for r in range(a.rounds):
        # ours first in even rounds, LAMMPS first in odd ones
        order = ("ours", "lammps") if r % 2 == 0 else ("lammps", "ours")
        row = {"round": r + 1, "order": "/".join(o[0].upper() for o in order),
               "load_before": load_average()}
        for code in order:
            if code == "ours":
                rec = run_ours(ours_cmd, workdir, "round%d_ours" % (r + 1), threads)
                log_progress(workdir, {"round": r + 1, "code": "ours", "records": rec})
                two = rec.get(2, {})
                row["ours_1"] = rec[1]["ns_per_particle_step"]
                row["ours_2"] = two.get("ns_per_particle_step")
                row["ours_speedup"] = two.get("speedup")
                row["ours_ceiling"] = two.get("speedup_ceiling")
                row["ours_share_of_ceiling"] = two.get("share_of_ceiling")
                row["ours_core_to_core_latency_ns"] = two.get("core_to_core_latency_ns")
                row["ours_steps_per_neighbor_build"] = rec[1].get("steps_per_neighbor_build")
                row["ours_skin"] = rec[1].get("skin")
                row["ours_dt"] = rec[1].get("dt")
                if rec[1].get("engine_version"):
                    result["ours"]["engine_version"] = rec[1]["engine_version"]
                continue
            for procs, cmd in ((1, serial), (2, two_core)):
                if cmd is None:
                    row["lammps_2"] = None
                    continue
                rec = run_lammps(cmd, workdir, "round%d_lammps%d" % (r + 1, procs),
                                 a.particles, a.steps)
                log_progress(workdir, {"round": r + 1, "code": "lammps", "procs": procs,
                                       "record": rec})
                row["lammps_%d" % procs] = rec["ns_per_particle_step"]
                row["lammps_%d_steps_per_neighbor_build" % procs] = rec.get(
                    "steps_per_neighbor_build")
                row["lammps_%d_cpu_use_percent" % procs] = rec.get("cpu_use_percent")
        row["lammps_speedup"] = (row["lammps_1"] / row["lammps_2"]
                                 if row.get("lammps_2") else None)
        row["load_after"] = load_average()
        result["rounds"].append(row)
        result["summary"] = summarise(result["rounds"])
        # the result so far, rewritten after every round
        with open(os.path.join(workdir, "result.json"), "w") as f:
            json.dump(result, f, indent=1)
    result["finished_utc"] = datetime.datetime.utcnow().isoformat(timespec="seconds") + "Z"
    text = json.dumps(result, indent=1) + "\n"
    with open(os.path.join(workdir, "result.json"), "w") as f:
        f.write(text)
    if a.out:
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        with open(a.out, "w") as f:
            f.write(text)
    print_table(result)
    if a.min_ratio is not None:
        q = result["summary"]["ratio_lammps_over_ours"]["1_threads"]["median_of_rounds"]
        print("speed guard: LAMMPS / ours on one thread %s, needs >= %g: %s"
              % (fmt(q, ".2f"), a.min_ratio, "holds" if q and q >= a.min_ratio else "FAILS"))
        if not (q and q >= a.min_ratio):
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
