"""How long this process has spent compiling its kernels, and on how many threads they run.

The compiled loops are cached on disk (``cache=True``); the first run after an install
compiles them, which takes tens of seconds on a small machine. Reports give that time
apart from the rest so that a first run reads right.

Some kernels run their loop on all cores (``parallel=True``): they pay off on large
batches — a submap's likelihood grid, a global localization's thousands of particles —
but a closed loop calls them with one scan or one control cycle's worth at a time,
thousands of times a minute, and then waking the worker threads costs more than they
save (and they keep the other core busy spinning). :func:`serial_kernels` runs them on
the calling thread alone. Such kernels are written with :func:`parallel_kernel`: each comes
with a serial twin compiled from the same code, which is what a thread in
:func:`serial_kernels` (or a process limited to one thread) calls: the same loops, without
the thread pool's dispatch on every call, and a third of the time to compile.
"""

from __future__ import annotations

import threading
import time
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["ParallelKernel", "compile_seconds", "parallel_kernel", "serial_kernels"]

_state = {"listener": None}
_thread = threading.local()  # .serial: this thread is inside serial_kernels()

#: Suffix of a serial twin's name (``module.<kernel>_serial``).
SERIAL_SUFFIX = "_serial"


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
    outer = getattr(_thread, "serial", False)
    numba.set_num_threads(1)
    _thread.serial = True
    try:
        yield
    finally:
        _thread.serial = outer
        numba.set_num_threads(before)


class ParallelKernel:
    """A ``parallel=True`` kernel and its serial twin (see :func:`parallel_kernel`).

    Calling it runs ``serial`` in a thread inside :func:`serial_kernels` or in a process
    limited to one thread (``NUMBA_NUM_THREADS=1``), else ``parallel``.
    """

    def __init__(self, parallel: Any, serial: Any) -> None:
        import numba

        self.parallel = parallel
        self.serial = serial
        self._one_thread = int(numba.config.NUMBA_NUM_THREADS) == 1
        self.__doc__ = parallel.py_func.__doc__
        self.__name__ = parallel.py_func.__name__
        self.__qualname__ = parallel.py_func.__qualname__
        self.__module__ = parallel.py_func.__module__
        self.__wrapped__ = parallel.py_func

    def __call__(self, *args: Any) -> Any:
        if self._one_thread or getattr(_thread, "serial", False):
            return self.serial(*args)
        return self.parallel(*args)

    def __repr__(self) -> str:
        return f"<ParallelKernel {self.__module__}.{self.__qualname__}>"


def parallel_kernel(fn: Callable[..., Any]) -> ParallelKernel:
    """``njit(cache=True, parallel=True)`` for ``fn``, with a serial twin.

    The twin is ``njit(cache=True)`` of a copy of ``fn`` named ``<name>_serial`` (its own
    disk cache: numba keys a cache by the function's name and line, not by its flags);
    ``prange`` in it is a plain ``range``. Kernels that ``fn`` calls are shared.
    """
    from numba import njit

    twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + SERIAL_SUFFIX,
                              fn.__defaults__, fn.__closure__)
    twin.__qualname__ = fn.__qualname__ + SERIAL_SUFFIX
    twin.__module__ = fn.__module__
    twin.__doc__ = fn.__doc__
    return ParallelKernel(njit(cache=True, parallel=True)(fn), njit(cache=True)(twin))
