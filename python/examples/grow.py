"""Grow a small spheroid from Python and plot it.

    python grow.py [OUT_DIR]

Starts from a relaxed 50-cell aggregate, grows it to 200 cells with the
published parameters (Γ_LNI = 9, λ = 1) and writes, in OUT_DIR (default
``grow_out``): ``reduced_volume.png`` (v against time) and
``cross_section.png`` (the central section, living cells light, necrotic
cells dark), and the run folder ``run/``. Needs matplotlib (the package
itself does not).
"""

import sys
from pathlib import Path

try:
    import matplotlib
except ImportError:
    sys.exit("grow.py plots with matplotlib, which the package does not need: pip install matplotlib")

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection

import spheroid

out = Path(sys.argv[1] if len(sys.argv) > 1 else "grow_out")
out.mkdir(parents=True, exist_ok=True)

cfg = spheroid.Config()
cfg["mesh.cells"] = 50
cfg["run.output_every"] = 1.0
sim = spheroid.Simulation(cfg, progress=True)
summary = sim.run(target_cells=200, out=out / "run")
print(f"{summary['cells']} cells at t = {summary['t']:.2f}: v = {summary['v']:.4f}, S = {summary['S']:.4f}")

# v(t), from the run's time series (a DataFrame with pandas, else a dict).
ts = sim.timeseries
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(np.asarray(ts["t"]), np.asarray(ts["v"]), marker="o", ms=3)
ax.set_xlabel("t (τ)")
ax.set_ylabel("reduced volume v")
ax.set_title(f"growth from 50 to {sim.n_cells} cells")
fig.tight_layout()
fig.savefig(out / "reduced_volume.png", dpi=150)

# The central cross-section, cells coloured by living or necrotic.
sec = sim.cross_section()
u, v, p = sec["u"], sec["v"], sec["point"]
polys = [np.column_stack([(loop - p) @ u, (loop - p) @ v]) for loop in sec["loops"]]
living = sim.living[sec["cells"]]
fig, ax = plt.subplots(figsize=(5, 5))
ax.add_collection(
    PolyCollection(polys, facecolors=np.where(living, "#f4b183", "#7f6000"), edgecolors="k", linewidths=0.6)
)
for loop in sec["outline"]:
    q = np.column_stack([(loop - p) @ u, (loop - p) @ v])
    ax.plot(*np.vstack([q, q[:1]]).T, color="crimson", lw=1.5)
ax.set_aspect("equal")
ax.autoscale_view()
ax.set_title(f"central section: S = {sim.reduced_perimeter():.3f}")
fig.tight_layout()
fig.savefig(out / "cross_section.png", dpi=150)
print(f"wrote {out / 'reduced_volume.png'} and {out / 'cross_section.png'}")
