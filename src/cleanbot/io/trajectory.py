"""Trajectory files: TUM format, one line per pose.

``t x y z qx qy qz qw`` with ``z = qx = qy = 0`` and ``(qz, qw) = (sin θ/2, cos θ/2)``;
lines starting with ``#`` are comments.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

__all__ = ["format_tum", "save_trajectory"]


def format_tum(trajectory: np.ndarray) -> str:
    """TUM trajectory text of (N, 4) ``[t, x, y, θ]`` rows (see the module docs).

    >>> print(format_tum(np.array([[1.5, 1.0, 2.0, math.pi]])), end="")
    # t x y z qx qy qz qw
    1.500000 1.000000 2.000000 0 0 0 1.000000000 0.000000000
    """
    lines = ["# t x y z qx qy qz qw"]
    for t, x, y, th in np.asarray(trajectory, float).reshape(-1, 4):
        half = 0.5 * math.remainder(th, 2.0 * math.pi)  # qw = cos(half) >= 0
        lines.append(f"{t:.6f} {x:.6f} {y:.6f} 0 0 0 {math.sin(half):.9f} {math.cos(half):.9f}")
    return "\n".join(lines) + "\n"


def save_trajectory(trajectory: np.ndarray, path: str | os.PathLike) -> Path:
    """Write :func:`format_tum` of ``trajectory`` to ``path`` atomically."""
    from cleanbot.core.atomic import atomic_write_text

    p = Path(path)
    atomic_write_text(p, format_tum(trajectory))
    return p
