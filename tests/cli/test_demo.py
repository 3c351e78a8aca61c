"""The README's main job, ``cleanbot demo``, end to end on the built-in home (quick mode:
the whole exploration, then the first two rooms in the cleaning order)."""

import json

import pytest

from cleanbot.cli.main import run


@pytest.mark.slow
def test_quick_demo_meets_its_figures(tmp_path):
    out = tmp_path / "demo"
    assert run(["demo", "--quick", "--out", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "idle" and not rep["failures"]
    assert rep["explored_fraction"] >= 0.99  # the figure
    assert rep["map_agreement"] >= 0.98
    assert rep["collisions"] == 0 and rep["falls"] == 0
    assert len(rep["rooms_cleaned"]) == 2
    # measured with seed 0: lounge 0.928, kitchen 0.915 (of what the strip can reach in
    # each room of the robot's map). The goal for the whole floor (0.97) is NOT
    # reached yet; this pins the current level so that a regression shows.
    for name, cov in rep["room_coverage"].items():
        assert cov >= 0.88, (name, cov)
    for name in ("map.yaml", "map.pgm", "rooms.yaml", "map.png", "coverage.png", "run.gif"):
        assert (out / name).stat().st_size > 0, name
    from cleanbot.io.bag import bag_topic_counts

    counts = {t: v[1] for t, v in bag_topic_counts(out / "bag").items()}
    for topic in ("/map", "/scan", "/odom", "/tf", "/plan", "/cmd_vel"):
        assert counts.get(topic, 0) > 0, topic
    assert counts["/scan"] == pytest.approx(5 * rep["sim_time_s"], rel=0.05)
