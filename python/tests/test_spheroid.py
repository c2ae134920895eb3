"""The Python package against the library and the command line."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import spheroid
from conftest import small_config


def strip_clocks(summary):
    s = dict(summary)
    s.pop("wall_seconds")
    s.pop("cpu_seconds")
    return s


# ----- configuration ---------------------------------------------------------------


def test_config_reads_and_sets_keys_with_the_librarys_checks():
    cfg = spheroid.Config()
    assert cfg["mechanics.gamma_lni"] == 9.0
    assert cfg["mesh.cells"] == 50
    assert cfg["analysis.section_normal"] == [0.0, 0.0, 1.0]
    cfg["mechanics.gamma_lni"] = 9  # an integer where a float is expected
    assert cfg["mechanics.gamma_lni"] == 9.0 and isinstance(cfg["mechanics.gamma_lni"], float)
    cfg["proliferation.profile"] = "uniform"
    cfg["analysis.section_normal"] = np.array([1.0, 0.0, 0.0])
    assert cfg["analysis.section_normal"] == [1.0, 0.0, 0.0]
    assert "mechanics.kappa_v" in cfg and "mechanics.nope" not in cfg
    assert len(spheroid.Config.keys()) > 30
    again = spheroid.Config.from_toml_str(cfg.to_toml())
    assert again == cfg
    with pytest.raises(KeyError):
        cfg["mechanics.nope"]


@pytest.mark.parametrize(
    "key,value,cli_value",
    [
        ("mechanics.gamma_lnii", 9, "9"),
        ("mechanics.kappa_v", -1.0, "-1.0"),
        ("mesh.cells", "many", "many"),
        ("proliferation.profile", "cubic", "cubic"),
        ("rearrangement.l_new", 0.5, "0.5"),
    ],
)
def test_a_bad_key_or_value_raises_value_error_with_the_clis_message(cli, tmp_path, key, value, cli_value):
    cfg = spheroid.Config()
    with pytest.raises(ValueError) as e:
        cfg[key] = value
    out = subprocess.run(
        [cli, "run", "--out", str(tmp_path / "run"), "--quiet", "--set", f"{key}={cli_value}"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    cli_msg = out.stderr.strip()
    assert cli_msg.startswith("error: --set: "), cli_msg
    assert str(e.value) == "Config: " + cli_msg[len("error: --set: ") :]
    assert cfg == spheroid.Config(), "a refused value leaves the configuration as it was"


def test_config_files_and_their_errors(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[mechanics]\ngamma_lni = 3.0\n")
    assert spheroid.Config.from_toml(p)["mechanics.gamma_lni"] == 3.0
    with pytest.raises(FileNotFoundError, match="no.toml"):
        spheroid.Config.from_toml(tmp_path / "no.toml")
    p.write_text("[mechanics\n")
    with pytest.raises(ValueError, match=r"c\.toml: line 1: TOML syntax error"):
        spheroid.Config.from_toml(p)


# ----- the same bits as the command line -----------------------------------------------


def test_a_run_from_python_gives_the_summary_of_spheroid_run(cli, tmp_path):
    cfg = small_config()
    (tmp_path / "c.toml").write_text(cfg.to_toml())
    subprocess.run([cli, "run", str(tmp_path / "c.toml"), "--out", str(tmp_path / "cli"), "--quiet"], check=True)
    sim = spheroid.Simulation(cfg)
    summary = sim.run(out=tmp_path / "py", progress=False)
    want = json.loads((tmp_path / "cli" / "summary.json").read_text())
    got = json.loads((tmp_path / "py" / "summary.json").read_text())
    assert want["status"] == "finished" and want["steps"] > 300 and want["divisions"] > 0
    assert strip_clocks(got) == strip_clocks(want)
    assert strip_clocks(summary) == strip_clocks(want)
    for f in ["timeseries.csv", "sides.csv", "final.vt3d", "config.toml", "start.json"]:
        assert (tmp_path / "py" / f).read_bytes() == (tmp_path / "cli" / f).read_bytes(), f
    # Without a folder: the same run loop, in a temporary folder.
    mem = spheroid.Simulation(cfg)
    assert strip_clocks(mem.run(progress=False)) == strip_clocks(want)
    assert np.array_equal(mem.vertices, sim.vertices)
    # The run's rows, as the command line's table.
    ts = mem.timeseries
    cli_ts = spheroid.load_run(tmp_path / "cli").timeseries
    for col in ["t", "cells", "v", "S", "energy", "divisions", "S6_mean"]:
        np.testing.assert_array_equal(np.asarray(ts[col]), np.asarray(cli_ts[col]))


def test_measures_are_the_runs(tmp_path):
    sim = spheroid.Simulation(small_config())
    s = sim.run(progress=False)
    assert sim.reduced_volume() == s["v"]
    assert sim.reduced_perimeter() == s["S"]
    six = sim.reduced_perimeter(sections=True)
    assert six["mean"] == s["S6_mean"] and six["std"] == s["S6_std"]
    assert len(six["values"]) == 6 and six["normals"].shape == (6, 3)
    assert {str(k): v for k, v in sim.side_histogram().items()} == s["side_histogram"]
    # Evaluated again after the final checkpoint's fresh layout: the same
    # terms added up in another order.
    assert sim.energy()["total"] == pytest.approx(s["energy"], rel=1e-13)
    assert sim.n_cells == s["cells"] and sim.t == s["t"]
    c = sim.counters
    assert (c["divisions"], c["i_to_h"], c["h_to_i"], c["steps"]) == (
        s["divisions"],
        s["i_to_h"],
        s["h_to_i"],
        s["steps"],
    )
    sec = sim.cross_section()
    assert len(sec["loops"]) == len(sec["cells"]) > 0
    assert all(a > 0 for a in sec["areas"])
    outline_area = 0.0
    for loop in sec["outline"]:
        q = loop - sec["point"]
        cr = np.cross(q, np.roll(q, -1, axis=0)) @ sec["normal"]
        outline_area += 0.5 * cr.sum()
    assert outline_area == pytest.approx(sum(sec["areas"]), rel=1e-9)
    with pytest.raises(ValueError, match="non-zero"):
        sim.cross_section(normal=[0, 0, 0])


# ----- arrays ----------------------------------------------------------------------------


def test_arrays_describe_the_tissue(sim):
    x = sim.vertices
    assert x.shape == (sim.n_vertices, 3) and x.dtype == np.float64
    offsets, fv, regions = sim.faces()
    assert offsets.shape == (sim.n_faces + 1,) and offsets[-1] == len(fv)
    assert regions.shape == (sim.n_faces, 2)
    assert fv.min() >= 0 and fv.max() < sim.n_vertices
    # Cell volumes from the arrays alone (each face a fan about its vertex
    # mean, its normal out of regions[:, 0]) against the library's.
    vol = np.zeros(sim.n_cells)
    for f in range(sim.n_faces):
        p = x[fv[offsets[f] : offsets[f + 1]]]
        c = p.mean(axis=0)
        w = sum(np.dot(c, np.cross(p[k], p[(k + 1) % len(p)])) for k in range(len(p))) / 6.0
        a, b = regions[f]
        if a >= 0:
            vol[a] += w
        if b >= 0:
            vol[b] -= w
    np.testing.assert_allclose(vol, sim.cell_volumes, rtol=1e-10)
    # The surface cells are layer 1; living = layer <= lambda.
    surface = np.unique(regions[(regions == -1).any(axis=1)].max(axis=1))
    layers = sim.layers
    assert (layers[surface] == 1).all() and (np.delete(layers, surface) > 1).all()
    np.testing.assert_array_equal(sim.living, layers <= sim.config["proliferation.lambda"])
    # Every side of every face is an edge.
    edges = {tuple(sorted(e)) for e in sim.edges.tolist()}
    assert len(edges) == sim.n_edges == len(sim.edge_tensions)
    for f in range(0, sim.n_faces, 7):
        loop = fv[offsets[f] : offsets[f + 1]].tolist()
        for k in range(len(loop)):
            assert tuple(sorted((loop[k], loop[(k + 1) % len(loop)]))) in edges
    classes = sim.face_classes
    np.testing.assert_array_equal(classes == 0, (regions == -1).any(axis=1))
    assert sim.preferred_volumes.shape == sim.growing.shape == (sim.n_cells,)
    assert sim.forces().shape == x.shape


def test_saved_meshes_read_back_in_the_same_order(sim, tmp_path):
    for name in ["t.vt3d", "t.vtu"]:
        sim.save(tmp_path / name)
        m = spheroid.Mesh.read(tmp_path / name)
        np.testing.assert_array_equal(m.vertices, sim.vertices)

        def loops(x):
            off, fv, _ = x.faces()
            return sorted(tuple(sorted(fv[off[k] : off[k + 1]])) for k in range(len(off) - 1))

        # The files keep the vertices' order; faces may come in another one.
        assert loops(m) == loops(sim)
        assert m.reduced_volume() == pytest.approx(sim.reduced_volume(), rel=1e-13)
    mesh = spheroid.Mesh.read(tmp_path / "t.vtu")
    data = mesh.cell_data
    np.testing.assert_array_equal(data["layer"], sim.layers)
    # The snapshot's volumes are the simulation's to the bit (the same
    # computation); the mesh read back (its faces in the file's order, summed
    # in another) gives them up to rounding.
    np.testing.assert_array_equal(data["volume"], sim.cell_volumes)
    np.testing.assert_allclose(mesh.cell_volumes, sim.cell_volumes, rtol=1e-12)
    with pytest.raises(ValueError, match="must end in .vt3d or .vtu"):
        sim.save(tmp_path / "t.obj")


def test_set_vertices_is_checked(sim):
    x = sim.vertices
    v = sim.cell_volumes
    sim.set_vertices(1.01 * x)
    np.testing.assert_allclose(sim.cell_volumes, 1.01**3 * v, rtol=1e-12)
    with pytest.raises(ValueError, match=r"shape \(%d, 3\)" % len(x)):
        sim.set_vertices(x[:-1])
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="row 3 is not finite"):
        sim.set_vertices(bad)
    before = sim.vertices
    with pytest.raises(ValueError, match="refused"):
        sim.set_vertices(np.zeros_like(x))
    np.testing.assert_array_equal(sim.vertices, before)
    sim.step(5)


def test_reading_arrays_between_steps_changes_nothing(start):
    alone, read = spheroid.Simulation.restore(start), spheroid.Simulation.restore(start)
    # Past the first division (after about 1300 steps).
    for _ in range(60):
        alone.step(30)
        read.step(30)
        read.cell_volumes, read.faces(), read.energy()
    assert alone.counters == read.counters and alone.counters["divisions"] > 0
    np.testing.assert_array_equal(alone.vertices, read.vertices)


# ----- checkpoints, files, errors ----------------------------------------------------------


def test_checkpoint_and_restore_are_bitwise(sim):
    sim.step(150)
    data = sim.checkpoint()
    assert isinstance(data, bytes) and data.startswith(b"SPHEROID-CKPT-1\n")
    other = spheroid.Simulation.restore(data)
    assert other.checkpoint() == data
    sim.step(250)
    other.step(250)
    np.testing.assert_array_equal(sim.vertices, other.vertices)
    assert sim.counters == other.counters
    assert sim.checkpoint() == other.checkpoint()
    with pytest.raises(ValueError, match="checksum"):
        spheroid.Simulation.restore(data[:-1] + bytes([data[-1] ^ 1]))
    with pytest.raises(ValueError, match="header"):
        spheroid.Simulation.restore(b"junk")


def test_library_errors_are_python_exceptions(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.vt3d"):
        spheroid.Mesh.read(tmp_path / "nothing.vt3d")
    (tmp_path / "bad.vt3d").write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="bad.vt3d"):
        spheroid.Mesh.read(tmp_path / "bad.vt3d")
    with pytest.raises(ValueError, match="bad.vt3d"):
        spheroid.Simulation.from_mesh(tmp_path / "bad.vt3d")
    with pytest.raises(ValueError, match="threads"):
        spheroid.Simulation.restore(spheroid.Simulation(small_config(**{"mesh.cells": 10})).checkpoint(), threads=0)
    with pytest.raises(RuntimeError, match="internal error in spheroid.*boom"):
        spheroid._spheroid._panic_for_test("boom")
    assert not issubclass(RuntimeError, BaseException) or issubclass(RuntimeError, Exception)


def test_a_failing_step_raises_and_the_state_is_refused_until_restored(sim):
    good = sim.checkpoint()
    # Every cell 27 times its preferred volume: the volume term's forces
    # make the next explicit step explode.
    sim.set_vertices(3.0 * sim.vertices)
    with pytest.raises(spheroid.SimulationError, match="exploding step"):
        sim.step(10)
    with pytest.raises(spheroid.SimulationError, match="restore a checkpoint"):
        sim.step(1)
    spheroid.Simulation.restore(good).step(3)


def test_from_mesh_starts_from_the_file(sim, tmp_path):
    sim.save(tmp_path / "s.vt3d")
    other = spheroid.Simulation.from_mesh(tmp_path / "s.vt3d", small_config())
    np.testing.assert_array_equal(other.vertices, sim.vertices)
    assert other.config["mesh.initial"] == str(tmp_path / "s.vt3d")
    assert other.start["source"]["file"] == str(tmp_path / "s.vt3d")


def test_load_run_reads_a_run_folder(tmp_path):
    sim = spheroid.Simulation(small_config())
    sim.run(out=tmp_path / "r", progress=False)
    run = spheroid.load_run(tmp_path / "r")
    assert run.summary["status"] == "finished"
    assert run.summary["cells"] == sim.n_cells
    ts = run.timeseries
    assert list(np.asarray(ts["t"]))[0] == 0.0 and len(ts["t"]) == len(run.snapshots)
    snap = run.snapshots[-1]
    assert snap.t == sim.t and snap.mesh.n_cells == sim.n_cells
    np.testing.assert_array_equal(snap.mesh.cell_data["layer"], sim.layers)
    assert run.final.n_cells == sim.n_cells
    np.testing.assert_array_equal(run.final.vertices, sim.vertices)
    assert run.config == sim.config
    assert run.resume().t == sim.t
    with pytest.raises(FileNotFoundError):
        spheroid.load_run(tmp_path / "none")
    with pytest.raises(ValueError, match="not empty|already exists"):
        spheroid.Simulation(small_config()).run(out=tmp_path / "r", progress=False)


def test_timeseries_is_a_dataframe_when_pandas_is_installed(tmp_path):
    sim = spheroid.Simulation(small_config(**{"run.t_max": 0.5}))
    sim.run(progress=False)
    ts = sim.timeseries
    try:
        import pandas as pd
    except ImportError:
        assert isinstance(ts, dict) and isinstance(ts["v"], np.ndarray)
        return
    assert isinstance(ts, pd.DataFrame)
    np.testing.assert_allclose(ts["t"], [0.0, 0.25, 0.5], atol=1e-12)


# ----- studies ----------------------------------------------------------------------------

SWEEP = """
replicas = 1
[base]
seed = 3
[base.mesh]
cells = 20
[base.activity]
sigma = 0.2
[base.proliferation]
k0 = 0.5
[base.run]
target_cells = 10000
t_max = 3.0
output_every = 0.05
checkpoint_every = 0.2
[grid]
"mechanics.gamma_lni" = [1.0, 9.0]
"""

def python_taking_ctrl_c(script):
    """`python -c script` with SIGINT's default disposition, so that Python
    installs its KeyboardInterrupt handler: it leaves SIGINT ignored when the
    process inherits it ignored (a job started in the background of a
    non-interactive shell, as CI may be)."""
    return subprocess.Popen(
        [sys.executable, "-c", script],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


SWEEP_CTRL_C = """
import spheroid
try:
    spheroid.sweep({file!r}, {out!r}, jobs=2, progress=False)
    print("not interrupted", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def test_a_sweep_from_python_is_spheroid_sweep_stops_resumes_and_skips_finished_runs(cli, tmp_path):
    file, cli_out, py_out = tmp_path / "s.toml", tmp_path / "cli", tmp_path / "py"
    file.write_text(SWEEP)
    subprocess.run([cli, "sweep", str(file), "--out", str(cli_out), "--jobs", "2", "--quiet"], check=True)
    folders = [r["folder"] for r in json.loads((cli_out / "sweep.json").read_text())["runs"]]
    assert len(folders) == 2
    # Ctrl-C while both runs are under way (each has written rows; a row every
    # 0.05 τ of 3 τ, so that neither can have finished when the other has
    # begun: on an idle machine a run takes well under a second)...
    script = SWEEP_CTRL_C.format(file=str(file), out=str(py_out))
    p = python_taking_ctrl_c(script)

    def rows(f):
        ts = py_out / f / "timeseries.csv"
        return len(ts.read_text().splitlines()) - 1 if ts.exists() else 0

    try:
        deadline = time.monotonic() + 120
        while not all(rows(f) >= 2 for f in folders) and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0 and out.strip() == "interrupted", out + err
    # ...leaves every run resumable: a checkpoint, no summary.
    for f in folders:
        assert (py_out / f / "checkpoint.cbor").is_file() and not (py_out / f / "summary.json").exists(), f
    # Called again, the sweep goes on: the command line's results.
    r = spheroid.sweep(file, py_out, jobs=2, progress=False)
    assert r == {"runs": 2, "finished": 2, "finished_before": 0, "failed": {}, "skipped_failed": 0, "held": []}
    for f in folders:
        want = json.loads((cli_out / f / "summary.json").read_text())
        got = json.loads((py_out / f / "summary.json").read_text())
        assert want["status"] == "finished" and want["steps"] > 2000, f
        assert strip_clocks(got) == strip_clocks(want), f
        for name in ["config.toml", "start.json", "timeseries.csv", "sides.csv", "final.vt3d"]:
            assert (py_out / f / name).read_bytes() == (cli_out / f / name).read_bytes(), (f, name)
    # Once more: every run is finished, nothing runs.
    before = {f: (py_out / f / "summary.json").read_bytes() for f in folders}
    r = spheroid.sweep(file, py_out, jobs=2, progress=False)
    assert (r["finished"], r["finished_before"]) == (0, 2)
    assert {f: (py_out / f / "summary.json").read_bytes() for f in folders} == before
    # collect, as the command line's.
    c = spheroid.collect(py_out)
    assert (c["finished"], c["failed"], c["pending"]) == (2, 0, 0) and len(c["points"]) == 2
    subprocess.run([cli, "collect", str(cli_out), "--quiet"], check=True)
    assert (py_out / "collected.csv").read_bytes() == (cli_out / "collected.csv").read_bytes()


def test_a_failed_run_of_a_sweep_is_recorded_and_the_others_finish(tmp_path):
    (tmp_path / "s.toml").write_text(
        'replicas = 1\n[base]\n[base.mesh]\ncells = 20\n[base.run]\nt_max = 0.1\n'
        '[grid]\n"mesh.initial" = ["generate", "no/such/mesh.vt3d"]\n'
    )
    r = spheroid.sweep(tmp_path / "s.toml", tmp_path / "out", jobs=2, progress=False)
    assert (r["finished"], len(r["failed"])) == (1, 1), r
    [(folder, why)] = r["failed"].items()
    assert "no/such/mesh.vt3d" in why, why
    assert (tmp_path / "out" / folder / "failed.txt").read_text().strip() == why
    assert "error: " in (tmp_path / "out" / folder / "log.txt").read_text()
    # Skipped next time, unless retried.
    r = spheroid.sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)
    assert (r["finished_before"], r["skipped_failed"], r["failed"]) == (1, 1, {})
    r = spheroid.sweep(tmp_path / "s.toml", tmp_path / "out", retry_failed=True, progress=False)
    assert list(r["failed"]) == [folder]


def test_sweep_errors_are_python_exceptions(tmp_path):
    with pytest.raises(FileNotFoundError, match="none.toml"):
        spheroid.sweep(tmp_path / "none.toml", tmp_path / "out")
    (tmp_path / "s.toml").write_text(SWEEP.replace('"mechanics.gamma_lni"', '"mechanics.gamma_lnii"'))
    with pytest.raises(ValueError, match="gamma_lnii"):
        spheroid.sweep(tmp_path / "s.toml", tmp_path / "out")
    (tmp_path / "s.toml").write_text(SWEEP)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "sweep.json").write_text("{}")
    with pytest.raises(ValueError, match="not a sweep manifest"):
        spheroid.sweep(tmp_path / "s.toml", tmp_path / "out")
    with pytest.raises(ValueError, match="jobs"):
        spheroid.sweep(tmp_path / "s.toml", tmp_path / "out", jobs=0)


# ----- threads, signals, progress -------------------------------------------------------


def test_the_gil_is_released_while_stepping():
    done = threading.Event()
    ticks = 0
    # Without growth, every step costs the same: enough for about two seconds.
    sim = spheroid.Simulation(small_config(**{"proliferation.k0": 0.0}))
    sim.step(1)
    t0 = time.monotonic()
    sim.step(200)
    n = int(2.0 * 200 / (time.monotonic() - t0)) + 1

    def stepping():
        sim.step(n)
        done.set()

    th = threading.Thread(target=stepping)
    t0 = time.monotonic()
    th.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    th.join()
    elapsed = time.monotonic() - t0
    # With the GIL held, this thread would not run until the steps ended
    # (a tick or two at most); released, it ticks every millisecond or so.
    assert ticks > 20, f"{ticks} ticks in {elapsed:.2f} s"


CTRL_C = """
import sys, spheroid
sys.path.insert(0, {tests!r})
from conftest import small_config
sim = spheroid.Simulation.restore(open({start!r}, "rb").read())
print("ready", flush=True)
try:
    if {use_run}:
        sim.run(target_cells=10**6, t_max=10**6, out={out!r}, progress=False)
    else:
        sim.step(10**8)
    print("not interrupted", flush=True)
except KeyboardInterrupt:
    steps = sim.counters["steps"]
    sim.step(10)
    assert sim.counters["steps"] == steps + 10
    if {use_run}:
        sim.run(t_max=sim.t + 0.05, out={out!r}, progress=False)
    print("interrupted at step", steps, "and usable", flush=True)
"""


@pytest.mark.parametrize("use_run", [False, True])
def test_ctrl_c_stops_at_a_step_boundary_and_the_state_stays_usable(start, tmp_path, use_run):
    (tmp_path / "start.cbor").write_bytes(start)
    script = CTRL_C.format(
        tests=str(Path(__file__).parent),
        start=str(tmp_path / "start.cbor"),
        use_run=use_run,
        out=str(tmp_path / "run"),
    )
    p = python_taking_ctrl_c(script)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        # Uninterrupted, the stepping would go on for hours: within the
        # timeout, only a Ctrl-C that took effect lets the process print and end.
        out, err = p.communicate(timeout=180)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert "interrupted at step" in out and "usable" in out, out + err


class Recorder:
    def __init__(self):
        self.updates, self.closed = [], None

    def update(self, pos, total, msg):
        self.updates.append((pos, total, msg))

    def close(self, msg):
        self.closed = msg


def test_progress_reports_to_an_object_and_to_stderr(sim, capsys, monkeypatch):
    r = Recorder()
    sim.run(t_max=sim.t + 0.3, progress=r)
    assert r.updates and r.closed.startswith("finished")
    assert all(total == 1000 for _, total, _ in r.updates)
    # Without tqdm: a plain line on sys.stderr (what Jupyter shows).
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    sim.run(t_max=sim.t + 0.3, progress=True)
    assert "finished" in capsys.readouterr().err
    with pytest.raises(TypeError):
        sim.run(progress=42)


# ----- optional: PyVista ------------------------------------------------------------------


def test_to_pyvista(sim):
    pv = pytest.importorskip("pyvista", reason="pyvista is not installed: to_pyvista is not checked")
    grid = sim.to_pyvista()
    assert isinstance(grid, pv.UnstructuredGrid)
    assert grid.n_cells == sim.n_cells and grid.n_points == sim.n_vertices
    np.testing.assert_array_equal(grid.cell_data["layer"], sim.layers)
    vols = grid.compute_cell_sizes(length=False, area=False, volume=True).cell_data["Volume"]
    np.testing.assert_allclose(np.abs(vols), sim.cell_volumes, rtol=0.05)
