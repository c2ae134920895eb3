#!/usr/bin/env python3
"""Renumber a .vt3d mesh in Morton (Z-curve) order: vertices by position,
edges by midpoint, faces and cells by centroid (the same mesh, other slot
numbers). Session 9's locality probe (README → Large spheroids):
    python3 morton_order.py IN.vt3d OUT.vt3d
then `cargo run --release --example kernel -- IN.vt3d 40` against OUT.vt3d."""
import sys
src, dst = sys.argv[1:3]
blocks = [b for b in open(src).read().split("\n\n") if b.strip()]
lines = [l for b in blocks for l in b.strip().split("\n")]
nv, ne, nf, nc = map(int, lines[0].split()); box = lines[1]
i = 2
V = [tuple(map(float, l.split())) for l in lines[i:i+nv]]; i += nv
E = [tuple(map(int, l.split())) for l in lines[i:i+ne]]; i += ne
F = [list(map(int, l.split()))[1:] for l in lines[i:i+nf]]; i += nf
C = [list(map(int, l.split()))[1:] for l in lines[i:i+nc]]; i += nc
lo = [min(v[k] for v in V) for k in range(3)]; hi = [max(v[k] for v in V) for k in range(3)]
def spread(x):
    r = 0
    for b in range(10):
        r |= ((x >> b) & 1) << (3 * b)
    return r
def key(p):
    q = [int(1023 * (p[k] - lo[k]) / (hi[k] - lo[k] + 1e-12)) for k in range(3)]
    return spread(q[0]) | (spread(q[1]) << 1) | (spread(q[2]) << 2)
mean = lambda ps: tuple(sum(p[k] for p in ps) / len(ps) for k in range(3))
vo = sorted(range(nv), key=lambda j: key(V[j])); vnew = [0] * nv
for n, j in enumerate(vo): vnew[j] = n
emid = [mean([V[t - 1], V[h - 1]]) for t, h in E]
eo = sorted(range(ne), key=lambda j: key(emid[j])); enew = [0] * ne
for n, j in enumerate(eo): enew[j] = n
fverts = [[V[E[abs(k) - 1][0] - 1] for k in f] for f in F]
fo = sorted(range(nf), key=lambda j: key(mean(fverts[j]))); fnew = [0] * nf
for n, j in enumerate(fo): fnew[j] = n
cc = [mean([mean(fverts[abs(k) - 1]) for k in c]) for c in C]
co = sorted(range(nc), key=lambda j: key(cc[j]))
out = [f"{nv} {ne} {nf} {nc}", "", box, ""]
out += [" ".join(repr(x) for x in V[j]) for j in vo]; out.append("")
out += [f"{vnew[E[j][0]-1]+1} {vnew[E[j][1]-1]+1}" for j in eo]; out.append("")
sg = lambda k: 1 if k > 0 else -1
out += [" ".join([str(len(F[j]))] + [str(sg(k) * (enew[abs(k)-1] + 1)) for k in F[j]]) for j in fo]; out.append("")
out += [" ".join([str(len(C[j]))] + [str(sg(k) * (fnew[abs(k)-1] + 1)) for k in C[j]]) for j in co]
open(dst, "w").write("\n".join(out) + "\n")
