"""Compile the kernels before the mission needs them, on the core it leaves idle.

The first run after an install compiles every kernel it calls (about 35 s on this
project's two-core machine) and caches it on disk. A closed loop runs on one thread
(:func:`cleanbot.core.jit.serial_kernels`), so the other core is free: a long command
starts :func:`background_warmup`, a second process that compiles the kernels the
mission calls, in the reverse order of their first use, into the same cache. The mission
compiles from the front as it goes, takes from the cache what the second process has
already written, and the two meet halfway: the first ``cleanbot demo`` on the home world
took 79.4 s wall with 35.1 s of compiling, and 54.8 s with 15.0 s of it when warmed
this way. With a warm cache the second process finds its first kernel cached and stops.

The kernels and their signatures come from ``data/kernels.json``, recorded from a
``cleanbot demo`` with an empty cache by ``tools/record_kernels.py``. An entry that no
longer fits the code (renamed, new arguments) is skipped: a stale list costs time on the
idle core, never a wrong result, for a kernel always compiles for the arguments it is
really called with.

``python -m cleanbot.core.warmup`` compiles the whole list in the foreground.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

__all__ = ["Kernel", "load_manifest", "parse_signature", "resolve", "warm", "background_warmup"]


@dataclass(frozen=True)
class Kernel:
    """A compiled function (``module.qualname``) and the signatures it is called with."""

    name: str
    signatures: tuple[str, ...]


def load_manifest(path: str | Path | None = None) -> list[Kernel]:
    """The kernels of ``path`` (default: the packaged list), in the order of first use."""
    if path is None:
        text = resources.files("cleanbot").joinpath("data/kernels.json").read_text()
    else:
        text = Path(path).read_text()
    doc = json.loads(text)
    return [Kernel(k["name"], tuple(k["signatures"])) for k in doc["kernels"]]


class _Literal:
    """``Literal[int](3)`` as numba writes a literal argument's type."""

    def __getitem__(self, _kind):
        from numba.core import types

        return types.literal


def _namespace() -> dict:
    from numba.core import types

    ns = {k: v for k, v in vars(types).items() if not k.startswith("_")}
    ns.update(omitted=lambda default: types.Omitted(default), Literal=_Literal(),
              bool=types.boolean, int=int, float=float, str=str, __builtins__={})
    return ns


def parse_signature(text: str) -> tuple:
    """The numba argument types written as ``repr`` of a compiled signature, e.g.
    ``"(Array(float64, 1, 'C', False, aligned=True), int64)"``; ``ValueError`` if it is
    not one."""
    try:
        sig = eval(text, _namespace())  # the packaged list: names of numba types only
    except Exception as exc:
        raise ValueError(f"not a signature: {text!r} ({exc})") from None
    if not isinstance(sig, tuple):
        sig = (sig,)
    from numba.core import types

    if not all(isinstance(t, types.Type) for t in sig):
        raise ValueError(f"not a signature: {text!r}")
    return sig


def resolve(name: str):
    """The compiled function (a numba dispatcher with a disk cache) named ``module.qualname``;
    ``LookupError`` if there is none."""
    module, _, attr = name.rpartition(".")
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise LookupError(f"no kernel {name} ({exc})") from None
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    if not isinstance(obj, Dispatcher) or isinstance(obj._cache, NullCache):
        raise LookupError(f"{name} is not a compiled function cached on disk")
    return obj


def warm(kernels: list[Kernel], *, stop_when_cached: bool = False) -> tuple[int, int]:
    """Compile (or load from the cache) ``kernels`` in the given order; entries that do not
    fit the code are skipped. Returns (kernels compiled, kernels found ready: in the cache
    or already in this process). With ``stop_when_cached``, stop as soon as the first
    kernel is found ready (the cache is warm)."""
    compiled = ready = 0
    for kernel in kernels:
        try:
            disp = resolve(kernel.name)
        except LookupError:
            continue
        built = found = 0
        for text in kernel.signatures:
            try:
                sig = parse_signature(text)
                if len(sig) != disp.py_func.__code__.co_argcount:
                    continue
                n, hits = len(disp.overloads), sum(disp.stats.cache_hits.values())
                disp.compile(sig)
            except Exception:  # a stale entry: the code changed since it was recorded
                continue
            if len(disp.overloads) > n and sum(disp.stats.cache_hits.values()) == hits:
                built += 1
            else:
                found += 1
        if built:
            compiled += 1
        elif found:
            ready += 1
            if stop_when_cached and compiled == 0 and ready == 1:
                break
    return compiled, ready


def _spawn() -> subprocess.Popen | None:
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "cleanbot.core.warmup", "--background"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env={**os.environ, "NUMBA_NUM_THREADS": "1"},
        )
    except OSError:
        return None


@contextmanager
def background_warmup(enabled: bool = True) -> Iterator[None]:
    """Compile the mission's kernels in a second, low-priority process while the block
    runs (see the module's text); the process is stopped when the block ends. The
    environment variable ``CLEANBOT_NO_WARMUP=1`` turns it off (to record the list, or to
    time a cold first run)."""
    proc = _spawn() if enabled and os.environ.get("CLEANBOT_NO_WARMUP") != "1" else None
    try:
        yield
    finally:
        if proc is not None and proc.poll() is None:
            proc.terminate()  # the cache's files are replaced whole: nothing half-written
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    background = "--background" in args
    kernels = load_manifest()
    if background:
        try:
            os.nice(10)  # the mission's own compiling and driving come first
        except OSError:
            pass
        kernels = kernels[::-1]
    compiled, cached = warm(kernels, stop_when_cached=background)
    if not background:
        print(f"{compiled} kernels compiled, {cached} already cached")
    return 0


if __name__ == "__main__":
    sys.exit(main())
