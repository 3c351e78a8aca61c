"""Compile the kernels before the mission needs them, on the core it leaves idle.

The first run after an install compiles every kernel it calls (about 35 s on this
project's two-core machine) and caches it on disk. A closed loop runs on one thread
(:func:`cleanbot.core.jit.serial_kernels`), so the other core is free: a long command
(``demo``, ``resume``, ``explore``, ``clean``) starts :func:`background_warmup`, a second
process that compiles the kernels the mission calls into the same cache. The mission
compiles what it needs as it goes and takes from the cache what the second process has
already written. The list records when the mission first calls each kernel and how long
it takes to compile (:class:`Kernel`), and :func:`warmup_order` plans the second
process's order on them: the mission calls some thirty kernels within its first second
(simulator, SLAM, frontiers, planner, controller) and the next ones only when it starts
cleaning, so the second process starts some way into the first group, works ahead of
the mission while it compiles the group's head itself, then goes on with the cleaning's
kernels (against the latest used first, this halves what the mission compiles itself in
the model, 19.0 s to 10.9 s). Two first ``cleanbot demo`` runs on the home world took
82.9 and 78.6 s wall (39.5 and 34.6 s of it compiling) without a second process, and
59.0 and 56.3 s (16.3 and 16.4 s) with one compiling the latest used first, run in turn.
With a warm cache the second process finds its first kernel cached and stops.

numba writes a kernel's cache as two files (an index, then the code) with no lock, so the
second process never stops in the middle of a kernel: told to stop (the mission is over,
Ctrl-C), it finishes the kernel at hand first, and it stops by itself when its parent is
gone. Kernels listed with more than one signature are left to the mission (two processes
saving different signatures of one kernel at the same moment could pair an index entry
with the other's code); the recorded list has none, for compiled callers pass run-time
flags, not literals (a literal ``True`` is a signature of its own). (A listed kernel the
mission calls with another signature too keeps that small chance.)

The kernels and their signatures come from ``data/kernels.json``, recorded from a
``cleanbot demo`` with an empty cache by ``tools/record_kernels.py``. An entry that no
longer fits the code (renamed, new arguments) is skipped: a stale list costs time on the
idle core, never a wrong result, for a kernel always compiles for the arguments it is
really called with.

``python -m cleanbot.core.warmup [--manifest FILE]`` compiles the whole list in the
foreground.
"""

from __future__ import annotations

import ast
import importlib
import json
import math
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

__all__ = ["Kernel", "load_manifest", "main_compile_time", "warmup_order", "parse_signature",
           "resolve", "warm", "background_warmup"]

_stop = {"requested": False}


@dataclass(frozen=True)
class Kernel:
    """A compiled function (``module.qualname``) and the signatures it is called with;
    ``first_use``: when the recorded command first called it (s of its own running, not
    counting compilation), ``cost``: how long it took to compile (s); ``nan`` unknown."""

    name: str
    signatures: tuple[str, ...]
    first_use: float = math.nan
    cost: float = math.nan


def load_manifest(path: str | Path | None = None) -> list[Kernel]:
    """The kernels of ``path`` (default: the packaged list), in the order of first use."""
    if path is None:
        text = resources.files("cleanbot").joinpath("data/kernels.json").read_text()
    else:
        text = Path(path).read_text()
    doc = json.loads(text)
    return [Kernel(k["name"], tuple(k["signatures"]), float(k.get("first_use", math.nan)),
                   float(k.get("cost", math.nan))) for k in doc["kernels"]]


#: When the second process starts compiling, on the command's clock (s): its own start-up.
WARMUP_START = 1.5


def main_compile_time(kernels: list[Kernel], order: list[int],
                      start: float = WARMUP_START) -> float:
    """Seconds the command itself spends compiling when the second process compiles
    ``kernels[i]`` for ``i`` in ``order`` from ``start`` on (a model: the command reaches
    kernel ``i`` at its ``first_use`` plus what it compiled before; it takes the kernel
    from the cache when the second process finished it by then, else compiles it; the
    second process skips what the command compiled already)."""
    done: dict[int, float] = {}
    own: set[int] = set()
    t_warm, j, spent = start, 0, 0.0
    for i, k in enumerate(kernels):
        reach = k.first_use + spent
        while j < len(order) and t_warm <= reach:
            m = order[j]
            j += 1
            if m not in own and m not in done:
                t_warm += kernels[m].cost
                done[m] = t_warm
        if done.get(i, math.inf) <= reach:
            continue
        spent += k.cost
        own.add(i)
    return spent


def warmup_order(kernels: list[Kernel], start: float = WARMUP_START) -> list[int]:
    """The order in which the second process compiles ``kernels`` (in the order of first
    use): the latest used first when their times are unknown; else, of that and of every
    "from the ``k``-th on, in the order of use" (the command compiles the first ones
    itself while the second process works ahead of it), the one that leaves the command
    the least compiling to do (:func:`main_compile_time`)."""
    n = len(kernels)
    best = list(range(n))[::-1]
    if not all(math.isfinite(k.first_use) and math.isfinite(k.cost) for k in kernels):
        return best
    cost = main_compile_time(kernels, best, start)
    for k0 in range(n):
        order = list(range(k0, n)) + list(range(k0))
        c = main_compile_time(kernels, order, start)
        if c < cost - 1e-9:
            best, cost = order, c
    return best


class _Literal:
    """``Literal[int](3)`` as numba writes a literal argument's type."""

    def __getitem__(self, _kind):
        from numba.core import types

        return types.literal


_NODES = (ast.Expression, ast.Tuple, ast.Call, ast.Name, ast.Subscript, ast.Constant,
          ast.keyword, ast.Load)


def _namespace() -> dict:
    """The names a signature may use: numba's types and type classes, nothing else."""
    from numba.core import types

    ns = {k: v for k, v in vars(types).items() if not k.startswith("_")
          and (isinstance(v, types.Type) or (isinstance(v, type) and issubclass(v, types.Type)))}
    ns.update(omitted=lambda default: types.Omitted(default), Literal=_Literal(),
              bool=types.boolean, int=int, float=float, str=str)
    return ns


def parse_signature(text: str) -> tuple:
    """The numba argument types written as ``repr`` of a compiled signature, e.g.
    ``"(Array(float64, 1, 'C', False, aligned=True), int64)"``; ``ValueError`` if it is
    not one. Only calls of numba's type names on constants are read: no attribute, no
    other name, nothing else is evaluated."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise ValueError(f"not a signature: {text!r}") from None
    ns = _namespace()
    for node in ast.walk(tree):
        if not isinstance(node, _NODES) or (isinstance(node, ast.Name) and node.id not in ns):
            raise ValueError(f"not a signature: {text!r}")
    try:
        sig = eval(compile(tree, "<signature>", "eval"), {"__builtins__": {}}, ns)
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
    from cleanbot.core.jit import SERIAL_SUFFIX, ParallelKernel

    module, _, attr = name.rpartition(".")
    try:
        mod = importlib.import_module(module)
        obj = getattr(mod, attr, None)
        if obj is None and attr.endswith(SERIAL_SUFFIX):  # a parallel kernel's twin
            obj = getattr(mod, attr[: -len(SERIAL_SUFFIX)]).serial
        elif obj is None:
            raise AttributeError(f"module {module} has no {attr}")
    except (ImportError, AttributeError, ValueError) as exc:
        raise LookupError(f"no kernel {name} ({exc})") from None
    if isinstance(obj, ParallelKernel):
        obj = obj.parallel
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    if not isinstance(obj, Dispatcher) or isinstance(obj._cache, NullCache):
        raise LookupError(f"{name} is not a compiled function cached on disk")
    return obj


def warm(kernels: list[Kernel], *, stop_when_cached: bool = False,
         single_only: bool = False) -> dict[str, int]:
    """Compile ``kernels`` in the given order (or load them from the disk cache); entries
    that do not fit the code are skipped, and with ``single_only`` the kernels listed with
    more than one signature. Returns how many kernels were ``compiled`` here, ``cached``
    (loaded from the disk) and ``present`` (already compiled in this process). With
    ``stop_when_cached``, stop when the first kernel comes from the disk (a warm cache).
    Between two kernels it stops when asked to (:func:`_request_stop`)."""
    counts = {"compiled": 0, "cached": 0, "present": 0}
    for kernel in kernels:
        if _stop["requested"]:
            break
        if single_only and len(kernel.signatures) > 1:
            continue
        try:
            disp = resolve(kernel.name)
        except LookupError:
            continue
        seen = set()
        for text in kernel.signatures:
            try:
                sig = parse_signature(text)
                if len(sig) != disp.py_func.__code__.co_argcount:
                    continue
                n, hits = len(disp.overloads), sum(disp.stats.cache_hits.values())
                disp.compile(sig)
            except Exception:  # a stale entry: the code changed since it was recorded
                continue
            if len(disp.overloads) == n:
                seen.add("present")
            elif sum(disp.stats.cache_hits.values()) > hits:
                seen.add("cached")
            else:
                seen.add("compiled")
        for kind in ("compiled", "cached", "present"):
            if kind in seen:
                counts[kind] += 1
                break
        if stop_when_cached and seen == {"cached"} and sum(counts.values()) == 1:
            break
    return counts


def _request_stop(*_args) -> None:
    _stop["requested"] = True


def _watch_parent(parent: int) -> None:
    """Stop after the kernel at hand when the process ``parent`` is gone."""
    import threading
    import time

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        _request_stop()

    threading.Thread(target=watch, daemon=True).start()


def _spawn(manifest: str | Path | None = None) -> subprocess.Popen | None:
    cmd = [sys.executable, "-P", "-m", "cleanbot.core.warmup", "--background",
           "--parent", str(os.getpid())]
    if manifest is not None:
        cmd += ["--manifest", str(manifest)]
    try:
        return subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, env={**os.environ, "NUMBA_NUM_THREADS": "1"},
        )
    except OSError:
        return None


@contextmanager
def background_warmup(enabled: bool = True) -> Iterator[None]:
    """Compile the mission's kernels in a second, low-priority process while the block
    runs (see the module's text); when the block ends the process is asked to stop and
    waited for (it finishes the kernel at hand: a few seconds at most). The environment
    variable ``CLEANBOT_NO_WARMUP=1`` turns it off (to record the list, or to time a cold
    first run)."""
    proc = _spawn() if enabled and os.environ.get("CLEANBOT_NO_WARMUP") != "1" else None
    try:
        yield
    finally:
        if proc is not None:
            _stop_process(proc)


def _stop_process(proc: subprocess.Popen, grace: float = 15.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()  # (a kernel compiles in seconds: this one hangs)
            proc.wait()


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m cleanbot.core.warmup",
                                 description="Compile the mission's kernels into the cache.")
    ap.add_argument("--manifest", default=None, help="kernel list (default: the packaged one)")
    ap.add_argument("--background", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--parent", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    kernels = load_manifest(args.manifest)
    if args.background:
        # stop between kernels, never inside one: on SIGTERM from the parent, and when the
        # parent is gone; Ctrl-C in the terminal is for the parent, which then stops us
        signal.signal(signal.SIGTERM, _request_stop)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if args.parent is not None:
            _watch_parent(args.parent)
        try:
            os.nice(10)  # the mission's own compiling and driving come first
        except OSError:
            pass
        warm([kernels[i] for i in warmup_order(kernels)], stop_when_cached=True,
             single_only=True)
        return 0
    counts = warm(kernels)
    print(f"{counts['compiled']} kernels compiled, {counts['cached']} loaded from the cache, "
          f"{counts['present']} compiled with another")
    return 0


if __name__ == "__main__":
    sys.exit(main())
