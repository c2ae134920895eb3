"""A run folder as a Python object."""

from __future__ import annotations

import json
import os
from pathlib import Path

from . import _spheroid
from ._tables import frame, read_csv


class Snapshot:
    """One snapshot of a run: its time, its file, and its mesh (read on first use)."""

    def __init__(self, t: float, path: Path) -> None:
        self.t = t
        self.path = path
        self._mesh = None

    @property
    def mesh(self) -> "_spheroid.Mesh":
        if self._mesh is None:
            self._mesh = _spheroid.Mesh.read(self.path)
        return self._mesh

    def __repr__(self) -> str:
        return f"Snapshot(t={self.t}, path={str(self.path)!r})"


class Run:
    """A run folder that ``spheroid run``, ``Simulation.run(out=...)`` or a
    sweep wrote: ``summary`` (``summary.json`` as a dict; ``None`` while the
    run has not ended), ``timeseries`` and ``sides`` (DataFrames with pandas,
    else dicts of arrays), ``config``, ``start``, ``snapshots`` (``Snapshot``
    objects, meshes read on use) and ``final`` (the final tissue's ``Mesh``)."""

    def __init__(self, folder) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise FileNotFoundError(f"{self.folder}: not a run folder (no such folder)")
        if not (self.folder / "config.toml").is_file():
            raise ValueError(f"{self.folder}: not a run folder (no config.toml)")
        self._final = None

    def _json(self, name: str):
        p = self.folder / name
        if not p.is_file():
            return None
        with open(p) as f:
            return json.load(f)

    @property
    def summary(self):
        return self._json("summary.json")

    @property
    def start(self):
        return self._json("start.json")

    @property
    def config(self) -> "_spheroid.Config":
        return _spheroid.Config.from_toml(self.folder / "config.toml")

    @property
    def timeseries(self):
        return frame(read_csv(self.folder / "timeseries.csv"))

    @property
    def sides(self):
        return frame(read_csv(self.folder / "sides.csv"))

    @property
    def snapshots(self) -> list:
        pvd = self.folder / "snapshots.pvd"
        if not pvd.is_file():
            return []
        return [Snapshot(t, self.folder / f) for t, f in _spheroid.read_pvd(pvd)]

    @property
    def final(self) -> "_spheroid.Mesh":
        if self._final is None:
            p = self.folder / "final.vt3d"
            if not p.is_file():
                raise FileNotFoundError(f"{p}: the run has not finished (no final.vt3d)")
            self._final = _spheroid.Mesh.read(p)
        return self._final

    def resume(self, *, threads: int = 1) -> "_spheroid.Simulation":
        """The run's last checkpoint as a ``Simulation``."""
        with open(self.folder / "checkpoint.cbor", "rb") as f:
            return _spheroid.Simulation.restore(f.read(), threads=threads)

    def __repr__(self) -> str:
        s = self.summary
        status = s["status"] if s else "not ended"
        return f"Run({os.fspath(self.folder)!r}, {status})"


def load_run(folder) -> Run:
    """The run folder ``folder`` as a ``Run``."""
    return Run(folder)
