#!/usr/bin/env python3
"""CPU time per step of the original Graph Vertex Model code on a state.

    time_original.py --gvm GVM/src --state STATE.vt3d --steps N [--lni 9] [--lam 1] [--gamma 1]

The original code is imported from --gvm (its src/; nothing of it is copied
into this repository) and runs N steps of h = 1e-3 from the state with growth
and fluctuations off (every V0 = 1, every line tension 1), as
`spheroid run` does with `proliferation.k0 = 0`. Its step is observed from
outside: the CPU clock (time.process_time) is read at the end of each step's
`topological_transitions`, so the per-step times exclude loading. Prints one
JSON object: cells, steps, and the CPU seconds of each step.
"""
import argparse
import contextlib
import io
import json
import os
import random
import sys
import tempfile
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--gvm", required=True)
    ap.add_argument("--state", required=True)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--gamma", type=float, default=1.0)
    ap.add_argument("--lni", type=float, default=9.0)
    ap.add_argument("--lam", type=int, default=1)
    a = ap.parse_args()
    sys.path.insert(0, os.path.abspath(a.gvm))
    import networkx as nx
    import neovm

    random.seed(1)
    with contextlib.redirect_stdout(io.StringIO()):
        t = neovm.tissue(a.state)
        G = nx.MultiDiGraph()
        db = neovm.database(G, t)
    h = 0.001
    t.Nsim, t.Nmax = 0, 10**9
    t.Tmax = (a.steps - 0.5) * h
    t.sig, t.division_rate = 0.0, 0.0
    t.g0_layer, t.live_layers, t.g0_boundary = a.lni, a.lam, a.gamma
    t.h, t.dg0, t.kM, t.kV = h, 1, 1, 100
    t.outFreq = 1e9
    for e in t.edges:
        e.sigma = 0.0
    marks = []
    inner = t.topological_transitions

    def timed(*args, **kw):
        r = inner(*args, **kw)
        marks.append(time.process_time())
        return r

    t.topological_transitions = timed
    start = time.process_time()
    with tempfile.TemporaryDirectory() as out, contextlib.redirect_stdout(io.StringIO()):
        t.simulate(G, db, out)
    steps = [b - a_ for a_, b in zip([start] + marks[:-1], marks)]
    print(json.dumps({"cells": len([c for c in t.cells if c.exist == 1]), "steps": len(steps), "cpu_s": steps}))


if __name__ == "__main__":
    main()
