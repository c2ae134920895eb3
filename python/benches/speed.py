"""Speed of the Python package against the command line.

    python python/benches/speed.py WORK_DIR [--cli PATH] [--rounds N] [--big MESH]

1. ``sim.step(1000)`` against ``spheroid run`` of the same 1000 steps, from the
   same relaxed 2000-cell start (``spheroid init --cells 2000``, made once in
   WORK_DIR), one thread each, alternated ``--rounds`` times. The command
   line's cost of the steps is the CPU time of a 1001-step run minus that of a
   1-step run (the same start, outputs and final files), so reading the start
   and writing the files cancel out. Both are CPU times (user + system) of this
   one script: its own for Python, its children's for the command line.
2. Reading the arrays of a large tissue (``--big``, default a 10⁵-cell
   aggregate made in WORK_DIR by ``spheroid init --cells 100000 --no-relax``):
   wall time of each read, the best of 5.

Writes ``WORK_DIR/speed.json`` and prints a Markdown table.
"""

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import time
from pathlib import Path

import spheroid


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cli_run(cli, start, out, t_max):
    """CPU seconds of `spheroid run` of the start until t_max."""
    cpu0 = children_cpu()
    subprocess.run(
        [
            cli, "run", "--out", str(out), "--quiet",
            "--set", f"mesh.initial={start}",
            "--set", f"run.t_max={t_max}",
            "--set", "run.output_every=1000",
            "--set", "run.checkpoint_every=1000",
            "--set", "run.target_cells=1000000",
        ],
        check=True,
    )
    return children_cpu() - cpu0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work", type=Path)
    ap.add_argument("--cli", default=os.environ.get("SPHEROID_BIN", "target/release/spheroid"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--big", type=Path)
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    start = a.work / "start2000.vt3d"
    if not start.exists():
        subprocess.run([a.cli, "init", "--cells", "2000", "--out", str(start), "--quiet"], check=True)
    cfg = spheroid.Config()
    # 1000 steps of dt = 1e-3 (the 1001st lands on t = 1.001 within half a step).
    steps = 1000
    rounds = []
    for k in range(a.rounds):
        d = a.work / f"round{k}"
        if d.exists():
            subprocess.run(["rm", "-rf", str(d)], check=True)
        d.mkdir()
        one = cli_run(a.cli, start, d / "cli1", 1e-3)
        many = cli_run(a.cli, start, d / "cli1001", 1.001)
        cli_steps = json.loads((d / "cli1001" / "summary.json").read_text())["steps"]
        sim = spheroid.Simulation.from_mesh(start, cfg)
        sim.step(1)
        c0 = time.process_time()
        sim.step(steps)
        py = time.process_time() - c0
        rounds.append(
            {"cli_cpu_s": many - one, "cli_steps": cli_steps - 1, "python_cpu_s": py, "python_steps": steps}
        )
        print(f"round {k}: command line {many - one:.3f} s for {cli_steps - 1} steps, Python {py:.3f} s for {steps}")
    ratio = [r["python_cpu_s"] / r["python_steps"] / (r["cli_cpu_s"] / r["cli_steps"]) for r in rounds]

    big = a.big or a.work / "tissue100k.vt3d"
    if not big.exists():
        subprocess.run([a.cli, "init", "--cells", "100000", "--no-relax", "--out", str(big), "--quiet"], check=True)
    t0 = time.perf_counter()
    sim = spheroid.Simulation.from_mesh(big, cfg)
    load_s = time.perf_counter() - t0
    reads = {}
    for name, get in [
        ("vertices", lambda: sim.vertices),
        ("faces()", lambda: sim.faces()),
        ("edges", lambda: sim.edges),
        ("cell_volumes", lambda: sim.cell_volumes),
        ("layers", lambda: sim.layers),
        ("living", lambda: sim.living),
        ("face_classes", lambda: sim.face_classes),
        ("edge_tensions", lambda: sim.edge_tensions),
    ]:
        best = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            get()
            best = min(best, time.perf_counter() - t0)
        reads[name] = best * 1e3
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.system()}",
        "python": platform.python_version(),
        "spheroid": spheroid.__version__,
        "step_rounds": rounds,
        "step_cpu_ratio_python_over_cli": ratio,
        "step_cpu_ratio_median": statistics.median(ratio),
        "big_tissue": {
            "file": big.name,
            "cells": sim.n_cells,
            "vertices": sim.n_vertices,
            "faces": sim.n_faces,
            "edges": sim.n_edges,
            "from_mesh_s": load_s,
        },
        "array_read_ms": reads,
    }
    (a.work / "speed.json").write_text(json.dumps(result, indent=2) + "\n")
    print()
    print("| measure | value |")
    print("| --- | --- |")
    for r, q in zip(rounds, ratio):
        cli_ms = 1e3 * r["cli_cpu_s"] / r["cli_steps"]
        py_ms = 1e3 * r["python_cpu_s"] / r["python_steps"]
        print(f"| step at 2000 cells, CPU ms: command line / Python | {cli_ms:.3f} / {py_ms:.3f} (ratio {q:.3f}) |")
    print(f"| median ratio Python / command line | {statistics.median(ratio):.3f} |")
    b = result["big_tissue"]
    print(f"| {b['cells']}-cell tissue ({b['vertices']} vertices, {b['faces']} faces): from_mesh | {load_s:.2f} s |")
    for k, v in reads.items():
        print(f"| read `{k}` | {v:.1f} ms |")


if __name__ == "__main__":
    main()
