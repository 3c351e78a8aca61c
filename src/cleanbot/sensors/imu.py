"""A planar IMU: yaw-rate gyro and x/y accelerometer with per-run bias and white noise.

The accelerometer measures the acceleration of its own mounting point, which differs from
the body origin's by the lever-arm terms of a rotating rigid body:
``a_p = a_o + alpha × r + omega × (omega × r)`` (tangential and centripetal parts). On a
level floor gravity has no x/y component. Biases are drawn once per run (Gazebo's
``bias_mean``/``bias_stddev`` semantics, with a random sign as Gazebo does) and held.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.types import ImuSample
from cleanbot.robot.model import ImuSpec

__all__ = ["lever_arm_acceleration", "ImuSamples", "ImuSimulator"]


class ImuSamples(Sequence):
    """A batch of readings, a read-only sequence of :class:`ImuSample` kept as one array.

    The simulator produces readings at 200 Hz; building an object for each one costs more
    than the whole IMU model, so the objects are made only when an element is read.
    :attr:`array` gives the (N, 4) rows ``(gyro_z, accel_x, accel_y, stamp)`` directly.

    >>> b = ImuSamples(np.array([[0.1, 0.0, 0.2, 1.0], [0.3, 0.0, 0.0, 1.005]]))
    >>> len(b), b[-1].gyro_z, [s.stamp for s in b]
    (2, 0.3, [1.0, 1.005])
    """

    __slots__ = ("array",)

    def __init__(self, array: np.ndarray) -> None:
        a = np.asarray(array, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 4:
            raise ConfigError(f"IMU samples need (N, 4) rows, got shape {a.shape}")
        a.flags.writeable = False
        self.array = a

    def __len__(self) -> int:
        return self.array.shape[0]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return ImuSamples(self.array[index])
        g, x, y, t = self.array[index].tolist()
        return ImuSample(g, x, y, t)

    def __repr__(self) -> str:
        return f"ImuSamples({len(self)} readings)"


def lever_arm_acceleration(
    ax: np.ndarray,
    ay: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    rx: float,
    ry: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration of the body point ``(rx, ry)`` given the origin's, in the body frame.

    Parameters
    ----------
    ax, ay : acceleration of the body origin, expressed in the body frame (m/s²). For a
        differential-drive body moving at ``v`` these are ``(dv/dt, v * omega)``.
    omega, alpha : yaw rate (rad/s) and yaw acceleration (rad/s²).
    rx, ry : the point in the body frame (m).

    >>> [float(a) for a in lever_arm_acceleration(0.0, 0.0, 2.0, 0.0, 0.5, 0.0)]
    [-2.0, 0.0]
    """
    w2 = np.multiply(omega, omega)
    return (
        np.asarray(ax) - np.multiply(alpha, ry) - w2 * rx,
        np.asarray(ay) + np.multiply(alpha, rx) - w2 * ry,
    )


@njit(cache=True)
def _readings(omega, alpha, ax, ay, rx, ry, c, s, bias, std_g, std_a, noise, out):
    for i in range(omega.shape[0]):
        w2 = omega[i] * omega[i]
        px = ax[i] - alpha[i] * ry - w2 * rx
        py = ay[i] + alpha[i] * rx - w2 * ry
        out[i, 0] = omega[i] + bias[0] + std_g * noise[i, 0]
        out[i, 1] = c * px + s * py + bias[1] + std_a * noise[i, 1]
        out[i, 2] = -s * px + c * py + bias[2] + std_a * noise[i, 2]
    return out


def _vec(a, n: int) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    return a if a.shape == (n,) else np.broadcast_to(a, (n,))


class ImuSimulator:
    """Turns the body's true motion into :class:`ImuSample` readings of ``imu_link``.

    Parameters
    ----------
    spec : rates, noise and bias figures, and the mounting pose in base_footprint.
    rng : the generator of the biases (drawn here, once) and of the white noise.
    """

    def __init__(self, spec: ImuSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        sign = np.where(rng.random(3) < 0.5, -1.0, 1.0)
        mags = rng.normal(
            [spec.gyro_bias_mean, spec.accel_bias_mean, spec.accel_bias_mean],
            [spec.gyro_bias_std, spec.accel_bias_std, spec.accel_bias_std],
        )
        self.gyro_bias = float(sign[0] * mags[0])
        self.accel_bias = (float(sign[1] * mags[1]), float(sign[2] * mags[2]))
        self._bias = np.array([self.gyro_bias, *self.accel_bias])
        self._c = math.cos(spec.pose.theta)
        self._s = math.sin(spec.pose.theta)

    def true_readings(
        self, omega, alpha, ax, ay
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Noise-free (gyro_z, accel_x, accel_y) in the IMU frame, vectorised.

        ``ax, ay`` are the body origin's acceleration in the body frame (see
        :func:`lever_arm_acceleration`).
        """
        px, py = lever_arm_acceleration(ax, ay, omega, alpha, self.spec.pose.x, self.spec.pose.y)
        # rotate body-frame vectors into the IMU frame (yaw offset of the mount)
        return (
            np.asarray(omega, dtype=float),
            self._c * px + self._s * py,
            -self._s * px + self._c * py,
        )

    def readings(self, omega, alpha, ax, ay) -> np.ndarray:
        """Noisy, biased readings as an (N, 3) array of (gyro_z, accel_x, accel_y).

        Arguments are scalars or length-N arrays (see :meth:`true_readings`).
        """
        n = max(np.size(omega), np.size(alpha), np.size(ax), np.size(ay))
        s = self.spec
        return _readings(
            _vec(omega, n), _vec(alpha, n), _vec(ax, n), _vec(ay, n),
            s.pose.x, s.pose.y, self._c, self._s,
            self._bias, s.gyro_noise_std, s.accel_noise_std, self.rng.standard_normal((n, 3)),
            np.empty((n, 3)),
        )

    def samples(self, omega, alpha, ax, ay, stamps) -> ImuSamples:
        """Noisy readings with their stamps (an :class:`ImuSamples` sequence)."""
        vals = self.readings(omega, alpha, ax, ay)
        stamps = np.atleast_1d(np.asarray(stamps, dtype=np.float64))
        if stamps.shape != (vals.shape[0],):
            raise ConfigError(f"expected {vals.shape[0]} IMU stamps, got shape {stamps.shape}")
        return ImuSamples(np.column_stack([vals, stamps]))
