"""Type stubs of the compiled core (``spheroid._spheroid``)."""

from os import PathLike
from typing import Any, Optional, Protocol, Sequence, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_Vec3 = Sequence[float]

__version__: str

class _Progress(Protocol):
    def update(self, pos: int, total: int, msg: str) -> None: ...
    def close(self, msg: str) -> None: ...

_ProgressArg = Union[bool, None, _Progress]

class SimulationError(RuntimeError):
    """The dynamics failed: a non-finite force, an inverted or vanishing cell, an exploding step."""

class Config:
    """A run configuration: every key of ``configs/default.toml``, checked by the
    library as the command line checks a file and its ``--set`` overrides."""

    def __init__(self, overrides: Optional[dict[str, Any]] = None) -> None: ...
    @staticmethod
    def from_toml(path: _Path) -> Config:
        """Read a TOML file; missing keys take their defaults. ``FileNotFoundError``/``OSError`` if unreadable, ``ValueError`` if invalid."""
    @staticmethod
    def from_toml_str(text: str, source: str = "TOML text") -> Config: ...
    def to_toml(self) -> str:
        """The resolved configuration, every key (a run folder's ``config.toml``)."""
    @staticmethod
    def keys() -> list[str]: ...
    def __getitem__(self, key: str) -> Any: ...
    def __setitem__(self, key: str, value: Any) -> None:
        """Set a dotted key; ``ValueError`` with the command line's message if the key or value is bad."""
    def __contains__(self, key: str) -> bool: ...
    def copy(self) -> Config: ...

class Mesh:
    """A mesh read from a ``.vt3d`` or ``.vtu`` file (a snapshot, a final state, a start)."""

    @staticmethod
    def read(path: _Path) -> Mesh: ...
    n_cells: int
    n_vertices: int
    n_faces: int
    n_edges: int
    @property
    def vertices(self) -> npt.NDArray[np.float64]:
        """Vertex positions, ``(n_vertices, 3)``."""
    def faces(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """``(face_offsets, face_vertices, face_regions)``: face ``k`` is
        ``face_vertices[face_offsets[k]:face_offsets[k+1]]``; ``face_regions[k]``
        is ``[cell its normal points out of, other cell]``, ``-1`` the exterior."""
    @property
    def edges(self) -> npt.NDArray[np.int64]: ...
    @property
    def cell_volumes(self) -> npt.NDArray[np.float64]: ...
    @property
    def cell_data(self) -> dict[str, np.ndarray]:
        """A ``.vtu`` snapshot's cell arrays (``layer``, ``necrotic``, ``volume``, ``target_volume``, ``growing``)."""
    def reduced_volume(self) -> float: ...
    def reduced_perimeter(self, normal: _Vec3 = ..., sections: bool = False) -> Any: ...
    def side_histogram(self) -> dict[int, int]: ...
    def cross_section(self, normal: _Vec3 = ..., point: Optional[_Vec3] = None) -> dict[str, Any]: ...
    def to_pyvista(self) -> Any: ...
    def save(self, path: _Path) -> None: ...

class Simulation:
    """A simulation: the library's run state and the threads it steps on."""

    def __init__(self, config: Optional[Config] = None, *, threads: int = 1, progress: _ProgressArg = False) -> None:
        """The start of a run of ``config``, made as ``spheroid run`` makes it
        (the generated aggregate relaxed to rest, or the mesh of ``mesh.initial``)."""
    @staticmethod
    def from_mesh(path: _Path, config: Optional[Config] = None, *, threads: int = 1) -> Simulation: ...
    @staticmethod
    def restore(data: bytes, *, threads: int = 1) -> Simulation:
        """A simulation from ``checkpoint()`` bytes (or a ``checkpoint.cbor``); it goes on bit for bit."""
    def checkpoint(self) -> bytes: ...
    def step(self, n: int = 1) -> None:
        """``n`` steps with the GIL released; Ctrl-C stops at a step's end (``KeyboardInterrupt``)."""
    def run(
        self,
        target_cells: Optional[int] = None,
        t_max: Optional[float] = None,
        *,
        progress: _ProgressArg = True,
        out: Optional[_Path] = None,
    ) -> dict[str, Any]:
        """The run loop of ``spheroid run`` into ``out`` (or a temporary folder); returns the summary."""
    t: float
    n_cells: int
    n_vertices: int
    n_faces: int
    n_edges: int
    threads: int
    @property
    def counters(self) -> dict[str, int]: ...
    @property
    def config(self) -> Config: ...
    @property
    def summary(self) -> dict[str, Any]: ...
    @property
    def start(self) -> Optional[dict[str, Any]]: ...
    @property
    def timeseries(self) -> Any:
        """The rows the runs recorded: a pandas DataFrame with pandas, else a dict of arrays."""
    @property
    def cell_data(self) -> dict[str, np.ndarray]: ...
    @property
    def vertices(self) -> npt.NDArray[np.float64]: ...
    def set_vertices(self, positions: npt.ArrayLike) -> None:
        """Move the vertices; ``ValueError`` (state unchanged) for a wrong shape, a non-finite value or a cell whose volume would not stay positive."""
    def faces(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
    @property
    def edges(self) -> npt.NDArray[np.int64]: ...
    @property
    def edge_tensions(self) -> npt.NDArray[np.float64]: ...
    @property
    def face_classes(self) -> npt.NDArray[np.int8]:
        """0 exterior, 1 living–necrotic, 2 bulk."""
    @property
    def cell_volumes(self) -> npt.NDArray[np.float64]: ...
    @property
    def preferred_volumes(self) -> npt.NDArray[np.float64]: ...
    @property
    def layers(self) -> npt.NDArray[np.int64]: ...
    @property
    def living(self) -> npt.NDArray[np.bool_]: ...
    @property
    def growing(self) -> npt.NDArray[np.bool_]: ...
    def reduced_volume(self) -> float: ...
    def reduced_perimeter(self, normal: Optional[_Vec3] = None, sections: bool = False) -> Any:
        """``S`` of the central section normal to ``normal`` (default ``analysis.section_normal``;
        ``None`` if empty), or with ``sections=True`` the six-section
        ``{"mean", "std", "values", "normals"}`` (the time series' ``S6_mean``, ``S6_std``)."""
    def side_histogram(self) -> dict[int, int]: ...
    def cross_section(self, normal: Optional[_Vec3] = None, point: Optional[_Vec3] = None) -> dict[str, Any]:
        """The cut as polygons: ``loops`` (one ``(k, 3)`` array per cell loop), ``cells``
        (each loop's cell), ``areas``, ``outline``, and the plane ``point``, ``normal``, ``u``, ``v``."""
    def energy(self) -> dict[str, float]: ...
    def forces(self) -> npt.NDArray[np.float64]: ...
    def to_pyvista(self) -> Any: ...
    def save(self, path: _Path) -> None: ...

def sweep(
    file: _Path,
    out: _Path,
    *,
    jobs: Optional[int] = None,
    retry_failed: bool = False,
    progress: _ProgressArg = True,
) -> dict[str, Any]:
    """Run a sweep file's runs into ``out`` on ``jobs`` threads (default: one per core), as
    ``spheroid sweep FILE --out OUT`` does with processes: the same folders and results.
    Finished runs are skipped (failed ones too unless ``retry_failed``), the others resumed;
    Ctrl-C stops every run at a step's end (``KeyboardInterrupt``), each resumable. Returns
    ``{"runs", "finished", "finished_before", "failed": {folder: reason}, "skipped_failed", "held"}``."""

def collect(dir: _Path) -> dict[str, Any]:
    """Aggregate a sweep's finished runs as ``spheroid collect DIR`` (``collected.csv``,
    ``runs.csv``, ``sides.csv``, ``plots/``); returns the points and the counts of runs."""
def read_pvd(path: _Path) -> list[tuple[float, str]]: ...
def _panic_for_test(msg: str) -> None: ...
