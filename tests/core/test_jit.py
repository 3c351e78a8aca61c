"""The compile-time clock of the reports, and the parallel kernels' serial twins."""

from __future__ import annotations

from numba import njit

from cleanbot.core.jit import ParallelKernel, compile_seconds, serial_kernels


def test_compile_seconds_count_a_compilation_once():
    before = compile_seconds()

    @njit
    def f(x):
        return x + 1

    assert f(1) == 2
    after = compile_seconds()
    assert after > before
    assert f(2) == 3  # already compiled for ints: nothing more
    assert compile_seconds() == after


def test_a_parallel_kernel_and_its_serial_twin_give_the_same_result():
    import numpy as np

    from cleanbot.sensors.lidar import _cast_scan

    assert isinstance(_cast_scan, ParallelKernel)
    assert _cast_scan.parallel.targetoptions.get("parallel") is True
    assert "parallel" not in _cast_scan.serial.targetoptions
    assert _cast_scan.serial.py_func.__qualname__ == "_cast_scan_serial"
    assert _cast_scan.serial.py_func.__code__ is _cast_scan.parallel.py_func.__code__
    blocked = np.zeros((60, 60), bool)
    blocked[:, 50:] = True
    blocked[10, :] = True
    dist = np.zeros(blocked.shape, np.float32)
    angles = np.linspace(0.0, 2.0 * np.pi, 90, endpoint=False)
    outs = []
    for kernel in (_cast_scan.parallel, _cast_scan.serial):
        out = np.empty(angles.size)
        kernel(blocked, dist, 0.05, 0.0, 0.0, 1.2, 1.3, 0.4, angles, 3.5,
               np.zeros((0, 3)), out)
        outs.append(out)
    np.testing.assert_array_equal(outs[0], outs[1])
    assert np.isfinite(outs[0]).sum() > 45


def test_serial_kernels_call_the_twins(monkeypatch):
    from cleanbot.sensors.lidar import _cast_scan

    called = []
    monkeypatch.setattr(_cast_scan, "_one_thread", False)
    monkeypatch.setattr(_cast_scan, "parallel", lambda *a: called.append("parallel"))
    monkeypatch.setattr(_cast_scan, "serial", lambda *a: called.append("serial"))
    _cast_scan(1)
    with serial_kernels():
        _cast_scan(2)
        with serial_kernels():
            _cast_scan(3)
        _cast_scan(4)
    _cast_scan(5)
    assert called == ["parallel", "serial", "serial", "serial", "parallel"]
    monkeypatch.setattr(_cast_scan, "_one_thread", True)  # NUMBA_NUM_THREADS=1
    _cast_scan(6)
    assert called[-1] == "serial"
