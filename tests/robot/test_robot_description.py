"""The robot description: numbers read back from the URDF/xacro, and broken descriptions."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from cleanbot.core.errors import RobotDescriptionError
from cleanbot.robot.description import (
    CLIFF_SENSOR_NAMES,
    default_description_path,
    load_robot_model,
    robot_description_xml,
    robot_model_from_xml,
)
from cleanbot.robot.model import RobotModel


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return load_robot_model()


@pytest.fixture(scope="module")
def urdf() -> etree._Element:
    return etree.fromstring(robot_description_xml().encode())


# ----- numbers -------------------------------------------------------------------------


def test_drive_and_body_numbers(model: RobotModel) -> None:
    assert model.name == "cleanbot"
    assert model.wheel_separation == pytest.approx(0.26, abs=1e-12)
    assert model.wheel_radius == pytest.approx(0.033, abs=1e-12)
    assert model.body_radius == pytest.approx(0.165, abs=1e-12)
    assert model.body_height == pytest.approx(0.061, abs=1e-12)
    assert model.mass == pytest.approx(2.0)
    assert model.wheel_accel_limit == pytest.approx(1.0)
    assert model.max_wheel_torque == pytest.approx(10.0)
    assert model.max_linear_speed == pytest.approx(0.3)
    assert model.max_angular_speed == pytest.approx(1.5)
    assert model.max_wheel_speed == pytest.approx(0.35)
    assert model.cleaning_width == pytest.approx(0.30)
    assert model.encoders.ticks_per_rev == 2048
    assert model.encoders.slip_std == pytest.approx(0.01)
    assert model.max_angular_accel == pytest.approx(2.0 / 0.26)
    # the limits are reachable: full speed and a spin on the spot at full rate
    assert model.max_linear_speed <= model.max_wheel_speed
    assert model.max_angular_speed * model.wheel_separation / 2 <= model.max_wheel_speed
    assert [(c.x, c.y) for c in model.caster_positions] == [(0.13, 0.0), (-0.13, 0.0)]
    # pinned from the description's geometry: lidar beam and top of the lidar housing
    assert model.lidar.height == pytest.approx(0.111, abs=1e-12)
    assert model.overall_height == pytest.approx(0.131, abs=1e-12)


def test_lidar_numbers(model: RobotModel) -> None:
    lidar = model.lidar
    assert lidar.frame == "hokuyo_link"
    assert (lidar.pose.x, lidar.pose.y, lidar.pose.theta) == (0.0, 0.0, 0.0)
    assert lidar.n_beams == 360
    assert lidar.angle_min == 0.0
    assert lidar.angle_max == pytest.approx(2 * math.pi, abs=1e-12)
    assert lidar.angle_increment == pytest.approx(math.radians(1.0), abs=1e-12)
    assert (lidar.range_min, lidar.range_max) == (0.12, 3.5)
    assert lidar.range_resolution == 0.015
    assert lidar.noise_std == 0.01
    assert lidar.rate_hz == 5.0
    assert lidar.height > model.body_height  # on top of the chassis


def test_imu_numbers(model: RobotModel, urdf: etree._Element) -> None:
    imu = model.imu
    assert imu.frame == "imu_link"
    assert (imu.pose.x, imu.pose.y, imu.pose.theta) == (-0.032, 0.0, 0.0)
    origin = urdf.find("joint[@name='imu_joint']/origin")
    assert urdf.find("joint[@name='imu_joint']/parent").get("link") == "base_link"
    assert [float(v) for v in origin.get("xyz").split()] == [-0.032, 0.0, 0.068]
    assert imu.rate_hz == 200.0
    assert (imu.gyro_noise_std, imu.gyro_bias_mean, imu.gyro_bias_std) == (2e-4, 7.5e-6, 8e-7)
    assert (imu.accel_noise_std, imu.accel_bias_mean, imu.accel_bias_std) == (1.7e-2, 0.1, 1e-3)


def test_frames(model: RobotModel) -> None:
    f = model.frames
    expected = {
        "base_footprint": (0.0, 0.0),
        "base_link": (0.0, 0.0),
        "left_wheel_link": (0.0, 0.13),
        "right_wheel_link": (0.0, -0.13),
        "front_caster_link": (0.13, 0.0),
        "rear_caster_link": (-0.13, 0.0),
        "hokuyo_link": (0.0, 0.0),
        "imu_link": (-0.032, 0.0),
        "wall_sensor_link": (0.165, 0.0),
    }
    for link, (x, y) in expected.items():
        assert (f[link].x, f[link].y) == pytest.approx((x, y), abs=1e-12), link
        assert f[link].theta == pytest.approx(0.0, abs=1e-12), link
    for name in CLIFF_SENSOR_NAMES:
        assert f"{name}_cliff_sensor_link" in f
    assert len(f) == 13
    assert model.bumper.frame == "wall_sensor_link"
    assert model.bumper.pose == f["wall_sensor_link"]
    assert model.bumper.half_angle == pytest.approx(math.radians(60))


def test_cliff_sensors_see_a_drop_before_any_wheel_or_caster(
    model: RobotModel, urdf: etree._Element
) -> None:
    sensors = model.cliff_sensors
    assert [s.name for s in sensors] == ["left", "right", "left_front", "right_front"]
    pts = np.array([[s.pose.x, s.pose.y] for s in sensors])
    assert np.all(pts[:, 0] > model.wheel_radius)  # ahead of the axle and of the tyres
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) < model.body_radius)  # under the body
    assert pts[2, 1] > 0 > pts[3, 1] and pts[0, 1] > 0 > pts[1, 1]  # left is +y
    for s in sensors:
        assert s.frame == f"{s.name}_cliff_sensor_link"
        assert s.pose == model.frames[s.frame]
    # floor contacts: wheel tread edges and the casters
    width = float(
        urdf.find("link[@name='left_wheel_link']/collision/geometry/cylinder").get("length")
    )
    half = model.wheel_separation / 2 + width / 2
    contacts = np.array([[0.0, half], [0.0, -half]] + [[c.x, c.y] for c in model.caster_positions])
    # driving forward towards a drop edge whose normal makes angle beta with the heading:
    # the first point to cross the edge has the largest projection on the normal
    for beta in np.radians(np.linspace(-89.0, 89.0, 179)):
        n = np.array([math.cos(beta), math.sin(beta)])
        assert (pts @ n).max() > (contacts @ n).max() + 1e-3, math.degrees(beta)


def test_default_model_is_cached(model: RobotModel) -> None:
    assert load_robot_model() is model
    assert default_description_path().is_file()
    assert load_robot_model(default_description_path()) == model


def test_xacro_mappings_override_arguments() -> None:
    m = load_robot_model(ticks_per_rev=4096, slip_std=0.02)
    assert m.encoders.ticks_per_rev == 4096
    assert m.encoders.slip_std == 0.02
    assert m.wheel_separation == load_robot_model().wheel_separation


def test_expanded_urdf_is_plain_urdf(urdf: etree._Element) -> None:
    xml = robot_description_xml()
    assert "xacro" not in xml.split("-->")[-1]  # nothing left to expand after the banner
    plugin = urdf.find("gazebo/plugin[@filename='libgazebo_ros_diff_drive.so']")
    assert plugin.findtext("wheelSeparation") == "0.26"
    assert plugin.findtext("wheelDiameter") == "0.066"
    assert plugin.findtext("wheelAcceleration") == "1.0"
    assert plugin.findtext("wheelTorque") == "10.0"
    ray = urdf.find("gazebo[@reference='hokuyo_link']/sensor[@type='ray']")
    assert ray.findtext("ray/scan/horizontal/samples") == "360"
    assert ray.findtext("ray/noise/type") == "gaussian"
    joints = {j.get("name"): j.get("type") for j in urdf.findall("joint")}
    assert joints["left_wheel_joint"] == joints["right_wheel_joint"] == "continuous"


def test_importing_description_is_cheap() -> None:
    code = (
        "import sys, cleanbot.robot.description, cleanbot.robot.kinematics, "
        "cleanbot.robot.odometry; "
        "print(sorted(m for m in ('xacro', 'yourdfpy', 'numba', 'trimesh') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ----- the cache of models read -----------------------------------------------------------


def test_a_model_read_is_loaded_from_the_cache_next_time(tmp_path, monkeypatch, model) -> None:
    import cleanbot.robot.description as desc

    monkeypatch.setenv("CLEANBOT_CACHE_DIR", str(tmp_path / "cache"))
    xml = robot_description_xml()
    assert robot_model_from_xml(xml, source="a") == model
    files = list((tmp_path / "cache").iterdir())
    assert len(files) == 1

    def no_parse(*args):
        raise AssertionError("parsed again")

    monkeypatch.setattr(desc, "_Reader", no_parse)
    assert robot_model_from_xml(xml, source="a") == model
    with pytest.raises(AssertionError):  # another description (or name) is read
        robot_model_from_xml(xml.replace('name="', 'name="x', 1), source="a")
    with pytest.raises(AssertionError):
        robot_model_from_xml(xml, source="b")


def test_a_cache_file_that_does_not_load_is_read_again(tmp_path, monkeypatch, model) -> None:
    import collections
    import pickle

    from cleanbot.robot.model_cache import cache_file

    monkeypatch.setenv("CLEANBOT_CACHE_DIR", str(tmp_path))
    xml = robot_description_xml()
    path = cache_file(xml, "a")
    import dataclasses

    foreign = dataclasses.replace(model, name=collections.OrderedDict(a=1))  # a foreign class
    for junk in (b"", b"not a pickle", pickle.dumps(collections.OrderedDict(a=1)),
                 pickle.dumps(model)[:-7], pickle.dumps(3.5), pickle.dumps(foreign)):
        path.write_bytes(junk)
        assert robot_model_from_xml(xml, source="a") == model
        assert path.read_bytes() == pickle.dumps(model, protocol=pickle.HIGHEST_PROTOCOL)


def test_only_private_cache_files_are_read(tmp_path, monkeypatch, model) -> None:
    import os

    import cleanbot.robot.description as desc
    from cleanbot.robot import model_cache

    monkeypatch.setenv("CLEANBOT_CACHE_DIR", str(tmp_path / "cache"))
    xml = robot_description_xml()
    robot_model_from_xml(xml, source="a")
    path = model_cache.cache_file(xml, "a")
    assert path.stat().st_mode & 0o777 == 0o600
    assert (tmp_path / "cache").stat().st_mode & 0o077 == 0
    parsed = []
    real = desc._Reader

    def counting(*args):
        parsed.append(1)
        return real(*args)

    monkeypatch.setattr(desc, "_Reader", counting)
    robot_model_from_xml(xml, source="a")
    assert parsed == []
    for target, mode in ((path, 0o620), (tmp_path / "cache", 0o777)):
        os.chmod(target, mode)  # someone else could have written it
        robot_model_from_xml(xml, source="a")
        assert parsed, target
        parsed.clear()
        os.chmod(target, 0o600 if target == path else 0o700)


def test_no_cache_without_an_absolute_place(monkeypatch) -> None:
    from cleanbot.robot.model_cache import cache_dir

    monkeypatch.delenv("CLEANBOT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")
    assert cache_dir() is None
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere")
    assert str(cache_dir()) == "/somewhere/cleanbot"
    monkeypatch.setenv("CLEANBOT_CACHE_DIR", "/else")
    assert str(cache_dir()) == "/else"


def test_no_cache_where_none_can_be_written(tmp_path, monkeypatch, model) -> None:
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("CLEANBOT_CACHE_DIR", str(tmp_path / "file" / "cache"))
    assert robot_model_from_xml(robot_description_xml(), source="a") == model


def test_a_broken_description_is_not_cached(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("CLEANBOT_CACHE_DIR", str(tmp_path / "cache"))
    for _ in range(2):
        with pytest.raises(RobotDescriptionError):
            robot_model_from_xml("<robot name='r'/>")
    assert not (tmp_path / "cache").exists()


# ----- broken descriptions ---------------------------------------------------------------


def _modified(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    text = default_description_path().read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "cleanbot.urdf.xacro"
    path.write_text(text)
    return path


def _error(path: Path) -> str:
    with pytest.raises(RobotDescriptionError) as info:
        load_robot_model(path)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_unmodified_copy_loads(tmp_path: Path, model: RobotModel) -> None:
    assert load_robot_model(_modified(tmp_path)) == model


def test_wrong_plugin_separation(tmp_path: Path) -> None:
    path = _modified(
        tmp_path,
        ("<wheelSeparation>${wheel_separation}", "<wheelSeparation>${wheel_separation + 0.04}"),
    )
    msg = _error(path)
    assert "wheel separation mismatch" in msg and "0.26" in msg and "0.3" in msg


def test_wrong_plugin_diameter(tmp_path: Path) -> None:
    path = _modified(tmp_path, ("<wheelDiameter>${2 * wheel_radius}", "<wheelDiameter>0.07"))
    assert "wheel diameter mismatch" in _error(path)


def test_missing_link(tmp_path: Path) -> None:
    path = _modified(
        tmp_path,
        ('<xacro:cliff_sensor prefix="left_front" angle="${cliff_front_angle}"/>', ""),
    )
    assert "missing required link 'left_front_cliff_sensor_link'" in _error(path)


def test_joint_to_missing_link(tmp_path: Path) -> None:
    path = _modified(tmp_path, ('<link name="imu_link"/>', ""))
    assert "unknown link 'imu_link'" in _error(path)


def test_missing_lidar_sensor(tmp_path: Path) -> None:
    path = _modified(tmp_path, ('<gazebo reference="hokuyo_link">', '<gazebo reference="other">'))
    assert 'missing <gazebo reference="hokuyo_link"><sensor type="ray">' in _error(path)


def test_missing_extension_entry(tmp_path: Path) -> None:
    path = _modified(tmp_path, ('<cleaning width="0.30"/>', ""))
    assert "missing <cleaning> in <cleanbot>" in _error(path)


def test_wheels_off_the_floor(tmp_path: Path) -> None:
    path = _modified(tmp_path, ('<origin xyz="0 0 ${wheel_radius}"', '<origin xyz="0 0 0.05"'))
    assert "does not touch the floor" in _error(path)


def test_footprint_not_under_axle(tmp_path: Path) -> None:
    path = _modified(
        tmp_path,
        ('<origin xyz="0 ${side * wheel_separation / 2} 0"', '<origin xyz="0.02 ${side * 0.13} 0"'),
    )
    assert "must lie under the wheel axle centre" in _error(path)


def test_unreachable_spin_rate(tmp_path: Path) -> None:
    path = _modified(tmp_path, ('max_angular_speed="1.5"', 'max_angular_speed="4.0"'))
    assert "above max_wheel_speed" in _error(path)


def test_bad_number(tmp_path: Path) -> None:
    path = _modified(tmp_path, ("<samples>360</samples>", "<samples>many</samples>"))
    assert "is not a number" in _error(path)


def test_undefined_xacro_property(tmp_path: Path) -> None:
    path = _modified(tmp_path, ("${wheel_torque}", "${no_such_property}"))
    assert "cannot expand robot description" in _error(path)


def test_missing_file(tmp_path: Path) -> None:
    assert "not found" in _error(tmp_path / "nope.urdf.xacro")


def test_not_xml() -> None:
    with pytest.raises(RobotDescriptionError, match="not well-formed XML"):
        robot_model_from_xml("<robot><link></robot>")
    with pytest.raises(RobotDescriptionError, match="expected <robot>"):
        robot_model_from_xml("<world/>")
