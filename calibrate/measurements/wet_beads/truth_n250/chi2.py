#!/usr/bin/env python3
"""chi2 of a model's rows (a noise-free synthesize CSV at the calibration's N and seed) against
the measured set, per quantity as the calibration compares them: ln(sim / measured) of tau_xy
(tau_y at a point of shear to failure) and of nu, each with the two stated errors in
quadrature (the calibration's error model adds the packings' scatter; this does not).
Usage: chi2.py MEASURED.csv MODEL.csv"""
import csv
import math
import sys


def rows(path):
    out = {}
    for r in csv.reader(open(path)):
        if not r or r[0] != "stress":
            continue
        key = (float(r[2]), float(r[3]) if r[3] else 0.0)
        out[key] = dict(txy=float(r[7]), txy_u=float(r[8]),
                        nu=float(r[9]) if r[9] else None, nu_u=float(r[10]) if r[10] else None)
    return out


meas, model = rows(sys.argv[1]), rows(sys.argv[2])
chi2, n = 0.0, 0
for key in sorted(meas):
    m, s = meas[key], model[key]
    r = math.log(s["txy"] / m["txy"])
    sd = math.hypot(m["txy_u"] / m["txy"], s["txy_u"] / s["txy"])
    chi2 += (r / sd) ** 2
    n += 1
    line = f"sigma_p {key[0]:6.0f} sigma_S {key[1]:6.0f}  tau_xy ln {r:+.3f} (sd {sd:.3f}, z {r / sd:+.2f})"
    if m["nu"] and s["nu"]:
        rn = math.log(s["nu"] / m["nu"])
        sn = math.hypot(m["nu_u"] / m["nu"], s["nu_u"] / s["nu"])
        chi2 += (rn / sn) ** 2
        n += 1
        line += f"  nu ln {rn:+.4f} (z {rn / sn:+.2f})"
    print(line)
print(f"chi2 {chi2:.1f} over {n} quantities")
