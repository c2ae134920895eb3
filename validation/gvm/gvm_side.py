#!/usr/bin/env python3
"""Run the original Graph Vertex Model code over one window from a state
written by `spheroid` (examples/gvm_side.rs `grow`), counting its events the
way `examples/gvm_side.rs window` counts ours. See README.md beside this file.

The original code is imported from the directory given by --gvm (its `src/`);
nothing of it is copied here. It is observed from outside: the methods
`tissue.forces` (energy terms at each step), `edge.ET_transition` (I -> H),
`polygon.TE_transition` (H -> I) and the queries `count_shared_polygons_c4c5`,
`impossible_ET` and `impossible_TE` are wrapped to count calls and outcomes.

Output: one CSV row per step (energy terms at the start of the step, then the
step's events), the same columns as the spheroid side where they exist.
"""
import argparse
import contextlib
import csv
import io
import os
import random
import sys
import tempfile


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--gvm", required=True, help="the original code's src/ directory")
    ap.add_argument("--state", required=True, help="PREFIX of PREFIX.vt3d and PREFIX.csv")
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--growth", choices=["on", "off"], required=True)
    ap.add_argument("--gamma", type=float, default=1.0, help="surface tension Gamma")
    ap.add_argument("--lni", type=float, default=9.0, help="Gamma_LNI")
    ap.add_argument("--lam", type=int, default=1, help="lambda (live layers)")
    ap.add_argument("--k0", type=float, default=0.01, help="division rate k_div (growth on)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()

    sys.path.insert(0, os.path.abspath(a.gvm))
    import networkx as nx
    import neovm
    import queries as Q

    random.seed(a.seed)
    t = neovm.tissue(a.state + ".vt3d")
    G = nx.MultiDiGraph()
    db = neovm.database(G, t)
    h = 0.001
    t.Nsim = 0
    t.Tmax = (a.steps - 0.5) * h  # exactly `steps` steps of h
    t.Nmax = 10**9
    t.sig = 0.0
    t.division_rate = a.k0 if a.growth == "on" else 0.0
    t.g0_layer = a.lni
    t.live_layers = a.lam
    t.g0_boundary = a.gamma
    t.h = h
    t.dg0 = 1
    t.kM = 1
    t.kV = 100
    t.outFreq = 1e9
    with open(a.state + ".csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(t.cells), "state csv and vt3d disagree on the cell count"
    for c, r in zip(t.cells, rows):
        c.V0 = float(r["v0"])
        c.growing = 1 if (a.growth == "on" and r["growing"] == "1") else 0
    # sigma = 0: the edges' own amplitude is 0.25 from construction, which
    # simulate() would use for the initial tensions; 0 gives tension 1 exactly.
    for e in t.edges:
        e.sigma = 0.0

    # ---- observation -------------------------------------------------------
    steps = []  # one dict per step

    def new_step(terms):
        d = dict.fromkeys(COLS, 0)
        d["step"] = len(steps)
        d["line"], d["area"], d["volume"] = terms
        d["total"] = sum(terms)
        steps.append(d)

    orig_forces = t.forces

    def forces():
        r = orig_forces()
        new_step(r)
        return r

    t.forces = forces

    def cells_of_polygon(p):
        return list(G.successors(p))

    def on_surface(v):
        for e in G.successors(v):
            for p in G.successors(e):
                if len(cells_of_polygon(p)) == 1:
                    return True
        return False

    def has_exterior_face(c):
        return any(len(cells_of_polygon(p)) == 1 for p in G.predecessors(c))

    def end_regions(eid):
        """The fourth region at each end of an edge: a cell node, or 'X'."""
        e = ("Edge", eid)
        around = set()
        for p in G.successors(e):
            around.update(cells_of_polygon(p))
        out = []
        for v in G.predecessors(e):
            at_v = set()
            for x in G.successors(v):
                for p in G.successors(x):
                    at_v.update(cells_of_polygon(p))
            rest = at_v - around
            out.append(next(iter(rest)) if len(rest) == 1 else ("X" if not rest else "many"))
        return out, around

    def count_rejections(query, column, rejected):
        """Wrap the query `Q.<query>` to count, in `column`, the calls whose
        result `rejected` says is a rejection."""
        orig = getattr(Q, query)

        def wrapped(*args):
            r = orig(*args)
            if rejected(r):
                steps[-1][column] += 1
            return r

        setattr(Q, query, wrapped)

    count_rejections("count_shared_polygons_c4c5", "rej_end_regions_share_face", lambda n: n > 0)
    count_rejections("impossible_ET", "rej_impossible_et", lambda r: any(x != 0 for x in r))
    count_rejections("impossible_TE", "rej_ring_shares_edge", lambda r: any(x != 0 for x in r))

    orig_ET = neovm.edge.ET_transition

    def et(self, G_, t_, DB):
        vs = list(G_.predecessors(("Edge", self.id)))
        surface = any(on_surface(v) for v in vs)
        (r4, r5), around = end_regions(self.id)
        same = r4 == r5
        # one end on the exterior, the other end's cell already on the surface:
        # the new triangle would be that cell's second exterior face.
        second_exterior = (r4 == "X") != (r5 == "X") and has_exterior_face(r5 if r4 == "X" else r4)
        before = t_.ET_count
        orig_ET(self, G_, t_, DB)
        ok = t_.ET_count > before
        s = steps[-1]
        if ok:
            s["i_to_h"] += 1
            s["i_to_h_surface"] += surface
            s["i_to_h_second_exterior"] += second_exterior
        elif same:
            s["rej_same_end_regions"] += 1

    neovm.edge.ET_transition = et

    orig_TE = neovm.polygon.TE_transition

    def te(self, G_, t_):
        vs = set()
        for e in G_.predecessors(("Polygon", self.id)):
            vs.update(G_.predecessors(e))
        surface = any(on_surface(v) for v in vs)
        before = t_.TE_count
        orig_TE(self, G_, t_)
        if t_.TE_count > before:
            steps[-1]["h_to_i"] += 1
            steps[-1]["h_to_i_surface"] += surface

    neovm.polygon.TE_transition = te

    orig_tt = t.topological_transitions

    def topological_transitions(G_, DB):
        before = t.D_count
        r = orig_tt(G_, DB)
        steps[-1]["divisions"] += t.D_count - before
        steps[-1]["cells"] = t.Nc - t.num_removed_c
        steps[-1]["t"] = round(t.Time, 6)
        return r

    t.topological_transitions = topological_transitions

    with tempfile.TemporaryDirectory() as out_dir:
        with contextlib.redirect_stdout(io.StringIO()):
            res = t.simulate(G, db, out_dir)
    ok = res[0]
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLS)
        w.writeheader()
        for d in steps:
            w.writerow(d)
    if not ok:
        print(f"{a.out}: the original stopped (a failed division) after {len(steps)} steps", file=sys.stderr)
        sys.exit(1)


COLS = [
    "step", "t", "cells", "line", "area", "volume", "total",
    "i_to_h", "i_to_h_surface", "i_to_h_second_exterior", "h_to_i", "h_to_i_surface", "divisions",
    "rej_end_regions_share_face", "rej_impossible_et", "rej_same_end_regions", "rej_ring_shares_edge",
]

if __name__ == "__main__":
    main()
