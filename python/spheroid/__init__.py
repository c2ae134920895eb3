"""spheroid: a fast 3D vertex-model simulator for growing tumor spheroids.

The compiled core is the ``spheroid`` Rust library itself: the same
configuration checks, start, step, run loop, measures and files as the
``spheroid`` command line, so a configuration and seed give the same bits.

    import spheroid
    cfg = spheroid.Config()
    cfg["mesh.cells"] = 50
    sim = spheroid.Simulation(cfg)
    sim.run(target_cells=200)
    print(sim.reduced_volume(), sim.timeseries)

See docs/python.md in the repository.
"""

from ._spheroid import Config, Mesh, Simulation, SimulationError, __version__
from ._run import Run, Snapshot, load_run
from ._spheroid import collect, sweep

__all__ = [
    "Config",
    "Mesh",
    "Run",
    "Simulation",
    "SimulationError",
    "Snapshot",
    "collect",
    "load_run",
    "sweep",
    "__version__",
]
