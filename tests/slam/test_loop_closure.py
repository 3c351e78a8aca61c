"""Loop closure: which submaps are tried for a node, and the side check of a match."""

from __future__ import annotations

import numpy as np

from cleanbot.slam.loop_closure import LoopCloser, LoopClosureParams


def _closer(n_nodes: int, per_submap: int, **kw) -> tuple[LoopCloser, np.ndarray, np.ndarray]:
    """Nodes on a line 1 m apart, ``per_submap`` per submap, all submaps built."""
    lc = LoopCloser(LoopClosureParams(submap_nodes=per_submap, submap_distance=100.0, **kw))
    poses = np.column_stack([np.arange(n_nodes, dtype=float), np.zeros(n_nodes),
                             np.zeros(n_nodes)])
    travel = np.arange(n_nodes, dtype=float)
    for k in range(n_nodes):
        lc.add_node(k, float(travel[k]))
    pts = [np.array([[1.0, 0.5], [1.0, -0.5], [2.0, 0.0]]) for _ in range(n_nodes)]
    lc.finish_submaps(poses, pts, upto=n_nodes)
    return lc, poses, travel


def test_candidates_are_near_far_back_and_nearest_first():
    lc, poses, travel = _closer(20, 4, search_radius=3.0, min_chain_distance=5.0,
                                max_candidates=5)
    # submaps of nodes 0-3, 4-7, 8-11, 12-15 are built; 16-19 is still open
    assert [sm.finished for sm in lc.submaps] == [True, True, True, True, False]
    # the last node moves next to node 5: submap 1 is nearest (0.54 m), then submap 0
    # (node 3, 2.26 m) and submap 2 (node 8, 2.84 m); submap 3 is too recent along the path
    poses[19, :2] = [5.2, 0.5]
    got = [sm.id for sm in lc.candidates(19, poses, travel)]
    assert got == [1, 0, 2]


def test_candidates_respect_the_limit_and_the_radius():
    lc, poses, travel = _closer(20, 4, search_radius=1.0, min_chain_distance=5.0,
                                max_candidates=1)
    poses[19, :2] = [7.3, 0.0]
    assert [sm.id for sm in lc.candidates(19, poses, travel)] == [1]
    poses[19, :2] = [7.6, 0.0]
    assert [sm.id for sm in lc.candidates(19, poses, travel)] == [2]
    poses[19, :2] = [30.0, 0.0]
    assert lc.candidates(19, poses, travel) == []
    lc2 = LoopCloser(LoopClosureParams())
    assert lc2.candidates(0, np.zeros((1, 3)), np.zeros(1)) == []


def test_lidar_preset_tries_the_submaps_past_the_two_nearest():
    # with a 3.5 m lidar the two nearest submaps are often behind a wall; the preset for
    # the robot's lidar also tries the third and fourth nearest
    from cleanbot.robot.description import load_robot_model
    from cleanbot.slam.mapper import MapperParams

    loop = MapperParams.for_lidar(load_robot_model().lidar).loop
    assert loop.max_candidates == 4
    lc, poses, travel = _closer(30, 4, search_radius=8.0, min_chain_distance=5.0,
                                max_candidates=loop.max_candidates)
    # the last node sits next to node 10: submaps 2 (0.54 m), 3 (1.88 m), 1 (3.24 m) and
    # 4 (5.82 m) are tried, submap 0 (7.22 m) is the fifth; 5 lies beyond the radius and
    # 6 is too recent along the path
    poses[29, :2] = [10.2, 0.5]
    got = [sm.id for sm in lc.candidates(29, poses, travel)]
    assert got == [2, 3, 1, 4]


class _FixedMatcher:
    """A matcher that finds the same pose whatever it is given (for the verification)."""

    def __init__(self, pose) -> None:
        self.pose = np.asarray(pose, float)

    def match(self, grid, points, seed, **kw):
        from cleanbot.slam.scan_matching import MatchResult

        cov = np.diag([1e-6, 1e-6, 1e-8])
        return MatchResult(self.pose.copy(), 0.9, 0.9, np.linalg.inv(cov), cov, True,
                           len(points))


def _face(x: float, sensor_x: float) -> np.ndarray:
    """Body-frame points of the wall face ``x = x`` (y from -1 to 1) from ``(sensor_x, 0)``."""
    y = np.linspace(-1.0, 1.0, 41)
    return np.column_stack([np.full_like(y, x - sensor_x), y])


def _two_faced_wall(query_x: float, face_x: float, matched_x: float, **kw):
    """Nodes 0-3 see the east face (x = 0.1) of a wall 0.1 m thick from x = 1; node 20
    sees the face ``face_x`` from ``(query_x, 0)`` and the matcher puts it at
    ``(matched_x, 0)``. Returns the loop closer and what node 20's search accepted."""
    from cleanbot.slam.scan_matching import facing_normals

    lc = LoopCloser(LoopClosureParams(submap_nodes=4, submap_distance=100.0,
                                      min_chain_distance=5.0, search_every=1,
                                      accept_distance=0.2, **kw),
                    matcher=_FixedMatcher([matched_x, 0.0, 0.0]))
    n = 21
    poses = np.zeros((n, 3))
    poses[:4, 0] = 1.0
    poses[4:20, 0] = 100.0  # far away: not candidates
    poses[20, 0] = query_x
    travel = np.arange(n, dtype=float)
    pts = [_face(0.1, 1.0) if k < 4 else _face(101.0, 100.0) for k in range(n)]
    pts[20] = _face(face_x, query_x)
    oriented = [(p, facing_normals(p, (0.0, 0.0))) for p in pts]
    for k in range(n):
        lc.add_node(k, float(travel[k]))
    lc.finish_submaps(poses, pts, upto=n, oriented=oriented)
    return lc, lc.search(20, poses, travel, pts[20], oriented=oriented[20])


def test_a_match_onto_the_far_face_of_a_wall_is_rejected():
    # seen from the west, the wall's west face (x = 0) matched 0.1 m east lies exactly on
    # the east face the submap saw from the other room: every point faces the other way
    lc, found = _two_faced_wall(-1.0, 0.0, -0.9)
    assert found == [] and lc.rejected_side == 1
    # without the side check the same match is a closure
    lc, found = _two_faced_wall(-1.0, 0.0, -0.9, max_opposite=1.0)
    assert len(found) == 1 and lc.rejected_side == 0


def test_a_match_onto_the_same_face_passes_the_side_check():
    # seen from the east, the same correction of 0.1 m puts the scan on the face the
    # submap saw from the same side
    lc, found = _two_faced_wall(1.2, 0.1, 1.1)
    assert len(found) == 1 and lc.rejected_side == 0
    assert found[0].i == 2 and found[0].j == 20


def test_side_check_parameters_are_validated():
    import pytest

    from cleanbot.core.errors import ConfigError

    with pytest.raises(ConfigError):
        LoopClosureParams(max_opposite=1.5)
    with pytest.raises(ConfigError):
        LoopClosureParams(side_radius=0.0)
