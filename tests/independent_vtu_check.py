#!/usr/bin/env python3
"""Read a .vtu with VTK's own XML reader and report every polyhedral cell's volume.

An independent check of spheroid's VTU writer (run by tests/vtu.rs when the `vtk`
Python package is importable; `pip install vtk`).

Usage: independent_vtu_check.py FILE.vtu
       independent_vtu_check.py --rewrite IN.vtu OUT.vtu   (VTK re-saves IN in its
       own default form: appended raw binary, zlib, its current polyhedron layout)

Prints `cells N`, `points N`, then one line per cell:
`cell I TYPE FAN_VOLUME VTK_VOLUME VALIDITY` where
  FAN_VOLUME  the divergence-theorem volume over the fan triangles (c_f, r_k, r_{k+1})
              of the faces as VTK parsed them (c_f = mean of the face's points), the
              definition spheroid uses; positive only if VTK sees outward loops;
  VTK_VOLUME  vtkPolyhedron.ComputeVolume() (VTK triangulates non-planar faces its
              own way, so it agrees with FAN_VOLUME only for planar faces);
  VALIDITY    vtkCellValidator's bit field (32 = faces oriented incorrectly).
Exit status 2 if the file cannot be read.
"""
import sys

try:
    import vtk
except ImportError:
    print("vtk not importable", file=sys.stderr)
    sys.exit(3)


def fan_volume(points, faces):
    """Volume of a closed surface of polygon loops (outward), fan about each centre."""
    # Reference point: the first face's centre keeps rounding small.
    def centre(f):
        n = len(f)
        return [sum(points[i][k] for i in f) / n for k in range(3)]

    o = centre(faces[0])
    vol = 0.0
    for f in faces:
        c = centre(f)
        n = len(f)
        for k in range(n):
            a = [points[f[k]][j] - c[j] for j in range(3)]
            b = [points[f[(k + 1) % n]][j] - c[j] for j in range(3)]
            t = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
            vol += sum((c[j] - o[j]) * t[j] for j in range(3)) / 6.0
    return vol


def rewrite(src, dst):
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(src)
    reader.Update()
    writer = vtk.vtkXMLUnstructuredGridWriter()
    writer.SetInputData(reader.GetOutput())
    writer.SetFileName(dst)
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()
    writer.SetCompressorTypeToZLib()
    return 0 if writer.Write() == 1 else 2


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--rewrite":
        return rewrite(sys.argv[2], sys.argv[3])
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(sys.argv[1])
    reader.Update()
    grid = reader.GetOutput()
    if grid is None or grid.GetNumberOfCells() == 0:
        print("VTK read no cells", file=sys.stderr)
        return 2
    validator = vtk.vtkCellValidator()
    validator.SetInputData(grid)
    validator.Update()
    states = validator.GetOutput().GetCellData().GetArray("ValidityState")
    pts = grid.GetPoints()
    points = [pts.GetPoint(i) for i in range(grid.GetNumberOfPoints())]
    print("cells", grid.GetNumberOfCells())
    print("points", grid.GetNumberOfPoints())
    for i in range(grid.GetNumberOfCells()):
        cell = grid.GetCell(i)
        ctype = cell.GetCellType()
        faces = []
        for k in range(cell.GetNumberOfFaces()):
            face = cell.GetFace(k)
            ids = face.GetPointIds()
            faces.append([ids.GetId(j) for j in range(ids.GetNumberOfIds())])
        fan = fan_volume(points, faces) if faces else float("nan")
        vtk_vol = cell.ComputeVolume() if ctype == 42 else float("nan")
        print("cell", i, ctype, repr(fan), repr(vtk_vol), int(states.GetTuple1(i)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
