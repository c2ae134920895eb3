#!/usr/bin/env python3
"""Run the original Graph Vertex Model code over one window from a state
written by `spheroid` (examples/gvm_side.rs `grow`), counting its events the
way `examples/gvm_side.rs window` counts ours. See README.md beside this file.

The original code is imported from the directory given by --gvm (its `src/`);
nothing of it is copied here. It is observed from outside: the methods
`tissue.forces` (energy terms at each step), `edge.ET_transition` (I -> H),
`polygon.TE_transition` (H -> I) and the queries `count_shared_polygons_c4c5`,
`impossible_ET` and `impossible_TE` are wrapped to count calls and outcomes.

With --decisions LIST it is also steered from outside to take the list's
random decisions (decisions.py writes one; spheroid follows the same file):
`tissue.initialize_cell_growth` is replaced by the list's growth starts, and
`cell.Division` is wrapped so that the vectors w its `division_geometry` draws
with `random.uniform` are the list's tries for that cell and attempt. The
cells are named as spheroid names them (README.md): a map between the
original's cell ids and the names is kept across divisions.

Output, for --out PREFIX (written as the steps end):
  PREFIX.csv            one row per step: energy terms, V, A and v at the start
                        of the step, then the step's events (the columns of the
                        spheroid side where they exist);
  PREFIX_events.csv     per step, the changes of the number of faces between
                        each pair of regions (cell names, X = exterior);
  PREFIX_divisions.csv  per division: step, cell, attempt, the try taken,
                        the daughter's name.
"""
import argparse
import contextlib
import csv
import io
import math
import os
import random
import sys
import tempfile


class ListExhausted(Exception):
    """The original needs a decision the list does not hold."""


def read_decisions(path):
    """(starts: {step: [names]}, planes: {(name, K): [w, …]}), as the
    library reads them (the same checks, so a malformed list fails here too)."""
    starts, planes, seen = {}, {}, {}
    with open(path) as f:
        for n, raw in enumerate(f, 1):
            line = raw.split("#", 1)[0].split()
            if not line:
                continue
            where = f"{path}:{n}"
            if line[0] == "grow" and len(line) == 3:
                s, c = int(line[1]), int(line[2])
                if (s, c) in seen:
                    raise SystemExit(f"{where}: repeats line {seen[(s, c)]}")
                seen[(s, c)] = n
                starts.setdefault(s, []).append(c)
            elif line[0] == "plane" and len(line) == 6:
                c, k = int(line[1]), int(line[2])
                planes.setdefault((c, k), []).append([float(x) for x in line[3:]])
            else:
                raise SystemExit(f"{where}: expected 'grow STEP CELL' or 'plane CELL K WX WY WZ'")
    return starts, planes


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gvm", required=True, help="the original code's src/ directory")
    ap.add_argument("--state", required=True, help="PREFIX of PREFIX.vt3d and PREFIX.csv")
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--growth", choices=["on", "off"], required=True)
    ap.add_argument("--decisions", help="a decision list to follow (growth on)")
    ap.add_argument("--gamma", type=float, default=1.0, help="surface tension Gamma")
    ap.add_argument("--lni", type=float, default=9.0, help="Gamma_LNI")
    ap.add_argument("--lam", type=int, default=1, help="lambda (live layers)")
    ap.add_argument("--k0", type=float, default=0.01, help="division rate k_div (growth on)")
    ap.add_argument("--out", required=True, help="PREFIX of the output files")
    ap.add_argument("--dump-at", type=int, help="write PREFIX_cells_STEP.csv at the start of step STEP")
    ap.add_argument("--te-placement", choices=["original", "spheroid"], default="original",
                    help="spheroid: the original's H -> I places the new edge's end in C4 towards C4 "
                         "(as spheroid does) instead of away from it; a diagnostic")
    a = ap.parse_args()

    sys.path.insert(0, os.path.abspath(a.gvm))
    import networkx as nx
    import neovm
    import queries as Q
    import queriesT1 as T1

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
        c.growing = 1 if (a.growth == "on" and r["growing"] == "1") else 0
        # The state's V0 is the one the next move uses (spheroid grows after
        # its move); the original grows before its move, so its field holds
        # one growth increment less.
        c.V0 = float(r["v0"]) - (c.growing * c.growth_rate * h)
    # sigma = 0: the edges' own amplitude is 0.25 from construction, which
    # simulate() would use for the initial tensions; 0 gives tension 1 exactly.
    for e in t.edges:
        e.sigma = 0.0

    # ---- names: spheroid's cell handles ----------------------------------
    name_of = {c.id: c.id for c in t.cells}  # original id -> name
    orig_of = dict(name_of)  # name -> original id
    born = {c.id: -1 for c in t.cells}  # name -> step of its birth

    # ---- observation -------------------------------------------------------
    steps = []  # one dict per step

    def cells_of_polygon(p):
        return list(G.successors(p))

    def pair_counts():
        """Faces per pair of regions, by name (X: the exterior)."""
        out = {}
        for p in t.polygons:
            node = ("Polygon", p.id)
            if p.exist != 1 or not G.has_node(node):
                continue
            cs = sorted(name_of[c[1]] for c in cells_of_polygon(node))
            key = (cs[0], "X") if len(cs) == 1 else (cs[0], cs[1])
            out[key] = out.get(key, 0) + 1
        return out

    pairs_before = [pair_counts()]
    # Written as the steps end, so a run stopped early keeps what it did.
    files = [open(a.out + x, "w", newline="") for x in (".csv", "_events.csv", "_divisions.csv")]
    step_out = csv.DictWriter(files[0], fieldnames=COLS)
    step_out.writeheader()
    ev_out = files[1]
    ev_out.write("step,changes\n")
    div_out = csv.DictWriter(files[2], fieldnames=["step", "cell", "attempt", "try", "daughter"])
    div_out.writeheader()

    def new_step(terms):
        d = dict.fromkeys(COLS, 0)
        d["step"] = len(steps)
        d["line"], d["area"], d["volume"] = terms
        d["total"] = sum(terms)
        vol = sum(c.volume for c in t.cells if c.exist == 1)
        area = sum(p.area for p in t.polygons
                   if p.exist == 1 and G.has_node(("Polygon", p.id))
                   and len(cells_of_polygon(("Polygon", p.id))) == 1)
        d["tissue_volume"], d["exterior_area"] = vol, area
        d["v"] = 6 * math.sqrt(math.pi) * vol / area ** 1.5
        steps.append(d)

    # fix_box moves the tissue into its box: positions are written back in
    # the state's frame.
    orig_fix_box = t.fix_box
    shift = [0.0, 0.0, 0.0]

    def fix_box(l):
        before = t.tumor_center()
        orig_fix_box(l)
        after = t.tumor_center()
        shift[:] = [after[i] - before[i] for i in range(3)]

    t.fix_box = fix_box

    def dump_cells(path):
        with open(path, "w") as f:
            f.write("cell,x,y,z\n")
            for c in sorted((c for c in t.cells if c.exist == 1), key=lambda c: name_of[c.id]):
                vs = set()
                for p in G.predecessors(("Cell", c.id)):
                    for e in G.predecessors(p):
                        vs.update(v[1] for v in G.predecessors(e) if v[0] == "Vertex")
                ps = sorted([t.vertices[v].r[i] - shift[i] for i in range(3)] for v in vs)
                for x, y, z in ps:
                    f.write(f"{name_of[c.id]},{x!r},{y!r},{z!r}\n")

    orig_forces = t.forces

    def forces():
        if a.dump_at == len(steps):
            dump_cells(f"{a.out}_cells_{a.dump_at}.csv")
        r = orig_forces()
        new_step(r)
        return r

    t.forces = forces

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
        # The original's own pattern (a query): v1 becomes the new edge's end
        # on C4's side (it takes C4's edges), v2 the end on C5's side.
        v1, v2, c4 = (T1.patternMatching_TE(G_, self.id)[i] for i in (0, 1, 25))
        before = t_.TE_count
        orig_TE(self, G_, t_)
        if t_.TE_count > before:
            s = steps[-1]
            s["h_to_i"] += 1
            s["h_to_i_surface"] += surface
            # inverted: the end on C4's side lies farther from C4's centre.
            cc = t_.cells[c4[1]].center
            s["h_to_i_inverted"] += math.dist(t_.vertices[v1[1]].r, cc) > math.dist(t_.vertices[v2[1]].r, cc)

    neovm.polygon.TE_transition = te

    if a.te_placement == "spheroid":
        orig_place = neovm.polygon.correct_vertex_positions_TE

        def place(self, t_, v1ID, v2ID, c4ID):
            orig_place(self, t_, v2ID, v1ID, c4ID)

        neovm.polygon.correct_vertex_positions_TE = place

    orig_tt = t.topological_transitions

    def topological_transitions(G_, DB):
        before = t.D_count
        r = orig_tt(G_, DB)
        s = steps[-1]
        s["divisions"] += t.D_count - before
        s["cells"] = t.Nc - t.num_removed_c
        s["t"] = round(t.Time, 6)
        now = pair_counts()
        prev = pairs_before[0]
        changes = sorted(((k, now.get(k, 0) - prev.get(k, 0)) for k in set(now) | set(prev)
                          if now.get(k, 0) != prev.get(k, 0)), key=pair_order)
        if changes:
            ev_out.write(f"{s['step']},{format_changes(changes)}\n")
        pairs_before[0] = now
        step_out.writerow(s)
        for f in files:
            f.flush()
        return r

    t.topological_transitions = topological_transitions

    # ---- steering: the decision list --------------------------------------
    if a.decisions:
        starts, planes = read_decisions(a.decisions)
        attempts = {}

        def initialize_cell_growth():
            # spheroid starts growth after its move: its step S's starts come
            # before the original's move of step S + 1, i.e. here.
            s = len(steps) - 1
            for name in starts.get(s, []):
                o = orig_of.get(name)
                # A cell born in step S did not exist at spheroid's step-S start.
                if o is None or born[name] >= s:
                    continue
                c = t.cells[o]
                if c.exist == 1 and 0 < c.boundary_cell <= t.live_layers:
                    c.growing = 1

        t.initialize_cell_growth = initialize_cell_growth

        class ListedUniform:
            """`random` for the original's module: `uniform` gives the
            components of the listed vectors while a division draws them."""

            def __init__(self):
                self.queue = None
                self.taken = 0

            def uniform(self, lo, hi):
                assert (lo, hi) == (-1, 1), (lo, hi)
                if self.queue is None:
                    raise ListExhausted("a uniform draw outside a division")
                if self.taken == len(self.queue):
                    raise ListExhausted(self.what + f": all {len(self.queue) // 3} listed planes rejected")
                self.taken += 1
                return self.queue[self.taken - 1]

            def __getattr__(self, name):
                return getattr(random, name)

        listed = ListedUniform()
        neovm.random = listed
        orig_division = neovm.cell.Division

        def division(self, G_, t_, DB):
            s = len(steps) - 1
            name = name_of[self.id]
            k = attempts.get(name, 0)
            attempts[name] = k + 1
            ws = planes.get((name, k))
            listed.what = f"{a.decisions}: division of cell {name} (attempt {k}) at step {s}"
            if ws is None:
                raise ListExhausted(listed.what + ": no plane listed")
            listed.queue = [x for w in ws for x in w]
            listed.taken = 0
            # The original's own axis: vertex mean of the cell minus that of the tissue.
            com = self.cell_center_manual(G_, t_)
            tc = t_.tumor_center()
            u = [com[i] - tc[i] for i in range(3)]
            existing = {c.id for c in t_.cells if c.exist == 1}
            ok = orig_division(self, G_, t_, DB)
            tries = listed.taken // 3
            listed.queue = None
            if not ok:
                return ok
            w = ws[tries - 1]
            n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
            new = [c.id for c in t_.cells if c.id not in existing and c.exist == 1]
            assert len(new) == 1, new
            new = new[0]
            centre = self.cell_center_manual(G_, t_)
            upper = sum(n[i] * (centre[i] - com[i]) for i in range(3)) > 0
            daughter = len(name_of)
            # spheroid: the dividing cell keeps its name for the upper side.
            keep, other = (self.id, new) if upper else (new, self.id)
            name_of[keep], name_of[other] = name, daughter
            orig_of[name], orig_of[daughter] = keep, other
            born[daughter] = s
            div_out.writerow({"step": s, "cell": name, "attempt": k, "try": tries - 1, "daughter": daughter})
            return ok

        neovm.cell.Division = division

    stopped = None
    with tempfile.TemporaryDirectory() as out_dir:
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                res = t.simulate(G, db, out_dir)
                if not res[0]:
                    stopped = "the original stopped (a failed division)"
            except ListExhausted as e:
                stopped = str(e)
    for f in files:
        f.close()
    if stopped:
        # the step that stopped is not written
        print(f"{a.out}: {stopped}, in step {len(steps) - 1}", file=sys.stderr)
        sys.exit(1)


def pair_order(change):
    """Pairs by their first name, then their second (the exterior last)."""
    (p, q), _ = change
    return (p, math.inf if q == "X" else q)


def format_changes(ch):
    """`a|b:+1 c|X:-1`: face-count changes per region pair."""
    return " ".join(f"{p}|{q}:{d:+d}" for (p, q), d in ch)


COLS = [
    "step", "t", "cells", "line", "area", "volume", "total", "tissue_volume", "exterior_area", "v",
    "i_to_h", "i_to_h_surface", "i_to_h_second_exterior", "h_to_i", "h_to_i_surface", "h_to_i_inverted",
    "divisions",
    "rej_end_regions_share_face", "rej_impossible_et", "rej_same_end_regions", "rej_ring_shares_edge",
]

if __name__ == "__main__":
    main()
