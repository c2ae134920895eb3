#!/usr/bin/env python3
"""Mean ± standard error per (κ_V, method) of a stiff-cells results.csv, and
z = (mean − mean_ref)/sqrt(se² + se_ref²) of I→H and H→I against the
reference method given per κ_V (the smallest explicit dt run), and of v.
Rows of one method name in several files are pooled (e.g. a reference's
seeds 1-6 from one session and 7-12 from the next).
Usage: summarize.py results.csv [more.csv ...] > table.md"""
import csv, math, sys
from collections import defaultdict
rows = [r for f in sys.argv[1:] for r in csv.DictReader(open(f)) if r["status"] == "finished" and r["method"] != "probe"]
g = defaultdict(list)
for r in rows:
    g[(int(r["kappa"]), r["method"], r["dt"])].append(r)
def ms(xs):
    n = len(xs); m = sum(xs) / n
    se = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n) if n > 1 else float("nan")
    return m, se
stats = {}
for k, rs in g.items():
    f = lambda c: [float(r[c]) for r in rs]
    stats[k] = dict(n=len(rs), cpu=ms(f("cpu_s")), steps=ms(f("steps")), dt=ms([float(r["t"]) / float(r["steps"]) for r in rs]),
                    ih=ms(f("i_to_h")), hi=ms(f("h_to_i")), v=ms(f("v")))
# Reference per κ: the explicit run with the smallest dt.
ref = {}
for (kap, meth, dt) in stats:
    if meth.startswith("explicit") or meth.startswith("reference"):
        if kap not in ref or float(dt) < float(ref[kap][2]):
            ref[kap] = (kap, meth, dt)
print("| κ_V | method | dt | n | CPU s (1 τ) | steps | mean dt | I→H | H→I | v | z I→H | z H→I | z v | CPU / ref CPU |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for key in sorted(stats, key=lambda k: (k[0], k[1], -float(k[2]))):
    s = stats[key]; r = stats[ref[key[0]]]
    z = lambda a: (s[a][0] - r[a][0]) / math.sqrt(s[a][1] ** 2 + r[a][1] ** 2) if key != ref[key[0]] else float("nan")
    tag = " (ref)" if key == ref[key[0]] else ""
    print(f"| {key[0]} | {key[1]}{tag} | {key[2]} | {s['n']} | {s['cpu'][0]:.2f} ± {s['cpu'][1]:.2f} | {s['steps'][0]:.0f} | {s['dt'][0]:.1e} | "
          f"{s['ih'][0]:.0f} ± {s['ih'][1]:.0f} | {s['hi'][0]:.0f} ± {s['hi'][1]:.0f} | {s['v'][0]:.4f} ± {s['v'][1]:.4f} | {z('ih'):.1f} | {z('hi'):.1f} | {z('v'):.1f} | {s['cpu'][0] / r['cpu'][0]:.3f} |")
