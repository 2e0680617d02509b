"""Quaternion helpers on plain floats (w, x, y, z), Hamilton product, body -> world rotations."""

from __future__ import annotations

import math

from uavarm.sim.control.estimator import Quat, quat_from_euler, quat_to_matrix
from uavarm.sim.physics.rotation import Vec3

__all__ = [
    "Quat",
    "canonical",
    "conj",
    "mul",
    "quat_from_euler",
    "quat_to_matrix",
    "shortest_arc",
    "z_axis",
]


def mul(a: Quat, b: Quat) -> Quat:
    """Return the Hamilton product ``a b``."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


def conj(q: Quat) -> Quat:
    """Return the inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def canonical(q: Quat) -> Quat:
    """Return ``q`` or ``-q``, whichever has a non-negative scalar part."""
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def z_axis(q: Quat) -> Vec3:
    """Return the body z axis in world coordinates (third column of R)."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def shortest_arc(src: Vec3, dst: Vec3) -> Quat:
    """Return the smallest rotation taking unit vector ``src`` to ``dst`` (PX4's ``Quaternion``)."""
    cx = src[1] * dst[2] - src[2] * dst[1]
    cy = src[2] * dst[0] - src[0] * dst[2]
    cz = src[0] * dst[1] - src[1] * dst[0]
    d = src[0] * dst[0] + src[1] * dst[1] + src[2] * dst[2]
    cn = math.sqrt(cx * cx + cy * cy + cz * cz)
    if cn < 1e-5 and d < 0.0:
        # Opposite vectors: half a turn about any axis orthogonal to src.
        ax = (0.0, -src[2], src[1]) if abs(src[0]) < 0.9 else (-src[2], 0.0, src[0])
        n = math.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        return (0.0, ax[0] / n, ax[1] / n, ax[2] / n)
    w = d + math.sqrt(d * d + cn * cn)
    n = math.sqrt(w * w + cn * cn)
    return (w / n, cx / n, cy / n, cz / n)
