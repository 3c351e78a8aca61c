"""The compile-time clock of the reports."""

from __future__ import annotations

from numba import njit

from cleanbot.core.jit import compile_seconds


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
