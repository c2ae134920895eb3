"""Speed of the Python package against the command line.

    python python/benches/speed.py WORK_DIR [--cli PATH] [--rounds N] [--big MESH] [--json FILE]

1. ``sim.step(1000)`` against the command line's 1000 steps of the same
   configuration (the default) from the same relaxed 2000-cell start
   (``spheroid init --cells 2000``, made once in WORK_DIR), one thread each,
   ``--rounds`` rounds in alternating order. The command line's cost of 1000
   steps is the CPU time of a ``spheroid run`` of 1001 steps minus that of a
   run of 1 step (the same start, outputs and final files cancel out), as
   this script's children's CPU time (user + system); a second estimate
   takes the difference of the two runs' own ``cpu_seconds`` (their
   ``summary.json``: the run loop alone, without the program's start and
   final pictures). Python's is this process's CPU time (every thread) over
   ``sim.step(1000)``, after one step that flattens the topology (as the
   runs' first step does in both of theirs).
2. The array reads of a 10⁵-cell tissue (``--big``, default a 10⁵-cell
   aggregate that ``spheroid init --cells 100000 --no-relax`` makes in
   WORK_DIR): the first read after ``Simulation.from_mesh`` (or
   ``Mesh.read``) and the best of 5 further reads, CPU time of this process
   (the reads run on its thread; wall time beside it). Beside them, in the
   same run, three NumPy operations on the arrays already read, as the
   floor of what walking the faces costs on this machine: a copy of
   ``face_vertices`` (writing as many bytes as ``faces()`` returns),
   ``vertices[face_vertices]`` (the corners' positions gathered in face
   order, as every face measure must read them) and the face centres from
   that gather (``np.add.reduceat``).

Writes the raw figures as JSON (``--json``, default WORK_DIR/speed.json) and
as CSV (``--csv``, default WORK_DIR/speed.csv: one figure a row, ``section,
subject, quantity, value, unit``) and prints the Markdown tables.
"""

import argparse
import csv
import json
import os
import platform
import resource
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import spheroid

STEPS = 1000


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cli_run(cli, start, out, t_max):
    """(children's CPU seconds, the summary) of `spheroid run` of the start until t_max."""
    cpu0 = children_cpu()
    subprocess.run(
        [
            cli, "run", "--out", str(out), "--quiet", "--threads", "1",
            "--set", f"mesh.initial={start}",
            "--set", f"run.t_max={t_max}",
            "--set", "run.output_every=1000",
            "--set", "run.checkpoint_every=1000",
            "--set", "run.target_cells=1000000",
        ],
        check=True,
    )
    cpu = children_cpu() - cpu0
    return cpu, json.loads((out / "summary.json").read_text())


def cli_steps(cli, start, d):
    """The command line's CPU seconds of STEPS steps (two estimates) and its step count."""
    dt = spheroid.Config()["integrator.dt"]
    one, s1 = cli_run(cli, start, d / "cli_1", dt)
    many, sn = cli_run(cli, start, d / f"cli_{STEPS + 1}", (STEPS + 1) * dt)
    steps = sn["steps"] - s1["steps"]
    assert steps == STEPS, f"{steps} steps"
    return many - one, sn["cpu_seconds"] - s1["cpu_seconds"]


def python_steps(start, cfg):
    sim = spheroid.Simulation.from_mesh(start, cfg)
    sim.step(1)
    c0 = time.process_time()
    sim.step(STEPS)
    return time.process_time() - c0


def reads(obj, names):
    """First read and best of 5 further reads of each attribute, in ms of
    this process's CPU time (the reads run on this thread) and of wall time."""
    out = {}
    for name in names:
        def get():
            x = getattr(obj, name)
            return x() if callable(x) else x

        def timed():
            c0, t0 = time.process_time(), time.perf_counter()
            get()
            return 1e3 * (time.process_time() - c0), 1e3 * (time.perf_counter() - t0)

        first_cpu, first_wall = timed()
        best = [timed() for _ in range(5)]
        out[name] = {
            "first_cpu_ms": first_cpu,
            "best_cpu_ms": min(c for c, _ in best),
            "first_wall_ms": first_wall,
            "best_wall_ms": min(w for _, w in best),
        }
    return out


SIM_READS = [
    "vertices", "faces", "edges", "edge_tensions", "face_classes", "cell_volumes",
    "preferred_volumes", "layers", "living", "growing", "cell_data",
]
MESH_READS = ["vertices", "faces", "edges", "cell_volumes"]


def numpy_floor(mesh):
    """The NumPy operations of the floor (see the module's docstring) on a
    mesh's arrays, timed as the reads are."""
    pos = mesh.vertices
    off, fv, _ = mesh.faces()
    counts = np.diff(off)[:, None]

    class Ops:
        def copy_of_face_vertices(self):
            return fv.copy()

        def gather_corner_positions(self):
            return pos[fv]

        def face_centres_from_the_gather(self):
            return np.add.reduceat(pos[fv], off[:-1], axis=0) / counts

    return reads(Ops(), list(NUMPY_FLOOR))


NUMPY_FLOOR = {
    "copy_of_face_vertices": "`face_vertices.copy()`",
    "gather_corner_positions": "`vertices[face_vertices]`",
    "face_centres_from_the_gather": "face centres, `np.add.reduceat` of the gather",
}


def write_csv(path, result):
    """One figure a row: section, subject, quantity, value, unit."""
    rows = []
    for k, r in enumerate(result["step_rounds"]):
        subject = f"round {k}"
        rows.append(("step", subject, "command line CPU", r["cli_cpu_s"], "s"))
        rows.append(("step", subject, "command line run loop CPU", r["cli_run_loop_cpu_s"], "s"))
        rows.append(("step", subject, "Python CPU", r["python_cpu_s"], "s"))
        rows.append(("step", subject, "Python / command line", r["ratio"], ""))
        rows.append(("step", subject, "Python / command line run loop", r["ratio_run_loop"], ""))
    rows.append(("step", "median", "Python / command line", result["ratio_median"], ""))
    rows.append(("step", "median", "Python / command line run loop", result["ratio_run_loop_median"], ""))
    b = result["big_tissue"]
    for q in ("cells", "vertices", "faces", "edges"):
        rows.append(("big tissue", b["file"], q, b[q], ""))
    rows.append(("big tissue", b["file"], "Simulation.from_mesh wall", b["from_mesh_s"], "s"))
    rows.append(("big tissue", b["file"], "Mesh.read wall", b["mesh_read_s"], "s"))
    for cls, reads_ in (
        ("Simulation", result["simulation_reads"]),
        ("Mesh", result["mesh_reads"]),
        ("NumPy", result["numpy_floor"]),
    ):
        for name, r in reads_.items():
            for q in ("first_cpu_ms", "best_cpu_ms", "first_wall_ms", "best_wall_ms"):
                rows.append(("read", f"{cls}.{name}", q[: -len("_ms")].replace("_", " "), r[q], "ms"))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["section", "subject", "quantity", "value", "unit"])
        for row in rows:
            w.writerow([f"{x:.6g}" if isinstance(x, float) else x for x in row])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work", type=Path)
    ap.add_argument("--cli", default=os.environ.get("SPHEROID_BIN", "target/release/spheroid"))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--big", type=Path)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--csv", type=Path)
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    start = a.work / "start2000.vt3d"
    if not start.exists():
        subprocess.run([a.cli, "init", "--cells", "2000", "--out", str(start), "--quiet"], check=True)
    cfg = spheroid.Config()
    rounds = []
    for k in range(a.rounds):
        d = a.work / f"round{k}"
        subprocess.run(["rm", "-rf", str(d)], check=True)
        d.mkdir()
        # Alternate which goes first (the machine's load drifts).
        if k % 2 == 0:
            cli, cli_loop = cli_steps(a.cli, start, d)
            py = python_steps(start, cfg)
        else:
            py = python_steps(start, cfg)
            cli, cli_loop = cli_steps(a.cli, start, d)
        r = {"cli_cpu_s": cli, "cli_run_loop_cpu_s": cli_loop, "python_cpu_s": py}
        r["ratio"] = py / cli
        r["ratio_run_loop"] = py / cli_loop
        rounds.append(r)
        print(
            f"round {k}: {STEPS} steps, CPU s: command line {cli:.3f} (run loop {cli_loop:.3f}), "
            f"Python {py:.3f}: ratio {r['ratio']:.3f} ({r['ratio_run_loop']:.3f})",
            flush=True,
        )

    big = a.big or a.work / "tissue100k.vt3d"
    if not big.exists():
        subprocess.run([a.cli, "init", "--cells", "100000", "--no-relax", "--out", str(big), "--quiet"], check=True)
    t0 = time.perf_counter()
    sim = spheroid.Simulation.from_mesh(big, cfg)
    from_mesh_s = time.perf_counter() - t0
    sim_reads = reads(sim, SIM_READS)
    del sim
    t0 = time.perf_counter()
    mesh = spheroid.Mesh.read(big)
    read_s = time.perf_counter() - t0
    mesh_reads = reads(mesh, MESH_READS)
    floor = numpy_floor(mesh)
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.system()}",
        "load_average_at_end": os.getloadavg(),
        "python": platform.python_version(),
        "spheroid": spheroid.__version__,
        "steps": STEPS,
        "start": {"file": start.name, "cells": spheroid.Mesh.read(start).n_cells},
        "step_rounds": rounds,
        "ratio_median": statistics.median(r["ratio"] for r in rounds),
        "ratio_run_loop_median": statistics.median(r["ratio_run_loop"] for r in rounds),
        "big_tissue": {
            "file": big.name,
            "cells": mesh.n_cells,
            "vertices": mesh.n_vertices,
            "faces": mesh.n_faces,
            "edges": mesh.n_edges,
            "from_mesh_s": from_mesh_s,
            "mesh_read_s": read_s,
        },
        "simulation_reads": sim_reads,
        "mesh_reads": mesh_reads,
        "numpy_floor": floor,
    }
    out = a.json or a.work / "speed.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    csv_out = a.csv or a.work / "speed.csv"
    write_csv(csv_out, result)
    print(f"\nwrote {out} and {csv_out}\n")
    print(f"| {STEPS} steps at {result['start']['cells']} cells, CPU s | command line | (its run loop) | Python | Python / command line | (/ run loop) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for k, r in enumerate(rounds):
        print(
            f"| round {k} | {r['cli_cpu_s']:.3f} | {r['cli_run_loop_cpu_s']:.3f} | {r['python_cpu_s']:.3f} "
            f"| {r['ratio']:.3f} | {r['ratio_run_loop']:.3f} |"
        )
    print(f"| median | | | | {result['ratio_median']:.3f} | {result['ratio_run_loop_median']:.3f} |")
    b = result["big_tissue"]
    print(f"\n{b['cells']} cells, {b['vertices']} vertices, {b['faces']} faces, {b['edges']} edges: "
          f"Simulation.from_mesh {from_mesh_s:.1f} s, Mesh.read {read_s:.1f} s\n")
    print("| read, CPU ms | Simulation: first | best of 5 | Mesh: first | best of 5 |")
    print("| --- | --- | --- | --- | --- |")
    for name in SIM_READS:
        s = sim_reads[name]
        m = mesh_reads.get(name)
        mt = f"{m['first_cpu_ms']:.1f} | {m['best_cpu_ms']:.1f}" if m else "| "
        label = f"{name}()" if name == "faces" else name
        print(f"| `{label}` | {s['first_cpu_ms']:.1f} | {s['best_cpu_ms']:.1f} | {mt} |")
    print("\n| NumPy on the arrays read, CPU ms | first | best of 5 |")
    print("| --- | --- | --- |")
    for name, label in NUMPY_FLOOR.items():
        r = floor[name]
        print(f"| {label} | {r['first_cpu_ms']:.1f} | {r['best_cpu_ms']:.1f} |")


if __name__ == "__main__":
    main()
