"""Loop closure: which submaps are tried for a node (exact pins on hand-made graphs)."""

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
