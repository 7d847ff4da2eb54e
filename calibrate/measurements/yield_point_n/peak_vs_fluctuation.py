#!/usr/bin/env python3
"""Issue 33: is the peak of shear to failure larger than the stress excursions of the steady flow
that follows it? Per N and load ratio: the maximum of the packings' mean trace (smoothed over 5
samples, 0.05 strain) in the failure window (strain 0.03-0.3), and in each later window of the
same length. Run: python3 peak_vs_fluctuation.py ../yield_point_scatter/rate_1.json n_1000.json"""
import json,statistics as st,sys
def smooth(v,h):
    n=len(v); return [sum(v[max(0,i-h):min(n,i+h+1)])/(min(n,i+h+1)-max(0,i-h)) for i in range(n)]
for f in sys.argv[1:]:
    j=json.load(open(f))
    for lr in sorted({p['load_ratio'] for p in j['runs'][0]['points']}):
        tr=[[q for q in r['points'] if q['load_ratio']==lr][0] for r in j['runs']]
        n=min(len(p['trace']['tau']) for p in tr); g=tr[0]['trace']['strain'][:n]
        mt=smooth([st.mean(p['trace']['tau'][i] for p in tr)/2000 for i in range(n)],2)
        steady=st.mean(p['tau_steady'] for p in tr)/2000
        def wmax(lo,hi): 
            v=[x for a,x in zip(g,mt) if lo<=a<hi]; return max(v) if v else None
        first=wmax(0.03,0.3)
        later=[wmax(a,a+0.27) for a in [0.3+0.27*k for k in range(10)] if a+0.27<=g[-1]]
        print(f"{f.split('/')[-1]} K {len(tr)} lr {lr}: plateau {steady:.3f}; max of the mean trace, strain 0.03-0.3: {first:.3f}; in the later windows of 0.27: {', '.join(f'{x:.3f}' for x in later)} (their max {max(later):.3f})")
