"""The edge pass: the robot follows the boundary of where its centre may go — along the
walls and round the furniture — to clean the band the lanes leave.

The boundary is the iso-line of the clearance field (distance from a cell centre to the
nearest blocked cell's edge) at the robot's body radius plus a margin, traced with
marching squares at sub-cell precision; every closed loop is one wall or one obstacle
outline. The planner drives only the stretches of the loops that clean something the
lanes missed (:func:`ring_runs` over the loop's points); :func:`join_pieces` orders them
greedily: from where the robot is, go to the nearest end of the nearest stretch not yet
driven (for a whole loop, its nearest point, and round back to it).
"""

from __future__ import annotations

import numpy as np

__all__ = ["edge_loops", "join_pieces", "loop_from", "ring_runs", "resample_loop"]


def edge_loops(clearance: np.ndarray, level: float, *, min_length: float = 0.0,
               simplify: float = 0.0) -> list[np.ndarray]:
    """Closed loops (``(K, 2)`` continuous map-cell coordinates ``(mx, my)``, first point
    repeated at the end) where ``clearance`` crosses ``level``, each at least
    ``min_length`` cells long; ``simplify`` (cells) thins points without moving the line
    by more than that.

    >>> c = np.zeros((9, 9)); c[2:7, 2:7] = 1.0; c[3:6, 3:6] = 2.0
    >>> loop = edge_loops(c, 1.5)[0]
    >>> bool(np.allclose(loop[0], loop[-1])), float(loop[:, 0].min()), float(loop[:, 0].max())
    (True, 3.0, 6.0)
    """
    from skimage import measure

    padded = np.pad(np.asarray(clearance, float), 1, constant_values=-np.inf)
    padded[~np.isfinite(padded)] = min(float(level) - 1.0, float(np.min(clearance)) - 1.0)
    out = []
    for cont in measure.find_contours(padded, float(level)):
        if len(cont) < 3 or not np.allclose(cont[0], cont[-1]):
            continue
        xy = np.stack([cont[:, 1] - 1.0 + 0.5, cont[:, 0] - 1.0 + 0.5], axis=1)
        if simplify > 0:
            import shapely

            ring = shapely.LineString(xy).simplify(simplify, preserve_topology=False)
            xy = np.asarray(ring.coords)
            if len(xy) < 3:
                continue
        seg = np.hypot(*np.diff(xy, axis=0).T)
        if seg.sum() < min_length:
            continue
        out.append(xy)
    return out


def loop_from(loop: np.ndarray, point) -> np.ndarray:
    """The closed ``loop`` re-started at its vertex nearest to ``point`` (still closed).

    >>> sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    >>> loop_from(sq, (1.1, 0.9)).tolist()
    [[1.0, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
    """
    ring = loop[:-1]
    k = int(np.argmin(np.hypot(ring[:, 0] - point[0], ring[:, 1] - point[1])))
    ring = np.roll(ring, -k, axis=0)
    return np.vstack([ring, ring[:1]])


def join_pieces(pieces: list[np.ndarray], start) -> list[np.ndarray]:
    """The pieces of an edge pass in greedy nearest-first driving order from ``start``: an
    open piece is driven from its nearer end, a closed loop (first point = last) from its
    point nearest to where the previous piece ended, and round back to it.

    >>> a = np.array([[5.0, 0.0], [6.0, 0.0]]); b = np.array([[2.0, 0.0], [1.0, 0.0]])
    >>> [p[0].tolist() for p in join_pieces([a, b], (0.0, 0.0))]
    [[1.0, 0.0], [5.0, 0.0]]
    """
    left = list(range(len(pieces)))
    cur = np.asarray(start, float)
    out = []
    while left:
        best, best_d, best_p = -1, np.inf, None
        for i in left:
            p = pieces[i]
            if np.allclose(p[0], p[-1]):
                d, cand = float(np.min(np.hypot(p[:, 0] - cur[0], p[:, 1] - cur[1]))), None
            else:
                d0 = float(np.hypot(*(p[0] - cur)))
                d1 = float(np.hypot(*(p[-1] - cur)))
                d, cand = (d0, p) if d0 <= d1 else (d1, p[::-1])
            if d < best_d:
                best, best_d, best_p = i, d, cand
        left.remove(best)
        piece = best_p if best_p is not None else loop_from(pieces[best], cur)
        out.append(piece)
        cur = piece[-1]
    return out


def resample_loop(loop: np.ndarray, step: float) -> np.ndarray:
    """The closed ``loop`` with points at most ``step`` apart along it (vertices kept,
    still closed).

    >>> sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    >>> len(resample_loop(sq, 0.5))
    9
    """
    loop = np.asarray(loop, float)
    out = [loop[:1]]
    for a, b in zip(loop[:-1], loop[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step - 1e-9)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def ring_runs(need: np.ndarray, max_gap: int = 0) -> list[np.ndarray]:
    """Runs of ``True`` on a closed ring of points (``need[i]`` for point ``i``; the last
    point is followed by the first), gaps of at most ``max_gap`` points closed: each run
    as the array of its point indices in ring order (a run may wrap round the end); the
    whole ring, from index 0 and back to it, when every point is needed after closing.

    >>> [r.tolist() for r in ring_runs(np.array([1, 1, 0, 0, 0, 1, 0, 1], bool), 1)]
    [[5, 6, 7, 0, 1]]
    >>> [r.tolist() for r in ring_runs(np.array([0, 1, 0, 0, 1, 1], bool))]
    [[1], [4, 5]]
    """
    need = np.asarray(need, bool)
    n = len(need)
    if n == 0 or not need.any():
        return []
    if need.all():
        return [np.concatenate([np.arange(n), [0]])]
    # roll so that the ring starts right after a not-needed point
    k = int(np.flatnonzero(~need)[-1]) + 1
    seq = np.roll(need, -k)
    idx = np.flatnonzero(seq)
    groups = [[int(idx[0]), int(idx[0])]]
    for i in idx[1:]:
        if i - groups[-1][1] - 1 <= max_gap:
            groups[-1][1] = int(i)
        else:
            groups.append([int(i), int(i)])
    # the gap between the last run and the first (across the roll point)
    if len(groups) > 1 and (n - 1 - groups[-1][1]) + groups[0][0] <= max_gap:
        first = groups.pop(0)
        groups[-1][1] = first[1] + n
    if len(groups) == 1 and groups[0][1] - groups[0][0] + 1 + max_gap >= n:
        return [np.concatenate([np.arange(n), [0]])]
    runs = [(np.arange(a, b + 1) + k) % n for a, b in groups]
    return sorted(runs, key=lambda r: int(r[0]))
