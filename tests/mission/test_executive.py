"""The whole mission: explore → map → rooms → clean → return, its outputs, and resume."""

import json
from pathlib import Path

import numpy as np
import pytest

from cleanbot.core.errors import ConfigError
from cleanbot.mission.executive import TRANSITIONS, MissionExecutive, MissionParams

WORLD = str(Path(__file__).with_name("two_rooms.yaml"))


def test_transitions_cover_every_outcome_and_end():
    for step, nxt in TRANSITIONS.items():
        assert set(nxt) <= {"ok", "partial", "failed"}
        for target in nxt.values():
            assert target == "done" or target in TRANSITIONS, (step, target)
    # a failure while cleaning still brings the robot home
    assert TRANSITIONS["clean"]["failed"] == "return"


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("mission")
    ex = MissionExecutive(out, MissionParams(world=WORLD, seed=0))
    state = ex.run()
    return out, ex, state


def _measured(out):
    # cleaned_measured.npy holds when each cell was first cleaned (NaN: not cleaned)
    times = np.load(out / "cleaned_measured.npy")
    assert times.dtype == float
    return ~np.isnan(times)


def _true_coverage(ex, cleaned):
    from cleanbot.exploration.evaluation import reachable_free
    from cleanbot.mission.cleaning import true_floor_coverage

    truth = ex.world.ground_truth_map(ex.grid.resolution, drop_as_occupied=True)
    floor = reachable_free(truth, tuple(ex.state.start_pose[:2]))
    return true_floor_coverage(ex.grid, cleaned, truth, floor, ex.robot)


@pytest.mark.slow
def test_mission_runs_end_to_end_and_writes_its_outputs(uninterrupted):
    out, ex, state = uninterrupted
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "idle" and not rep["failures"]
    assert rep["explored_fraction"] >= 0.97
    assert rep["coverage"] >= 0.8
    assert rep["collisions"] == 0 and rep["falls"] == 0
    assert sorted(rep["rooms_cleaned"]) == ["east", "west"]
    for name in ("map.yaml", "map.pgm", "rooms.yaml", "map.png", "coverage.png", "run.gif"):
        assert (out / name).stat().st_size > 0, name
    # the robot's own record of what it cleaned (along its estimated pose) and the
    # measurement along the true path: near each other, and the report is the measurement
    believed, measured = np.load(out / "cleaned.npy"), _measured(out)
    assert believed.shape == measured.shape == ex.grid.shape
    assert np.array_equal(measured, ex.measured.cleaned) and believed.sum() > 0
    assert abs(int(believed.sum()) - int(measured.sum())) < 0.05 * measured.sum()
    assert (believed & measured).sum() > 0.9 * measured.sum()
    assert rep["coverage"] == round(_true_coverage(ex, measured), 4)
    # how many scans hit each map cell, saved with the map for the cleaning's guard: all
    # the occupied cells, and few of the free ones
    hits = np.load(out / "map_hits.npy")
    assert hits.shape == ex.grid.shape and np.array_equal(hits, ex.hits)
    assert (hits[ex.grid.occupied_mask()] > 0).all()
    assert 0 < (hits[ex.grid.free_mask()] > 0).mean() < 0.1
    # back at the dock
    home = np.array(state.start_pose[:2])
    assert np.hypot(*(np.array(state.true_pose[:2]) - home)) < 0.3
    # the bag holds every topic, with plausible counts
    from cleanbot.io.bag import bag_topic_counts

    topics = bag_topic_counts(out / "bag")
    types = {t: v[0] for t, v in topics.items()}
    counts = {t: v[1] for t, v in topics.items()}
    assert types["/map"] == "nav_msgs/msg/OccupancyGrid"
    assert types["/scan"] == "sensor_msgs/msg/LaserScan"
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    for topic in ("/map", "/scan", "/odom", "/tf", "/tf_static", "/plan", "/cmd_vel"):
        assert counts.get(topic, 0) > 0, topic
    sim_s = rep["sim_time_s"]
    assert counts["/scan"] == pytest.approx(5 * sim_s, rel=0.05)  # 5 Hz lidar
    assert counts["/cmd_vel"] == pytest.approx(10 * sim_s, rel=0.05)  # 10 Hz control


@pytest.mark.slow
def test_interrupted_mission_resumes_without_recleaning(tmp_path, uninterrupted):
    _, full, _ = uninterrupted
    ex = MissionExecutive(tmp_path, MissionParams(world=WORLD, seed=0))
    paused = ex.run(stop=lambda s: len(s.rooms_done) == 1)
    assert paused.status == "paused" and paused.step == "clean"
    first = paused.rooms_done[0]
    saved = json.loads((tmp_path / "mission.json").read_text())
    assert saved["rooms_done"] == [first] and saved["flags"]["resumable"]
    cleaned_before = np.load(tmp_path / "cleaned.npy").sum()
    times_before = np.load(tmp_path / "cleaned_measured.npy")
    measured_before = ~np.isnan(times_before)
    resumed = MissionExecutive.resume(tmp_path)
    assert np.array_equal(resumed.hits, np.load(tmp_path / "map_hits.npy"))
    state = resumed.run()
    assert state.status == "idle" and state.sessions == 2
    assert sorted(state.rooms_done) == ["east", "west"]  # each room once
    assert state.rooms_done[0] == first
    rep = json.loads((tmp_path / "report.json").read_text())
    cleaned = np.load(tmp_path / "cleaned.npy")
    assert cleaned.sum() > cleaned_before  # kept what was cleaned, and cleaned the rest
    measured = _measured(tmp_path)
    assert (measured >= measured_before).all() and measured.sum() > measured_before.sum()
    # the heat-map's times: kept from the first session, later ones after its end
    times = np.load(tmp_path / "cleaned_measured.npy")
    assert np.array_equal(times[measured_before], times_before[measured_before])
    assert (times[measured & ~measured_before] >= paused.sim_time_s - 1e-6).all()
    # the resumed session's simulator runs on the next seed, so the rooms cleaned after the
    # break are driven through other noise than in the uninterrupted run; measured with
    # seed 0: 0.881 resumed against 0.902 uninterrupted (its east room met fewer stuck
    # recoveries)
    assert rep["coverage"] >= full.report()["coverage"] - 0.03
    with pytest.raises(ConfigError):
        MissionExecutive.resume(tmp_path)  # finished: nothing to resume


@pytest.mark.slow
def test_a_mission_saved_with_one_record_of_the_cleaning_resumes_measuring_from_it(tmp_path):
    # before the robot's own record and the measurement were kept apart, cleaned.npy was
    # stamped along the true path: a resume takes it as the measurement too
    ex = MissionExecutive(tmp_path, MissionParams(world=WORLD, seed=0, record_bag=False))
    ex.run(stop=lambda s: len(s.rooms_done) == 1)
    old = _measured(tmp_path)
    np.save(tmp_path / "cleaned.npy", old)
    (tmp_path / "cleaned_measured.npy").unlink()
    MissionExecutive.resume(tmp_path).run()
    measured = _measured(tmp_path)
    assert (measured >= old).all() and measured.sum() > old.sum()


@pytest.mark.slow
def test_a_mission_resumed_on_its_way_home_reports_what_it_cleaned(tmp_path):
    ex = MissionExecutive(tmp_path, MissionParams(world=WORLD, seed=0, record_bag=False))
    assert ex.run(stop=lambda s: s.step == "return").status == "paused"
    measured = _measured(tmp_path)
    resumed = MissionExecutive.resume(tmp_path)
    assert resumed.run().status == "idle"
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["coverage"] is not None and rep["coverage"] > 0.5
    assert rep["coverage"] == round(_true_coverage(resumed, measured), 4)


def test_resume_of_a_folder_without_a_mission_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="no mission"):
        MissionExecutive.resume(tmp_path)


def test_unknown_room_lists_the_known_ones(tmp_path):
    ex = MissionExecutive(tmp_path, MissionParams(world=WORLD, rooms=("attic",), record_bag=False))
    state = ex.run()
    assert any("attic" in f["reason"] and "west" in f["reason"] for f in state.failures)


def test_a_new_mission_does_not_take_an_earlier_ones_cleaning(tmp_path):
    np.save(tmp_path / "cleaned.npy", np.ones((4, 4), bool))
    np.save(tmp_path / "cleaned_measured.npy", np.ones((4, 4), bool))
    np.save(tmp_path / "map_hits.npy", np.ones((4, 4), np.int32))
    ex = MissionExecutive(tmp_path, MissionParams(world=WORLD, record_bag=False))
    state = ex.run(stop=lambda s: True)  # pause at the first save point, before cleaning
    assert state.status == "paused" and state.step != "clean"
    assert not (tmp_path / "cleaned.npy").exists()
    assert not (tmp_path / "cleaned_measured.npy").exists()
    hits = tmp_path / "map_hits.npy"
    assert not hits.exists() or np.load(hits).shape == ex.grid.shape  # this mission's own


def test_drop_offs_found_while_cleaning_are_kept_once():
    from cleanbot.maps.layers.keepout import KeepoutZone
    from cleanbot.mission.executive import merge_cliff_zones

    band = [[0.0, 0.0], [0.1, 0.0], [0.1, 0.02], [0.0, 0.02]]
    zones = [KeepoutZone(np.array(band), "cliff:left"),
             KeepoutZone(np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]), "sofa"),
             KeepoutZone(np.array(band) + 0.00001, "cliff:right")]  # the same, rounded
    kept = merge_cliff_zones([], zones)
    assert kept == [band]
    assert merge_cliff_zones(kept, zones) == [band]  # not twice
