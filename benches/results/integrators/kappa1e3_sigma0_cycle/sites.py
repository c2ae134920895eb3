"""Where the rearrangements of one run happen: the run of the integrators'
map at kappa_v = 1e3, sigma = 0 (start100.vt3d, 2 tau), stepped from Python;
after each step that made an I->H or H->I, the new short edges (shorter
than 2.5 l_new, not there before the step) locate the event. Events within
0.1 (in units of V0^(1/3)) of a site's first event are counted to that site.

    python sites.py START KIND DT [SEED]
"""
import sys

import numpy as np

import spheroid

start, kind, dt = sys.argv[1], sys.argv[2], float(sys.argv[3])
seed = int(sys.argv[4]) if len(sys.argv) > 4 else 8374896429454773166
cfg = spheroid.Config()
for k, v in {
    "mechanics.kappa_v": 1e3, "activity.sigma": 0.0, "seed": seed,
    "integrator.kind": kind, "integrator.dt": dt, "integrator.dt_max": dt,
}.items():
    cfg[k] = v
sim = spheroid.Simulation.from_mesh(start, cfg)


def short_midpoints():
    V, E = sim.vertices, sim.edges
    L = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    return V[E[L < 0.0025]].mean(axis=1)


events = []
prev, before = sim.counters, short_midpoints()
while sim.t < 2.0:
    sim.step(1)
    c = sim.counters
    after = short_midpoints()
    if (c["i_to_h"], c["h_to_i"]) != (prev["i_to_h"], prev["h_to_i"]):
        new = [p for p in after if len(before) == 0 or np.min(np.linalg.norm(before - p, axis=1)) > 1e-4]
        where = np.mean(new, axis=0) if new else None
        events.append((sim.t, c["i_to_h"] - prev["i_to_h"], c["h_to_i"] - prev["h_to_i"], where))
    prev, before = c, after
sites = []
for t, ih, hi, p in events:
    if p is None:
        continue
    for s in sites:
        if np.linalg.norm(s["p"] - p) < 0.1:
            s["ih"] += ih; s["hi"] += hi; s["t"].append(t)
            break
    else:
        sites.append({"p": p, "ih": ih, "hi": hi, "t": [t]})
sites.sort(key=lambda s: -(s["ih"] + s["hi"]))
c = sim.counters
print(f"{kind} dt = {dt:g}, seed {seed}: {c['i_to_h']} I->H, {c['h_to_i']} H->I, {c['divisions']} divisions in {c['steps']} steps")
print(f"{len(events)} steps with a rearrangement, {len(sites)} sites")
print("site (x, y, z) | I->H | H->I | first and last event t")
for s in sites:
    x, y, z = s["p"]
    print(f"({x:.3f}, {y:.3f}, {z:.3f}) | {s['ih']} | {s['hi']} | {s['t'][0]:.3f} .. {s['t'][-1]:.3f}")
