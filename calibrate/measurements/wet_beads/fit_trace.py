#!/usr/bin/env python3
"""Issue 33, round 4: every N-250 shear test in the wet calibration's cache (wet_report/runs/,
not in the repository) in the order it was run: packing seed, mu, the pull-off force of each
kind as simulated (F/(k_n d^1.5) at t*_sim 3.16e-5; the data's truth at the 2 kPa level is
7.15e-6, at 10 kPa 1.43e-6) and per point sigma_S/sigma_p: tau_y/sigma_p / peak weight. Its
output for the build of 13fc41d is fit_trace_2026-12-24.txt."""
import glob, json, os
rows = []
for f in glob.glob('wet_report/runs/shear-*.json'):
    j = json.load(open(f))
    p = j['preshear']['params']
    if p.get('particles') != 250:
        continue
    pts = sorted(j['points'], key=lambda q: q['load_ratio'])
    u = p['tstar'] * p['kstar']
    rows.append((os.path.getmtime(f), p.get('seed'), p['mu'], p.get('capillary_force', 0),
                 p.get('cohesion_force', 0),
                 ' '.join('%.2f: %.3f / %.2f' % (q['load_ratio'], q['tau_y'] / u, q['peak_weight'])
                          for q in pts)))
print('seed     mu      F_cap     F_c       sigma_S/sigma_p: tau_y/sigma_p / peak weight')
for _, seed, mu, fcap, fc, pts in sorted(rows):
    print(f"{seed:<8} {mu:.4f}  {fcap:.3g}  {fc:.3g}  {pts}")
