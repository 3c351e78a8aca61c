"""Runs of boundary points for the edge pass."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.coverage.edge import resample_loop, ring_runs


@settings(max_examples=60, deadline=None, derandomize=True)
@given(need=st.lists(st.booleans(), min_size=1, max_size=40), gap=st.integers(0, 4))
def test_ring_runs_hold_every_needed_point_once_and_bridge_only_short_gaps(need, gap):
    need = np.array(need, bool)
    n = len(need)
    runs = ring_runs(need, gap)
    if not need.any():
        assert runs == []
        return
    covered = np.zeros(n, int)
    for run in runs:
        # consecutive around the ring
        steps = np.mod(np.diff(run), n)
        assert np.all(steps == 1) or (len(run) == n + 1 and run[0] == run[-1])
        idx = run[:-1] if len(run) == n + 1 and run[0] == run[-1] else run
        covered[idx] += 1
        assert need[idx[0]] and need[idx[-1]] or len(idx) == n  # runs start and end on needs
    assert np.all(covered[need] == 1)
    assert np.all(covered <= 1)
    if len(runs) > 1:
        # what separates two runs is a gap longer than max_gap
        ends = sorted((int(r[0]), int(r[-1])) for r in runs)
        for (_, e), (s, _) in zip(ends, ends[1:] + [(ends[0][0] + n, 0)], strict=True):
            assert (s - e - 1) % n > gap


def test_resample_loop_keeps_the_vertices_and_the_step():
    sq = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [0, 0]], float)
    out = resample_loop(sq, 0.3)
    assert np.allclose(out[0], out[-1])
    assert np.hypot(*np.diff(out, axis=0).T).max() <= 0.3 + 1e-9
    for v in sq:
        assert np.min(np.hypot(*(out - v).T)) < 1e-9
