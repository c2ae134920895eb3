"""Progress of a long call, in a terminal and in Jupyter alike.

The compiled core reports ``update(pos, total, msg)`` a few times a second and
``close(msg)`` at the end (it holds the GIL only for that). With tqdm installed
the bar is ``tqdm.auto``'s: a widget in Jupyter, a text bar in a terminal.
Without it, one line on ``sys.stderr`` rewritten in place with a carriage
return: a terminal shows it as a moving line and Jupyter, which captures
``sys.stderr`` of the kernel into the cell's output, shows it too (the Rust
side's own bars write to the process's file descriptor 2, which Jupyter does
not show: that is why the bar is drawn here, in Python).
"""

from __future__ import annotations

import sys
import time


class PlainProgress:
    """A one-line progress report on ``sys.stderr``."""

    def __init__(self, what: str) -> None:
        self.what = what
        self.start = time.monotonic()
        self.width = 0

    def _write(self, text: str, end: str = "") -> None:
        pad = " " * max(0, self.width - len(text))
        self.width = len(text)
        sys.stderr.write("\r" + text + pad + end)
        sys.stderr.flush()

    def update(self, pos: int, total: int, msg: str) -> None:
        el = time.monotonic() - self.start
        frac = pos / total if total else 0.0
        eta = f"{el * (1 - frac) / frac:.0f} s" if frac > 0 else "?"
        self._write(f"[{el:7.1f} s] {pos}/{total} {self.what} ({100 * frac:.1f} %), ETA {eta}, {msg}")

    def close(self, msg: str) -> None:
        self._write(f"[{time.monotonic() - self.start:7.1f} s] {msg}", end="\n")


class TqdmProgress:
    """A ``tqdm.auto`` bar."""

    def __init__(self, what: str) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=1, unit=" " + what, dynamic_ncols=True)

    def update(self, pos: int, total: int, msg: str) -> None:
        self.bar.total = max(total, 1)
        self.bar.n = min(pos, self.bar.total)
        self.bar.set_postfix_str(msg, refresh=False)
        self.bar.refresh()

    def close(self, msg: str) -> None:
        self.bar.set_postfix_str(msg, refresh=False)
        self.bar.close()


def make(progress, what: str):
    """The progress object for ``progress``: ``True`` (tqdm if installed, else
    a plain line), ``False``/``None`` (nothing), or an object of the caller's
    with ``update(pos, total, msg)`` and ``close(msg)``."""
    if progress is None or progress is False:
        return None
    if progress is True:
        try:
            return TqdmProgress(what)
        except ImportError:
            return PlainProgress(what)
    if hasattr(progress, "update") and hasattr(progress, "close"):
        return progress
    raise TypeError("progress: True, False, or an object with update(pos, total, msg) and close(msg)")
