"""Record the kernels a command compiles, in the order of their first use, into
``src/cleanbot/data/kernels.json`` (the list :mod:`cleanbot.core.warmup` compiles ahead).

    python tools/record_kernels.py [--out FILE] [-- demo --out /tmp/x]

runs the command (default: ``cleanbot demo`` on the home world) in a child process with an
empty kernel cache, so that every kernel it calls is compiled and seen, with when it was
first called (``first_use``: seconds of the command's own running, compilation left out)
and how long it took to compile (``cost``), from which the warm-up plans its order. Only
the kernels called from Python are listed (those they call are compiled with them), and
only the signatures that read back as the same numba types. A command that fails or compiles
nothing leaves the list as it was; the new list replaces the old one whole.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "src" / "cleanbot" / "data" / "kernels.json"


def _child(out: str, command: list[str]) -> int:
    import time

    from numba.core import event

    order, depth = [], [0]
    t0 = time.perf_counter()
    clock = {"compiling": 0.0, "since": 0.0, "top": None}
    first_use: dict[int, float] = {}
    cost: dict[int, float] = {}

    class Recorder(event.Listener):
        def on_start(self, ev):
            disp = ev.data["dispatcher"]
            if depth[0] == 0:
                now = time.perf_counter()
                clock["since"], clock["top"] = now, disp
                if all(d is not disp for d in order):
                    order.append(disp)
                    # the command's own running time so far, compilation left out
                    first_use[id(disp)] = now - t0 - clock["compiling"]
            depth[0] += 1

        def on_end(self, ev):
            depth[0] -= 1
            if depth[0] == 0:
                spent = time.perf_counter() - clock["since"]
                clock["compiling"] += spent
                key = id(clock["top"])
                cost[key] = cost.get(key, 0.0) + spent

    event.register("numba:compile", Recorder())
    from cleanbot.cli.main import run
    from cleanbot.core.atomic import atomic_write_text
    from cleanbot.core.warmup import parse_signature

    rc = run(command)
    kernels = []
    for disp in order:
        f = disp.py_func
        if not f.__module__.startswith("cleanbot."):
            continue
        sigs = []
        for sig in disp.signatures:
            text = repr(sig)
            try:
                if repr(parse_signature(text)) == text:
                    sigs.append(text)
            except ValueError:
                pass
        if sigs:
            kernels.append({"name": f"{f.__module__}.{f.__qualname__}", "signatures": sigs,
                            "first_use": round(first_use[id(disp)], 3),
                            "cost": round(cost.get(id(disp), 0.0), 3)})
    if rc != 0 or not kernels:  # a failed command, or one that compiled nothing: keep the list
        print(f"cleanbot {' '.join(command)}: exit {rc}, {len(kernels)} kernels compiled; "
              f"{out} left as it was", file=sys.stderr)
        return rc or 1
    doc = {"recorded_with": "cleanbot " + " ".join(command), "kernels": kernels}
    atomic_write_text(Path(out), json.dumps(doc, indent=1) + "\n")
    print(f"{len(kernels)} kernels -> {out}")
    return rc


def main() -> int:
    args = sys.argv[1:]
    if args[:1] == ["--child"]:
        return _child(args[1], args[2:])
    out = DEFAULT_OUT
    if args[:1] == ["--out"]:
        out, args = Path(args[1]), args[2:]
    if args[:1] == ["--"]:
        args = args[1:]
    with tempfile.TemporaryDirectory() as tmp:
        command = args or ["demo", "--out", str(Path(tmp) / "demo")]
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "cache"),
               "CLEANBOT_NO_WARMUP": "1"}
        return subprocess.call([sys.executable, __file__, "--child", str(out), *command],
                               env=env)


if __name__ == "__main__":
    sys.exit(main())
