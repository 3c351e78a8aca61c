"""How long this process has spent compiling its kernels, and on how many threads they run.

The compiled loops are cached on disk (``cache=True``); the first run after an install
compiles them, which takes tens of seconds on a small machine. Reports give that time
apart from the rest so that a first run reads right.

Some kernels run their loop on all cores (``parallel=True``): they pay off on large
batches — a submap's likelihood grid, a global localization's thousands of particles —
but a closed loop calls them with one scan or one control cycle's worth at a time,
thousands of times a minute, and then waking the worker threads costs more than they
save (and they keep the other core busy spinning). :func:`serial_kernels` runs them on
the calling thread alone.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["compile_seconds", "serial_kernels"]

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


@contextmanager
def serial_kernels() -> Iterator[None]:
    """Run the parallel kernels called from this thread on it alone, until the block ends
    (the home mission: 63.6 s wall on two threads, 59.2 s on one, the same result)."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)
