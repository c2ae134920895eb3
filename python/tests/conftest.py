import os
import shutil
from pathlib import Path

import pytest

import spheroid

REPO = Path(__file__).resolve().parents[2]


def cli_binary():
    """The `spheroid` command line to compare against: $SPHEROID_BIN, else the
    repository's release build."""
    env = os.environ.get("SPHEROID_BIN")
    if env:
        if not Path(env).is_file():
            pytest.fail(f"SPHEROID_BIN={env}: no such file")
        return env
    for d in (os.environ.get("CARGO_TARGET_DIR"), REPO / "target"):
        if d and (Path(d) / "release" / "spheroid").is_file():
            return str(Path(d) / "release" / "spheroid")
    on_path = shutil.which("spheroid")
    if on_path:
        return on_path
    pytest.skip("no spheroid command line (build it with cargo build --release, or set SPHEROID_BIN)")


@pytest.fixture(scope="session")
def cli():
    return cli_binary()


def small_config(**over):
    """A short run with growth, divisions, fluctuations and several checkpoints."""
    cfg = spheroid.Config()
    base = {
        "mesh.cells": 20,
        "activity.sigma": 0.2,
        "proliferation.k0": 0.5,
        "run.target_cells": 28,
        "run.t_max": 1.5,
        "run.output_every": 0.25,
        "run.checkpoint_every": 0.2,
    }
    base.update(over)
    for k, v in base.items():
        cfg[k] = v
    return cfg


@pytest.fixture(scope="session")
def start():
    """A relaxed 20-cell start, made once (its checkpoint bytes)."""
    return spheroid.Simulation(small_config()).checkpoint()


@pytest.fixture()
def sim(start):
    return spheroid.Simulation.restore(start)
