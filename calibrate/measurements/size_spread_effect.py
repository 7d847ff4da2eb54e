#!/usr/bin/env python3
# How much a size spread (diameters uniform in d(1 +- w)) moves the stresses at the 12 rows of
# tests/test_calibration_power.cpp (soft linear spheres, mu 0.5, eps 0.7; k* 1e4, 2500, 625 =
# 10, 20, 40 /s; nu 0.50-0.63), at N 500 and 4 seeds per row and width. Run from the repository
# root after scripts/build.sh:  python3 calibrate/measurements/size_spread_effect.py
# (about 2.5 min on 2 cores; writes poly2.json with every stress in the working directory).
# tau_xy and tau_yy at the power test's 12 rows, w = 0 / 0.15 / 0.3, N 500, 4 seeds
import json, subprocess, itertools, math, statistics as st
from concurrent.futures import ThreadPoolExecutor
import os, sys
B=os.environ.get("REGIMEMAP", "build/regimemap")
def run(a):
    o=subprocess.run([B,"point","--mode","volume","--quiet","--target-se","0.03","--max-strain","20","--mu","0.5","--eps","0.7","--law","linear","--particles","500"]+a,capture_output=True,text=True)
    return json.loads(o.stdout)
ks=["1e4","2500","625"]; nus=["0.50","0.56","0.60","0.63"]; seeds=["1","2","3","4"]; ws=["0","0.15","0.3"]
jobs=[(k,n,s,w) for k,n,s,w in itertools.product(ks,nus,seeds,ws)]
with ThreadPoolExecutor(2) as ex:
    res=dict(zip(jobs,ex.map(lambda j:run(["--kstar",j[0],"--nu",j[1],"--seed",j[2],"--polydispersity",j[3]]),jobs)))
json.dump({"|".join(k):v["stress"] for k,v in res.items()},open("poly2.json","w"))
allr={w:[] for w in ws[1:]}
for k,n in itertools.product(ks,nus):
    line=f"k* {k:>5} nu {n}:"
    for q in ["xy","yy"]:
        base=[math.log(res[(k,n,s,"0")]["stress"][q]) for s in seeds]
        line+=f" {q} sd(seeds) {st.stdev(base):.3f}"
        for w in ws[1:]:
            d=[math.log(res[(k,n,s,w)]["stress"][q]) for s in seeds]
            diff=st.mean(d)-st.mean(base); se=math.sqrt(st.variance(d)/4+st.variance(base)/4)
            line+=f" w{w}: {diff:+.3f}±{se:.3f}"
            if q=="xy": allr[w].append(diff)
    print(line,flush=True)
for w,v in allr.items(): print(f"w {w}: RMS ln change of tau_xy over 12 rows {math.sqrt(sum(x*x for x in v)/len(v)):.3f}, mean {st.mean(v):+.3f}")
