"""Where the rearrangements of one run happen: the run of the integrators'
map at kappa_v = 1e3, sigma = 0 (start100.vt3d, 2 tau), stepped from Python.

    python sites.py START KIND DT
        after each step that made an I->H or H->I, the new short edges
        (shorter than 2.5 l_new, not there before the step) locate the event;
        events within 0.1 (in units of V0^(1/3)) of a site's first event are
        counted to that site.
    python sites.py START KIND DT --track T0 T1 X Y Z
        from T0 to T1, every step with a rearrangement (anywhere) and every
        0.005 tau: the lengths of the edges shorter than 0.02 whose midpoints
        lie within 0.3 of (X, Y, Z).
"""
import argparse

import numpy as np

import spheroid

ap = argparse.ArgumentParser()
ap.add_argument("start")
ap.add_argument("kind")
ap.add_argument("dt", type=float)
ap.add_argument("--seed", type=int, default=8374896429454773166)
ap.add_argument("--track", type=float, nargs=5, metavar=("T0", "T1", "X", "Y", "Z"))
a = ap.parse_args()
cfg = spheroid.Config()
for k, v in {
    "mechanics.kappa_v": 1e3, "activity.sigma": 0.0, "seed": a.seed,
    "integrator.kind": a.kind, "integrator.dt": a.dt, "integrator.dt_max": a.dt,
}.items():
    cfg[k] = v
sim = spheroid.Simulation.from_mesh(a.start, cfg)


def lengths():
    V, E = sim.vertices, sim.edges
    return V, E, np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)


def short_midpoints():
    V, E, L = lengths()
    return V[E[L < 0.0025]].mean(axis=1)


def events(c, prev):
    return c["i_to_h"] - prev["i_to_h"], c["h_to_i"] - prev["h_to_i"]


def track(t0, t1, point):
    x, y, z = point
    print(f"{a.kind} dt = {a.dt:g}: edges shorter than 0.02 within 0.3 of ({x:g}, {y:g}, {z:g})")
    print("t | I->H, H->I in the step | their lengths")
    while sim.t < t0:
        sim.step(1)
    prev, last = sim.counters, -1
    while sim.t < t1:
        sim.step(1)
        c = sim.counters
        ev, prev = events(c, prev), c
        if int(sim.t / 0.005) != last or ev != (0, 0):
            last = int(sim.t / 0.005)
            V, E, L = lengths()
            mid = V[E].mean(axis=1)
            near = np.where((np.linalg.norm(mid - point, axis=1) < 0.3) & (L < 0.02))[0]
            ls = " ".join(f"{L[i]:.4f}" for i in sorted(near, key=lambda i: L[i]))
            print(f"{sim.t:.4f} | {ev[0]}, {ev[1]} | {ls}")


def sites():
    found = []
    prev, before = sim.counters, short_midpoints()
    while sim.t < 2.0:
        sim.step(1)
        c = sim.counters
        after = short_midpoints()
        ih, hi = events(c, prev)
        if (ih, hi) != (0, 0):
            new = [p for p in after if len(before) == 0 or np.min(np.linalg.norm(before - p, axis=1)) > 1e-4]
            if new:
                p = np.mean(new, axis=0)
                for s in found:
                    if np.linalg.norm(s["p"] - p) < 0.1:
                        s["ih"] += ih
                        s["hi"] += hi
                        s["t"].append(sim.t)
                        break
                else:
                    found.append({"p": p, "ih": ih, "hi": hi, "t": [sim.t]})
        prev, before = c, after
    found.sort(key=lambda s: -(s["ih"] + s["hi"]))
    c = sim.counters
    print(f"{a.kind} dt = {a.dt:g}, seed {a.seed}: {c['i_to_h']} I->H, {c['h_to_i']} H->I, "
          f"{c['divisions']} divisions in {c['steps']} steps; {len(found)} sites")
    print("site (x, y, z) | I->H | H->I | first and last event t")
    for s in found:
        x, y, z = s["p"]
        print(f"({x:.3f}, {y:.3f}, {z:.3f}) | {s['ih']} | {s['hi']} | {s['t'][0]:.3f} .. {s['t'][-1]:.3f}")


if a.track:
    track(a.track[0], a.track[1], np.array(a.track[2:]))
else:
    sites()
