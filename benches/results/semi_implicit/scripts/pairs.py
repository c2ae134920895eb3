#!/usr/bin/env python3
"""Side-by-side pairs of a session-9 results.csv (session9_4tau.sh): per κ_V,
mean ± standard error over the seeds of the CPU seconds, I→H, H→I and v of
the semi-implicit default ("implicit") and of explicit Euler ("explicit"),
z = (implicit − explicit)/sqrt(se² + se²) of the statistics, and the mean
over seeds of each seed's CPU ratio explicit / implicit ± its standard
error; the rows fixed_* (0.001 τ runs) give the cost of a run whatever its
integrator. Usage: pairs.py results.csv > table.md"""
import csv, math, sys
from collections import defaultdict
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["status"] == "finished"]
by = defaultdict(dict)
for r in rows:
    by[(int(r["kappa"]), r["method"])][int(r["seed"])] = r
def ms(xs):
    n = len(xs); m = sum(xs) / n
    se = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n) if n > 1 else float("nan")
    return m, se
fmt = lambda m, d=2: f"{m[0]:.{d}f} ± {m[1]:.{d}f}"
fi = [float(r["cpu_s"]) for r in by[(10000, "fixed_implicit")].values()]
fe = [float(r["cpu_s"]) for r in by[(10000, "fixed_explicit")].values()]
if fi and fe:
    print(f"Cost of a run of 0.001 τ (start, final files and pictures): semi-implicit {fmt(ms(fi))} s, explicit {fmt(ms(fe))} s (n = {len(fi)}, {len(fe)}).\n")
print("| κ_V | method | n | CPU s | steps | mean dt | I→H | H→I | v | z (I→H, H→I, v) | explicit / semi-implicit CPU, mean of per-seed ratios | ratio of the means |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for k in sorted({k for k, _ in by}):
    imp, exp = by.get((k, "implicit"), {}), by.get((k, "explicit"), {})
    seeds = sorted(set(imp) & set(exp))
    if not seeds:
        for name, d in (("explicit", exp), ("implicit", imp)):
            if d:
                f = lambda c: ms([float(x[c]) for x in d.values()])
                print(f"| {k} | {name} (no finished pair) | {len(d)} | {fmt(f('cpu_s'))} | {f('steps')[0]:.0f} | – | {fmt(f('i_to_h'), 0)} | {fmt(f('h_to_i'), 0)} | {fmt(f('v'), 4)} | | | |")
        continue
    st = {}
    for name, d in (("explicit", exp), ("implicit", imp)):
        f = lambda c: [float(d[s][c]) for s in seeds]
        st[name] = dict(cpu=ms(f("cpu_s")), steps=ms(f("steps")), dt=ms([float(d[s]["t"]) / float(d[s]["steps"]) for s in seeds]),
                        ih=ms(f("i_to_h")), hi=ms(f("h_to_i")), v=ms(f("v")))
    z = lambda a: (st["implicit"][a][0] - st["explicit"][a][0]) / math.sqrt(st["implicit"][a][1] ** 2 + st["explicit"][a][1] ** 2)
    ratio = ms([float(exp[s]["cpu_s"]) / float(imp[s]["cpu_s"]) for s in seeds])
    for name in ("explicit", "implicit"):
        s = st[name]
        extra = (f"{z('ih'):.1f}, {z('hi'):.1f}, {z('v'):.1f} | **{fmt(ratio, 1)}** | {st['explicit']['cpu'][0] / st['implicit']['cpu'][0]:.1f}"
                 if name == "implicit" else " | | ")
        print(f"| {k} | {name} | {len(seeds)} | {fmt(s['cpu'])} | {s['steps'][0]:.0f} | {s['dt'][0]:.2e} | {fmt(s['ih'], 0)} | {fmt(s['hi'], 0)} | {fmt(s['v'], 4)} | {extra} |")
# Other methods (e.g. implicit_dtmax2e-3), alone.
for (k, m) in sorted(by):
    if m in ("explicit", "implicit", "ref_explicit") or m.startswith("fixed"):
        continue
    d = by[(k, m)]
    f = lambda c: ms([float(x[c]) for x in d.values()])
    print(f"| {k} | {m} | {len(d)} | {fmt(f('cpu_s'))} | {f('steps')[0]:.0f} | {ms([float(x['t']) / float(x['steps']) for x in d.values()])[0]:.2e} | {fmt(f('i_to_h'), 0)} | {fmt(f('h_to_i'), 0)} | {fmt(f('v'), 4)} | | | |")
# Explicit Euler at smaller dt over the same window (session9_4tau_ref.sh),
# and z of each method against it.
refs = defaultdict(dict)
for r in rows:
    if r["method"] == "ref_explicit":
        refs[(int(r["kappa"]), r["dt"])][int(r["seed"])] = r
if refs:
    print("\nAgainst explicit Euler at smaller dt over the same window (z = (method − ref)/sqrt(se² + se_ref²), for I→H, H→I, v; each over the seeds it has):\n")
    print("| κ_V | reference dt | n | CPU s | I→H | H→I | v | z of explicit (pair) | z of semi-implicit | z of semi-implicit, dt_max = 2e-3 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (k, dt) in sorted(refs, key=lambda x: (x[0], -float(x[1]))):
        d = refs[(k, dt)]
        f = lambda dd, c: ms([float(x[c]) for x in dd.values()])
        rs = {c: f(d, c) for c in ("i_to_h", "h_to_i", "v")}
        def zs(m):
            dd = by.get((k, m), {})
            if len(dd) < 2 or len(d) < 2:
                return "–"
            return ", ".join(f"{(f(dd, c)[0] - rs[c][0]) / math.sqrt(f(dd, c)[1] ** 2 + rs[c][1] ** 2):.1f}" for c in ("i_to_h", "h_to_i", "v"))
        print(f"| {k} | {dt} | {len(d)} | {fmt(f(d, 'cpu_s'))} | {fmt(rs['i_to_h'], 0)} | {fmt(rs['h_to_i'], 0)} | {fmt(rs['v'], 4)} | {zs('explicit')} | {zs('implicit')} | {zs('implicit_dtmax2e-3')} |")
