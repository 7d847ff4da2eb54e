#!/usr/bin/env python3
"""Issue 33, round 3: the base (dry) model's shear tests in the wet calibration's cache
(wet_report/runs/shear-*.json, 4 packings at N 250 where the error model raised them), per mu:
the level's decision (peak or plateau, one for all its points) and tau_y / sigma_p per point
in the order of the test's load ratios. Run from this folder after calibrate_sets.sh or the
capillary-only run; the cache is not in the repository, its output is (decisions_2026-12-24.txt)."""
import glob, json
rows = []
for f in glob.glob('wet_report/runs/shear-*.json'):
    j = json.load(open(f))
    p = j['preshear']['params']
    # round 3's tests at 4 packings (their stored preshear is packing 0's, to the loosened nu
    # target 2e-3), the base model's (no pull-off force of either kind), the first seed
    if not j['preshear'].get('engine_version', '').startswith('0.1.0+ca470ec'):
        continue
    if p.get('particles') != 250 or p.get('target_se_nu') != 0.002 or p.get('seed') != 1:
        continue
    if p.get('capillary_force', 0) != 0 or p.get('cohesion_force', 0) != 0:
        continue
    if abs(p['tstar'] - 3.1622776601683795e-05) > 1e-12 or len(j['points']) != 4:
        continue
    unit = p['tstar'] * p['kstar']
    pts = sorted(j['points'], key=lambda q: q['load_ratio'])
    rows.append((p['mu'], [q['peak'] for q in pts], [q['tau_y'] / unit for q in pts]))
print('mu        decision  tau_y/sigma_p at sigma_S/sigma_p 0.25 0.45 0.65 0.85')
for mu, peaks, tau in sorted(rows):
    kind = 'peak' if all(peaks) else 'plateau' if not any(peaks) else 'mixed'
    print(f"{mu:.4f}    {kind:8s}  " + ' '.join(f"{t:.4f}" for t in tau))
