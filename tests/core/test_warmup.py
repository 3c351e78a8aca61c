"""Compiling the kernels ahead, in a second process: the packaged list, its signatures, and
the process's life."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba.core import types

from cleanbot.core import warmup
from cleanbot.core.warmup import Kernel, load_manifest, parse_signature, resolve


def test_every_packaged_kernel_fits_the_code():
    kernels = load_manifest()
    assert len(kernels) >= 40
    names = [k.name for k in kernels]
    assert len(set(names)) == len(names)
    for k in kernels:
        disp = resolve(k.name)  # a cached dispatcher of the package
        assert k.signatures, k.name
        for text in k.signatures:
            sig = parse_signature(text)
            assert len(sig) == disp.py_func.__code__.co_argcount, (k.name, text)
            assert repr(sig) == text


def test_signatures_read_back_as_numba_types():
    assert parse_signature("(Array(float64, 2, 'C', False, aligned=True), int64)") == (
        types.float64[:, ::1], types.int64)
    assert parse_signature("(bool, Literal[int](254), omitted(default=True))") == (
        types.boolean, types.literal(254), types.Omitted(True))
    assert parse_signature("float32") == (types.float32,)
    for junk in ("__import__('os')", "(float64, nosuchtype)", "(1, 2)", "(float64",
                 "config.os.system('exit 3')", "np.zeros(3)", "().__class__",
                 "ctypes.CDLL(None)", "[float64]", "(float64, lambda: 0)"):
        with pytest.raises(ValueError):
            parse_signature(junk)


def test_only_numba_type_names_are_read():
    ns = warmup._namespace()
    assert "float64" in ns and "Array" in ns and "UniTuple" in ns
    assert not {"np", "config", "ctypes", "warnings", "os", "sys"} & set(ns)


def _kernels(times):
    return [Kernel(f"k{i}", ("()",), use, cost) for i, (use, cost) in enumerate(times)]


def test_the_second_process_works_ahead_of_the_command():
    # a and b are needed at once, c much later: the command compiles a while the second
    # process compiles b, then c; compiling the last first (c) leaves b to the command
    ks = _kernels([(0.0, 2.0), (0.1, 2.0), (10.0, 2.0)])
    assert warmup.main_compile_time(ks, [2, 1, 0], start=0.0) == 4.0
    assert warmup.main_compile_time(ks, [1, 2, 0], start=0.0) == 2.0
    assert warmup.main_compile_time(ks, [], start=0.0) == 6.0
    assert warmup.warmup_order(ks, start=0.0) == [1, 2, 0]
    # with the times unknown (an older list): the last used first
    old = [Kernel(k.name, k.signatures) for k in ks]
    assert warmup.warmup_order(old) == [2, 1, 0]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 30.0), st.floats(0.0, 4.0)), min_size=0,
                max_size=12), st.floats(0.0, 3.0))
def test_the_planned_order_is_never_worse_than_the_last_used_first(times, start):
    ks = _kernels(sorted(times))
    order = warmup.warmup_order(ks, start)
    assert sorted(order) == list(range(len(ks)))
    spent = warmup.main_compile_time(ks, order, start)
    assert spent <= warmup.main_compile_time(ks, list(range(len(ks)))[::-1], start) + 1e-9
    assert 0.0 <= spent <= sum(c for _, c in times) + 1e-9


def test_the_packaged_list_knows_when_each_kernel_is_used():
    ks = load_manifest()
    assert all(k.first_use >= 0.0 and k.cost >= 0.0 for k in ks)
    assert [k.first_use for k in ks] == sorted(k.first_use for k in ks)
    # the mission calls most kernels at once: working ahead of it beats the latest first
    last_first = list(range(len(ks)))[::-1]
    assert warmup.main_compile_time(ks, warmup.warmup_order(ks)) < warmup.main_compile_time(
        ks, last_first)


def test_resolve_finds_both_kernels_of_a_parallel_kernel():
    from cleanbot.control.dwa import rollout_scores

    assert resolve("cleanbot.control.dwa.rollout_scores") is rollout_scores.parallel
    assert resolve("cleanbot.control.dwa.rollout_scores_serial") is rollout_scores.serial


def test_resolve_refuses_what_is_not_a_cached_kernel():
    for name in ("cleanbot.core.nosuchmodule.f", "cleanbot.core.geometry.nosuchname",
                 "cleanbot.core.geometry.Pose2D", "nomodule",
                 "cleanbot.core.geometry.Pose2D_serial", "cleanbot.core.geometry.nosuch_serial"):
        with pytest.raises(LookupError):
            resolve(name)


def test_warm_compiles_into_an_empty_cache_then_finds_it_there(tmp_path):
    manifest = tmp_path / "kernels.json"
    manifest.write_text(json.dumps({"kernels": [
        {"name": "cleanbot.core.nosuch.f", "signatures": ["(float64,)"]},  # skipped
        {"name": "cleanbot.slam.scan_matching._wrap",
         "signatures": ["(float64,)", "(float64, float64)"]},  # the second: wrong arity
    ]}))
    code = ("import sys; from cleanbot.core.warmup import load_manifest, warm; "
            "c = warm(load_manifest(sys.argv[1])); print(c['compiled'], c['cached'])")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        out = subprocess.run([sys.executable, "-c", code, str(manifest)], env=env,
                             capture_output=True, text=True, check=True)
        return out.stdout.split()

    assert run() == ["1", "0"]  # compiled: wrap_angle for floats
    assert any(p.suffix == ".nbi" for p in (tmp_path / "cache").rglob("*"))
    assert run() == ["0", "1"]  # the next process loads it


def test_kernels_already_in_the_process_count_apart_and_a_stop_request_ends_the_pass(
        monkeypatch):
    calls = []
    monkeypatch.setattr(warmup, "resolve", lambda name: calls.append(name) or resolve(
        "cleanbot.slam.scan_matching._wrap"))
    kernels = [Kernel("a", ("(float64,)",)), Kernel("b", ("(float64,)",))]
    warmup.warm(kernels)  # compiled (or loaded) in this process now
    calls.clear()
    # already in this process: not a disk cache hit, so the pass goes on
    assert warmup.warm(kernels, stop_when_cached=True) == {
        "compiled": 0, "cached": 0, "present": 2}
    assert calls == ["a", "b"]
    calls.clear()
    monkeypatch.setitem(warmup._stop, "requested", True)  # asked to stop: nothing more
    assert sum(warmup.warm(kernels).values()) == 0 and calls == []


def _tiny_manifest(tmp_path):
    manifest = tmp_path / "kernels.json"
    manifest.write_text(json.dumps({"kernels": [
        {"name": "cleanbot.slam.scan_matching._wrap", "signatures": ["(float64,)"]},
        {"name": "cleanbot.core.linalg.solve_sym3", "signatures": [
            f"(Array(float64, 2, '{o}', False, aligned=True), "
            f"Array(float64, 1, '{o}', False, aligned=True), "
            f"Array(float64, 1, '{o}', False, aligned=True))" for o in "CA"]},
    ]}))
    return manifest


def test_the_background_process_compiles_the_list_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    proc = warmup._spawn(_tiny_manifest(tmp_path))
    assert proc is not None and proc.wait(timeout=120) == 0
    made = {p.name.split("-")[0] for p in (tmp_path / "cache").rglob("*.nbi")}
    assert made == {"scan_matching._wrap"}  # the two-signature entry is left alone
    # the next pass finds its first kernel on the disk and stops there
    out = subprocess.run([sys.executable, "-c", (
        "import sys; from cleanbot.core.warmup import load_manifest, warm; "
        "print(warm(load_manifest(sys.argv[1]), stop_when_cached=True))"),
        str(_tiny_manifest(tmp_path))], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "{'compiled': 0, 'cached': 1, 'present': 0}"


def test_the_background_process_ends_with_the_block(monkeypatch):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    monkeypatch.setattr(warmup, "_spawn", lambda: sleeper)
    monkeypatch.delenv("CLEANBOT_NO_WARMUP", raising=False)
    with warmup.background_warmup():
        assert sleeper.poll() is None
    assert sleeper.poll() is not None


def test_the_background_process_can_be_turned_off(monkeypatch):
    monkeypatch.setattr(warmup, "_spawn", lambda: pytest.fail("spawned"))
    monkeypatch.setenv("CLEANBOT_NO_WARMUP", "1")
    with warmup.background_warmup():
        pass
    monkeypatch.delenv("CLEANBOT_NO_WARMUP")
    with warmup.background_warmup(enabled=False):
        pass
