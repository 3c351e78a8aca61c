"""Read the robot's URDF/xacro description into a :class:`~cleanbot.robot.model.RobotModel`.

The description file (``cleanbot/data/robot/cleanbot.urdf.xacro``) is the only place the
robot's numbers are written down. This module expands it with ``xacro``, reads links,
joints and collision geometry with ``yourdfpy``, and reads the Gazebo sensor/plugin
elements and the package's own ``<cleanbot>`` extension element with lxml. Every link's
planar pose in ``base_footprint`` is computed by chaining the joint origins (joints at
their zero position).

Consistency is checked on the way in: wheel separation and diameter from the wheel joints
and geometry must match the diff-drive plugin, ``base_footprint`` must lie under the axle
centre, wheels and casters must touch the floor, and the speed limits must be reachable.
Any problem raises :class:`~cleanbot.core.errors.RobotDescriptionError` with one message.

``xacro`` and ``yourdfpy`` are imported inside the functions, so importing this module
is cheap. Reading a description takes half a second, most of it importing ``yourdfpy``
(and ``trimesh`` with it), so every model read is kept in a cache file
(:mod:`cleanbot.robot.model_cache`) that a later process expanding the same XML loads.
"""

from __future__ import annotations

import functools
import io
import math
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from cleanbot.core.errors import RobotDescriptionError
from cleanbot.core.geometry import Pose2D
from cleanbot.robot.model import (
    BumperSpec,
    CliffSensorSpec,
    EncoderSpec,
    ImuSpec,
    LidarSpec,
    RobotModel,
)

if TYPE_CHECKING:
    from lxml import etree

__all__ = [
    "DEFAULT_DESCRIPTION",
    "CLIFF_SENSOR_NAMES",
    "default_description_path",
    "robot_description_xml",
    "robot_model_from_xml",
    "load_robot_model",
]

#: File name of the packaged description, inside ``cleanbot/data/robot``.
DEFAULT_DESCRIPTION = "cleanbot.urdf.xacro"

#: The cliff sensors every description must have, by name (link ``<name>_cliff_sensor_link``).
CLIFF_SENSOR_NAMES = ("left", "right", "left_front", "right_front")

_ROOT_LINK = "base_footprint"
_BODY_LINK = "base_link"
_WHEEL_JOINTS = ("left_wheel_joint", "right_wheel_joint")
_CASTER_LINKS = ("front_caster_link", "rear_caster_link")
_LIDAR_LINK = "hokuyo_link"
_IMU_LINK = "imu_link"
_CLIFF_SUFFIX = "_cliff_sensor_link"
_TOL = 1e-6  # m / rad, for cross-checks between two statements of the same number


def default_description_path() -> Path:
    """Path of the packaged ``cleanbot.urdf.xacro``."""
    return Path(str(resources.files("cleanbot").joinpath("data", "robot", DEFAULT_DESCRIPTION)))


def robot_description_xml(path: str | os.PathLike[str] | None = None, **xacro_mappings: Any) -> str:
    """Expand a URDF/xacro file into URDF XML text (what ROS calls ``robot_description``).

    Parameters
    ----------
    path
        The ``.urdf.xacro`` (or plain ``.urdf``) file; the packaged description if omitted.
    **xacro_mappings
        Values for the file's ``xacro:arg`` arguments, e.g. ``ticks_per_rev=4096``.

    Raises
    ------
    RobotDescriptionError
        If the file is missing or xacro cannot expand it.
    """
    import xacro

    if path is None:
        with resources.as_file(
            resources.files("cleanbot").joinpath("data", "robot", DEFAULT_DESCRIPTION)
        ) as p:
            return _expand(xacro, Path(p), xacro_mappings)
    return _expand(xacro, Path(path), xacro_mappings)


def _expand(xacro: Any, path: Path, mappings: Mapping[str, Any]) -> str:
    if not path.is_file():
        raise RobotDescriptionError(f"robot description not found: {path}")
    try:
        doc = xacro.process_file(str(path), mappings={k: str(v) for k, v in mappings.items()})
        return doc.toxml()
    except Exception as exc:  # xacro raises XacroException, expat and name errors alike
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise RobotDescriptionError(f"cannot expand robot description {path}: {msg}") from exc


@functools.lru_cache(maxsize=1)
def _default_model() -> RobotModel:
    return robot_model_from_xml(robot_description_xml(), source=DEFAULT_DESCRIPTION)


def load_robot_model(
    path: str | os.PathLike[str] | None = None, **xacro_mappings: Any
) -> RobotModel:
    """Read a robot description file into a :class:`RobotModel`.

    The packaged description (``path=None``, no mappings) is read once and cached; callers
    get the same immutable object.

    Examples
    --------
    >>> m = load_robot_model()
    >>> m.wheel_separation, m.wheel_radius, m.lidar.n_beams
    (0.26, 0.033, 360)
    """
    if path is None and not xacro_mappings:
        return _default_model()
    xml = robot_description_xml(path, **xacro_mappings)
    return robot_model_from_xml(xml, source=str(path or DEFAULT_DESCRIPTION))


# --------------------------------------------------------------------------------------
# URDF → RobotModel
# --------------------------------------------------------------------------------------


def robot_model_from_xml(xml: str, *, source: str = "robot description") -> RobotModel:
    """Build a :class:`RobotModel` from expanded URDF XML text.

    ``source`` names the description in error messages.
    """
    from cleanbot.robot import model_cache

    cache = model_cache.cache_file(xml, source)
    model = model_cache.load(cache)
    if model is not None:
        return model
    from lxml import etree

    try:
        root = etree.fromstring(xml.encode("utf-8"))
    except etree.XMLSyntaxError as exc:
        msg = " ".join(str(exc).split())
        raise RobotDescriptionError(f"{source}: not well-formed XML: {msg}") from exc
    if root.tag != "robot":
        raise RobotDescriptionError(f"{source}: root element is <{root.tag}>, expected <robot>")
    model = _Reader(root, source, xml).model()
    model_cache.store(cache, model)
    return model


class _Reader:
    """One pass over one description; each method reads one part of the model."""

    def __init__(self, root: etree._Element, source: str, xml: str) -> None:
        import yourdfpy

        self.root = root
        self.source = source
        try:
            urdf = yourdfpy.URDF.load(
                io.BytesIO(xml.encode("utf-8")),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        except Exception as exc:
            self.fail(f"malformed URDF ({type(exc).__name__}: {exc})")
        self.robot = urdf.robot
        self.links = {link.name: link for link in self.robot.links}
        self.joints = {joint.name: joint for joint in self.robot.joints}
        self.transforms = self._link_transforms()

    def fail(self, msg: str) -> NoReturn:
        raise RobotDescriptionError(" ".join(f"{self.source}: {msg}".split()))

    # ----- kinematic tree -----------------------------------------------------------

    def _link_transforms(self) -> dict[str, np.ndarray]:
        """4x4 pose of every link in base_footprint, joints at zero position."""
        if _ROOT_LINK not in self.links:
            self.fail(f"missing required link '{_ROOT_LINK}'")
        children: dict[str, list[Any]] = {}
        parent_of: dict[str, str] = {}
        for joint in self.robot.joints:
            for end in (joint.parent, joint.child):
                if end not in self.links:
                    self.fail(f"joint '{joint.name}' refers to unknown link '{end}'")
            if joint.child in parent_of:
                self.fail(f"link '{joint.child}' has two parent joints")
            parent_of[joint.child] = joint.name
            children.setdefault(joint.parent, []).append(joint)
        roots = [name for name in self.links if name not in parent_of]
        if roots != [_ROOT_LINK]:
            self.fail(f"the kinematic tree must have the single root '{_ROOT_LINK}', found {roots}")
        transforms = {_ROOT_LINK: np.eye(4)}
        stack = [_ROOT_LINK]
        while stack:
            parent = stack.pop()
            for joint in children.get(parent, ()):
                origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
                transforms[joint.child] = transforms[parent] @ origin
                stack.append(joint.child)
        if len(transforms) != len(self.links):  # a loop of links detached from the root
            self.fail("the kinematic tree contains a cycle")
        return transforms

    def require_link(self, name: str) -> Any:
        if name not in self.links:
            self.fail(f"missing required link '{name}'")
        return self.links[name]

    def pose(self, link: str) -> Pose2D:
        self.require_link(link)
        return _planar(self.transforms[link])

    def collision_geometry(self, link: str, kind: str) -> tuple[Any, np.ndarray]:
        """The first collision geometry of ``link`` of type ``kind`` and its 4x4 pose."""
        for col in self.require_link(link).collisions:
            geom = getattr(col.geometry, kind, None)
            if geom is not None:
                origin = np.eye(4) if col.origin is None else np.asarray(col.origin, float)
                return geom, self.transforms[link] @ origin
        self.fail(f"link '{link}' needs a <collision> with a <{kind}> geometry")

    # ----- XML helpers ----------------------------------------------------------------

    def element(self, parent: etree._Element, path: str, what: str) -> etree._Element:
        el = parent.find(path)
        if el is None:
            self.fail(f"missing <{path}> in {what}")
        return el

    def number(
        self, parent: etree._Element, path: str, what: str, default: float | None = None
    ) -> float:
        el = parent.find(path)
        if el is None or el.text is None or not el.text.strip():
            if default is not None:
                return default
            self.fail(f"missing <{path}> in {what}")
        return self._float(el.text, f"<{path}> in {what}")

    def attribute(self, el: etree._Element, name: str, what: str) -> float:
        value = el.get(name)
        if value is None:
            self.fail(f"missing attribute '{name}' of {what}")
        return self._float(value, f"attribute '{name}' of {what}")

    def _float(self, text: str, what: str) -> float:
        try:
            value = float(text)
        except ValueError:
            self.fail(f"{what} is not a number: {text.strip()!r}")
        if not math.isfinite(value):
            self.fail(f"{what} is not finite: {text.strip()!r}")
        return value

    def positive(self, value: float, what: str) -> float:
        if not value > 0.0:
            self.fail(f"{what} must be positive, got {value:g}")
        return value

    def non_negative(self, value: float, what: str) -> float:
        if not value >= 0.0:
            self.fail(f"{what} must not be negative, got {value:g}")
        return value

    def gazebo_sensor(self, link: str, sensor_type: str) -> etree._Element:
        for gz in self.root.findall("gazebo"):
            if gz.get("reference") == link:
                sensor = gz.find(f"sensor[@type='{sensor_type}']")
                if sensor is not None:
                    return sensor
        self.fail(f'missing <gazebo reference="{link}"><sensor type="{sensor_type}">')

    def diff_drive_plugin(self) -> etree._Element:
        for plugin in self.root.findall("gazebo/plugin"):
            if "diff_drive" in (plugin.get("filename") or ""):
                return plugin
        self.fail(
            "missing the Gazebo diff-drive plugin (<gazebo><plugin filename=...diff_drive...>)"
        )

    def extension(self, path: str) -> etree._Element:
        ext = self.root.find("cleanbot")
        if ext is None:
            self.fail("missing the <cleanbot> extension element")
        return self.element(ext, path, "<cleanbot>")

    # ----- parts of the model -----------------------------------------------------------

    def drive(self) -> dict[str, float]:
        wheels = []
        for name in _WHEEL_JOINTS:
            joint = self.joints.get(name)
            if joint is None:
                self.fail(f"missing required joint '{name}'")
            if joint.type != "continuous":
                self.fail(f"joint '{name}' must be continuous, not {joint.type}")
            cyl, pose = self.collision_geometry(joint.child, "cylinder")
            # the wheel's rolling axis (its joint axis) must be lateral
            axis = self.transforms[joint.child][:3, :3] @ np.asarray(joint.axis, float)
            if abs(abs(axis[1]) - 1.0) > _TOL:
                self.fail(f"joint '{name}' must turn about the lateral (y) axis")
            wheels.append((joint, float(cyl.radius), pose[:3, 3]))
        (_, r_left, p_left), (_, r_right, p_right) = wheels
        if abs(r_left - r_right) > _TOL:
            self.fail(f"wheel radii differ: left {r_left:g} m, right {r_right:g} m")
        radius = self.positive(r_left, "wheel radius")
        if not p_left[1] > p_right[1]:
            self.fail("the left wheel must be on the +y side of the right wheel")
        mid = (p_left + p_right) / 2.0
        if abs(p_left[0] - p_right[0]) > _TOL or math.hypot(mid[0], mid[1]) > _TOL:
            self.fail(
                f"'{_ROOT_LINK}' must lie under the wheel axle centre, "
                f"axle centre is at ({mid[0]:g}, {mid[1]:g})"
            )
        for side, p in (("left", p_left), ("right", p_right)):
            if abs(p[2] - radius) > _TOL:
                self.fail(
                    f"{side} wheel does not touch the floor: axle at z={p[2]:g} m, "
                    f"wheel radius {radius:g} m"
                )
        separation = float(p_left[1] - p_right[1])

        plugin = self.diff_drive_plugin()
        what = "the diff-drive plugin"
        for tag, joint_name in zip(("leftJoint", "rightJoint"), _WHEEL_JOINTS, strict=True):
            named = (plugin.findtext(tag) or "").strip()
            if named != joint_name:
                self.fail(f"<{tag}> of {what} is '{named}', expected '{joint_name}'")
        plugin_sep = self.number(plugin, "wheelSeparation", what)
        if abs(plugin_sep - separation) > _TOL:
            self.fail(
                f"wheel separation mismatch: the wheel joints are {separation:g} m apart "
                f"but <wheelSeparation> of {what} is {plugin_sep:g} m"
            )
        plugin_diam = self.number(plugin, "wheelDiameter", what)
        if abs(plugin_diam - 2.0 * radius) > _TOL:
            self.fail(
                f"wheel diameter mismatch: the wheel geometry has diameter {2 * radius:g} m "
                f"but <wheelDiameter> of {what} is {plugin_diam:g} m"
            )
        accel = self.positive(self.number(plugin, "wheelAcceleration", what), "wheelAcceleration")
        torque = self.positive(self.number(plugin, "wheelTorque", what), "wheelTorque")
        return {
            "wheel_separation": separation,
            "wheel_radius": radius,
            "wheel_accel_limit": accel,
            "max_wheel_torque": torque,
        }

    def body(self) -> dict[str, float]:
        cyl, _ = self.collision_geometry(_BODY_LINK, "cylinder")
        inertial = self.links[_BODY_LINK].inertial
        if inertial is None or inertial.mass is None:
            self.fail(f"link '{_BODY_LINK}' needs an <inertial> with a <mass>")
        return {
            "body_radius": self.positive(float(cyl.radius), "body radius"),
            "body_height": self.positive(float(cyl.length), "body height"),
            "mass": self.positive(float(inertial.mass), "body mass"),
        }

    def casters(self) -> tuple[Pose2D, ...]:
        poses = []
        for link in _CASTER_LINKS:
            sphere, pose = self.collision_geometry(link, "sphere")
            if abs(pose[2, 3] - float(sphere.radius)) > _TOL:
                self.fail(f"caster '{link}' does not touch the floor")
            poses.append(_planar(pose))
        return tuple(poses)

    def limits(self, drive: Mapping[str, float]) -> dict[str, float]:
        el = self.extension("limits")
        what = "<cleanbot><limits>"
        out = {
            key: self.positive(self.attribute(el, key, what), key)
            for key in ("max_wheel_speed", "max_linear_speed", "max_angular_speed")
        }
        if out["max_linear_speed"] > out["max_wheel_speed"] + _TOL:
            self.fail(
                f"max_linear_speed {out['max_linear_speed']:g} m/s exceeds "
                f"max_wheel_speed {out['max_wheel_speed']:g} m/s"
            )
        spin_rim = out["max_angular_speed"] * drive["wheel_separation"] / 2.0
        if spin_rim > out["max_wheel_speed"] + _TOL:
            self.fail(
                f"max_angular_speed {out['max_angular_speed']:g} rad/s needs a wheel speed of "
                f"{spin_rim:g} m/s, above max_wheel_speed {out['max_wheel_speed']:g} m/s"
            )
        width = self.attribute(self.extension("cleaning"), "width", "<cleanbot><cleaning>")
        out["cleaning_width"] = self.positive(width, "cleaning width")
        return out

    def encoders(self) -> EncoderSpec:
        el = self.extension("encoders")
        what = "<cleanbot><encoders>"
        ticks = self.attribute(el, "ticks_per_rev", what)
        if ticks != int(ticks) or ticks < 1:
            self.fail(f"ticks_per_rev must be a positive integer, got {ticks:g}")
        slip = self.non_negative(self.attribute(el, "slip_std", what), "slip_std")
        return EncoderSpec(ticks_per_rev=int(ticks), slip_std=slip)

    def lidar(self) -> LidarSpec:
        sensor = self.gazebo_sensor(_LIDAR_LINK, "ray")
        what = f"the ray sensor of '{_LIDAR_LINK}'"
        ray = self.element(sensor, "ray", what)
        horiz = self.element(ray, "scan/horizontal", what)
        samples = self.number(horiz, "samples", what)
        if samples != int(samples) or samples < 1:
            self.fail(f"<samples> of {what} must be a positive integer, got {samples:g}")
        a_min = self.number(horiz, "min_angle", what)
        a_max = self.number(horiz, "max_angle", what)
        r_min = self.non_negative(self.number(ray, "range/min", what), "lidar range min")
        r_max = self.number(ray, "range/max", what)
        if not (a_max > a_min and r_max > r_min):
            self.fail(f"{what} needs min_angle < max_angle and range min < range max")
        noise = ray.find("noise")
        noise_std = 0.0 if noise is None else self.number(noise, "stddev", what, default=0.0)
        self.require_link(_LIDAR_LINK)
        try:
            transform = self.transforms[_LIDAR_LINK] @ _sdf_pose(sensor.findtext("pose"))
        except ValueError:
            self.fail(f"<pose> of {what} must be six numbers: {sensor.findtext('pose')!r}")
        return LidarSpec(
            frame=_LIDAR_LINK,
            pose=_planar(transform),
            height=float(transform[2, 3]),
            n_beams=int(samples),
            angle_min=a_min,
            angle_max=a_max,
            range_min=r_min,
            range_max=r_max,
            noise_std=self.non_negative(noise_std, "lidar noise stddev"),
            range_resolution=self.non_negative(
                self.number(ray, "range/resolution", what, default=0.0), "lidar range resolution"
            ),
            rate_hz=self.positive(self.number(sensor, "update_rate", what), "lidar update_rate"),
        )

    def imu(self) -> ImuSpec:
        sensor = self.gazebo_sensor(_IMU_LINK, "imu")
        what = f"the imu sensor of '{_IMU_LINK}'"

        def noise(path: str) -> tuple[float, float, float]:
            el = self.element(sensor, path, what)
            std = self.number(el, "stddev", what, default=0.0)
            bias_std = self.number(el, "bias_stddev", what, default=0.0)
            return (
                self.non_negative(std, f"<{path}/stddev>"),
                self.number(el, "bias_mean", what, default=0.0),
                self.non_negative(bias_std, f"<{path}/bias_stddev>"),
            )

        # planar robot: the yaw-rate gyro (z) and the forward accelerometer (x)
        g_std, g_bias, g_bias_std = noise("imu/angular_velocity/z/noise")
        a_std, a_bias, a_bias_std = noise("imu/linear_acceleration/x/noise")
        return ImuSpec(
            frame=_IMU_LINK,
            pose=self.pose(_IMU_LINK),
            rate_hz=self.positive(self.number(sensor, "update_rate", what), "imu update_rate"),
            gyro_noise_std=g_std,
            gyro_bias_mean=g_bias,
            gyro_bias_std=g_bias_std,
            accel_noise_std=a_std,
            accel_bias_mean=a_bias,
            accel_bias_std=a_bias_std,
        )

    def cliff_sensors(self) -> tuple[CliffSensorSpec, ...]:
        names = list(CLIFF_SENSOR_NAMES)
        names += sorted(
            link[: -len(_CLIFF_SUFFIX)]
            for link in self.links
            if link.endswith(_CLIFF_SUFFIX) and link[: -len(_CLIFF_SUFFIX)] not in names
        )
        return tuple(
            CliffSensorSpec(name=n, frame=n + _CLIFF_SUFFIX, pose=self.pose(n + _CLIFF_SUFFIX),
                            floor_point=self.floor_point(n + _CLIFF_SUFFIX))
            for n in names
        )

    def floor_point(self, link: str) -> tuple[float, float]:
        """Where the link's x axis (a sensor's optical axis) meets the floor (z = 0 of
        base_footprint); straight below the link when the axis does not point down."""
        t = self.transforms[link]
        origin, axis = t[:3, 3], t[:3, 0]
        if axis[2] < -1e-9 and origin[2] > 0.0:
            s = -origin[2] / axis[2]
            return float(origin[0] + s * axis[0]), float(origin[1] + s * axis[1])
        return float(origin[0]), float(origin[1])

    def bumper(self) -> BumperSpec:
        el = self.extension("bumper")
        what = "<cleanbot><bumper>"
        link = el.get("link")
        if not link:
            self.fail(f"missing attribute 'link' of {what}")
        half = self.positive(self.attribute(el, "half_angle", what), "bumper half_angle")
        if half > math.pi:
            self.fail(f"bumper half_angle must be at most pi, got {half:g}")
        return BumperSpec(frame=link, pose=self.pose(link), half_angle=half)

    def overall_height(self) -> float:
        """Top of the highest collision geometry above the floor (m)."""
        top = 0.0
        for name, link in self.links.items():
            for col in link.collisions:
                origin = np.eye(4) if col.origin is None else np.asarray(col.origin, float)
                pose = self.transforms[name] @ origin
                top = max(top, pose[2, 3] + _vertical_half_extent(col.geometry, pose))
        return float(top)

    def model(self) -> RobotModel:
        drive = self.drive()
        return RobotModel(
            name=self.root.get("name") or "robot",
            **drive,
            **self.body(),
            **self.limits(drive),
            caster_positions=self.casters(),
            lidar=self.lidar(),
            imu=self.imu(),
            cliff_sensors=self.cliff_sensors(),
            bumper=self.bumper(),
            encoders=self.encoders(),
            frames={name: _planar(self.transforms[name]) for name in self.links},
            overall_height=self.overall_height(),
        )


def _planar(t: np.ndarray) -> Pose2D:
    """Planar part (x, y, yaw) of a 4x4 transform."""
    r = t[:3, :3]
    if math.hypot(r[0, 0], r[1, 0]) > 1e-9:
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # x axis vertical: take the yaw from the y axis
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return Pose2D(float(t[0, 3]), float(t[1, 3]), yaw)


def _sdf_pose(text: str | None) -> np.ndarray:
    """4x4 transform of an SDF ``<pose>x y z roll pitch yaw</pose>`` (identity if absent)."""
    if not text or not text.split():
        return np.eye(4)
    x, y, z, roll, pitch, yaw = (float(v) for v in text.split())  # ValueError if malformed
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    t = np.eye(4)
    t[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    t[:3, 3] = (x, y, z)
    return t


def _vertical_half_extent(geometry: Any, pose: np.ndarray) -> float:
    """Half of the vertical extent of a primitive geometry at ``pose`` (0 for meshes)."""
    r = pose[:3, :3]
    if geometry.sphere is not None:
        return float(geometry.sphere.radius)
    if geometry.cylinder is not None:
        az = min(1.0, abs(r[2, 2]))
        cyl = geometry.cylinder
        return float(az * cyl.length / 2.0 + cyl.radius * math.sqrt(1.0 - az * az))
    if geometry.box is not None:
        return float(np.abs(r[2, :]) @ np.asarray(geometry.box.size, float) / 2.0)
    return 0.0
