#!/usr/bin/env python3
"""Issue 33: yield-point rules on the same traces at N 250 and N 1000 (run.sh). Per N and load
ratio: the mean over packings in units of sigma_p and the sd of ln between packings.
  level    the engine's rule (2026-12-24): a peak must exceed the plateau by the Sidak 0.1 % height
           of the trace's noise; decided per packing at its lowest sigma_S, every point read alike
  plateau  the stage's steady tau at sigma_S
  early    the mean of tau_xy over the failure window, strain 0.03-0.3 (no decision)
  max15    the maximum in that window of tau smoothed over 0.15 strain (no decision)
A rule fit for a calibration at N 250 against data made at N 500 must give the same mean at
both N (within the scatter) and scatter below 0.1 in ln."""
import json, math, statistics as st, sys
from statistics import NormalDist

def smooth(v, half):
    n = len(v)
    return [sum(v[max(0, i - half):min(n, i + half + 1)]) / (min(n, i + half + 1) - max(0, i - half)) for i in range(n)]

def noise_sd(g, ts, start):
    s = [x for a, x in zip(g, ts) if a >= start]
    med = st.median(s); mad = 1.4826 * st.median([abs(x - med) for x in s])
    kept = [x for x in s if abs(x - med) <= 5 * mad] or s
    return st.stdev(kept)

def window(g, v, lo, hi):
    return [x for a, x in zip(g, v) if lo <= a <= hi]

def rules(run, search=0.3):
    pts = sorted(run['points'], key=lambda p: p['load_ratio'])
    out = {}
    lowest = pts[0]
    g, tau = lowest['trace']['strain'], lowest['trace']['tau']
    ds = (g[-1] - g[0]) / (len(g) - 1); half = round(0.025 / ds)
    ts = smooth(tau, half); sd = noise_sd(g, ts, lowest['steady_start_strain'])
    z = NormalDist().inv_cdf(1 - (1 - (1 - 1e-3) ** (1 / (2 * search / 0.05))))
    w = [(ts[i], i) for i in range(half, len([a for a in g if a <= search]))]
    m, at = max(w)
    peak = at + half + 1 < len([a for a in g if a <= search]) and m > lowest['tau_steady'] + z * sd
    for p in pts:
        g, tau = p['trace']['strain'], p['trace']['tau']
        ts = smooth(tau, half)
        mw = max(window(g, ts, half * ds, search))
        t15 = smooth(tau, round(0.075 / ds))
        out[p['load_ratio']] = {
            'level': mw if peak else p['tau_steady'],
            'plateau': p['tau_steady'],
            'early': st.mean(window(g, tau, 0.03, search)),
            'max15': max(window(g, t15, 0.075, search)),
        }
    return out, peak

for f in sys.argv[1:] or ['../yield_point_scatter/rate_1.json', 'n_1000.json']:
    j = json.load(open(f)); sp = 2000.0
    per = [rules(r) for r in j['runs']]
    n = j['runs'][0].get('particles') or f
    print(f"{f}: {len(per)} packings, level decisions (peak): {[p for _, p in per]}")
    for lr in sorted(per[0][0]):
        line = []
        for k in ('level', 'plateau', 'early', 'max15'):
            v = [o[lr][k] for o, _ in per]
            lsd = st.stdev([math.log(x) for x in v]) if len(v) > 1 else float('nan')
            line.append(f"{k} {st.mean(v)/sp:.4f} (ln sd {lsd:.3f})")
        print(f"  sigma_S/sigma_p {lr:.2f}: " + "; ".join(line))
