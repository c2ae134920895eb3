"""Tables as pandas DataFrames when pandas is installed, else dicts of arrays."""

from __future__ import annotations

import csv

import numpy as np


def frame(columns: dict):
    """A DataFrame of ``columns`` (name → array), or the dict itself without pandas."""
    try:
        import pandas as pd
    except ImportError:
        return columns
    return pd.DataFrame(columns)


def _column(values: list[str]):
    for kind in (np.int64, np.float64):
        try:
            return np.array(values, dtype=kind)
        except ValueError:
            continue
    return np.array(values, dtype=object)


def read_csv(path) -> dict:
    """A CSV table that spheroid wrote, as name → array (integers, floats, or
    strings where a column holds text such as ``layers``, ``1;3;5``)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    return {name: _column([r[k] for r in body]) for k, name in enumerate(header)}
