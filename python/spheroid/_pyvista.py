"""Meshes as PyVista unstructured grids of polyhedra (pyvista is optional)."""

from __future__ import annotations

import numpy as np


def to_pyvista(mesh):
    """An ``UnstructuredGrid`` with one VTK polyhedron per cell of ``mesh`` (a
    ``Simulation`` or a ``Mesh``) and its cells' data as cell arrays."""
    try:
        import pyvista as pv
    except ImportError as e:
        raise ImportError("to_pyvista needs pyvista: pip install pyvista") from e
    offsets, fverts, regions = mesh.faces()
    n_cells = mesh.n_cells
    # Each cell's faces, from the faces' two sides (-1: the exterior).
    owner = np.concatenate([regions[:, 0], regions[:, 1]])
    face = np.concatenate([np.arange(len(regions)), np.arange(len(regions))])
    keep = owner >= 0
    order = np.argsort(owner[keep], kind="stable")
    owner, face = owner[keep][order], face[keep][order]
    bounds = np.searchsorted(owner, np.arange(n_cells + 1))
    # VTK's polyhedron cells: [n_items, n_faces, n_pts, pts..., n_pts, pts...].
    cells = []
    for c in range(n_cells):
        item = [bounds[c + 1] - bounds[c]]
        for f in face[bounds[c] : bounds[c + 1]]:
            pts = fverts[offsets[f] : offsets[f + 1]]
            item.append(len(pts))
            item.extend(pts.tolist())
        cells.append(len(item))
        cells.extend(item)
    cell_types = np.full(n_cells, pv.CellType.POLYHEDRON, dtype=np.uint8)
    grid = pv.UnstructuredGrid(np.asarray(cells, dtype=np.int64), cell_types, np.asarray(mesh.vertices))
    for name, values in mesh.cell_data.items():
        grid.cell_data[name] = values
    return grid
