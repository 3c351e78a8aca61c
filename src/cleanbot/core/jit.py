"""How long this process has spent compiling its kernels.

The compiled loops are cached on disk (``cache=True``); the first run after an install
compiles them, which takes tens of seconds on a small machine. Reports give that time
apart from the rest so that a first run reads right.
"""

from __future__ import annotations

import time

__all__ = ["compile_seconds"]

_state = {"listener": None}


def compile_seconds() -> float:
    """Seconds spent compiling kernels since the first call of this function (nested
    compilations counted once; loading from the cache does not count)."""
    if _state["listener"] is None:
        from numba.core import event

        class _Timer(event.Listener):
            def __init__(self) -> None:
                self.depth = 0
                self.t0 = 0.0
                self.total = 0.0

            def on_start(self, ev) -> None:
                if self.depth == 0:
                    self.t0 = time.perf_counter()
                self.depth += 1

            def on_end(self, ev) -> None:
                self.depth -= 1
                if self.depth == 0:
                    self.total += time.perf_counter() - self.t0

        _state["listener"] = _Timer()
        event.register("numba:compile", _state["listener"])
    return _state["listener"].total
