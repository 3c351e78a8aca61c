"""Small dense linear algebra for compiled loops.

Gauss–Newton steps on SE(2) solve 3x3 systems thousands of times a second; written out,
such a solve is a few dozen flops, where ``np.linalg.solve`` in compiled code calls
LAPACK and costs seconds of compiling on first use.
"""

from __future__ import annotations

from numba import njit

__all__ = ["solve_sym3"]


@njit(cache=True)
def solve_sym3(h, b, out):
    """``out = h⁻¹ b`` for the symmetric 3x3 matrix ``h`` (its upper triangle is read),
    by the adjugate; returns the determinant (``out`` is left alone when it is 0).

    >>> import numpy as np
    >>> h = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]])
    >>> out = np.zeros(3); det = solve_sym3(h, np.array([1.0, 2.0, 3.0]), out)
    >>> round(det, 9), np.allclose(h @ out, [1.0, 2.0, 3.0])
    (18.0, True)
    """
    a, bb, c = h[0, 0], h[0, 1], h[0, 2]
    d, e, f = h[1, 1], h[1, 2], h[2, 2]
    det = a * (d * f - e * e) - bb * (bb * f - e * c) + c * (bb * e - d * c)
    if det == 0.0:
        return det
    i00 = (d * f - e * e) / det
    i01 = (c * e - bb * f) / det
    i02 = (bb * e - c * d) / det
    i11 = (a * f - c * c) / det
    i12 = (bb * c - a * e) / det
    i22 = (a * d - bb * bb) / det
    out[0] = i00 * b[0] + i01 * b[1] + i02 * b[2]
    out[1] = i01 * b[0] + i11 * b[1] + i12 * b[2]
    out[2] = i02 * b[0] + i12 * b[1] + i22 * b[2]
    return det
