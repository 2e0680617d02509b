"""Small rotation helpers on plain floats (the physics step is too short for numpy calls).

Euler angles are ZYX (yaw about z, then pitch about the new y, then roll about x), the MRS and
thesis convention: ``R = Rz(yaw) Ry(pitch) Rx(roll)`` maps body (B) to world (W) vectors.
A matrix is a row-major 9-tuple; a vector a 3-tuple.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]


def rot_zyx(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Mat3:
    """Rotation matrix body -> world for ZYX Euler angles."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return (
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )


def euler_zyx(r: Mat3) -> Vec3:
    """(roll, pitch, yaw) of a rotation matrix (pitch clamped to +-90 degrees)."""
    sp = -r[6]
    sp = 1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp)
    return (math.atan2(r[7], r[8]), math.asin(sp), math.atan2(r[3], r[0]))


def mul_mv(r: Mat3, v: Vec3) -> Vec3:
    """R v."""
    x, y, z = v
    return (
        r[0] * x + r[1] * y + r[2] * z,
        r[3] * x + r[4] * y + r[5] * z,
        r[6] * x + r[7] * y + r[8] * z,
    )


def mul_mtv(r: Mat3, v: Vec3) -> Vec3:
    """R^T v."""
    x, y, z = v
    return (
        r[0] * x + r[3] * y + r[6] * z,
        r[1] * x + r[4] * y + r[7] * z,
        r[2] * x + r[5] * y + r[8] * z,
    )


def euler_rates(roll_rad: float, pitch_rad: float, omega_b: Vec3) -> Vec3:
    """ZYX Euler-angle rates from body angular velocity (singular at pitch = +-90 deg)."""
    p, q, r = omega_b
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    cp = math.cos(pitch_rad)
    tp = math.tan(pitch_rad)
    return (
        p + (q * sr + r * cr) * tp,
        q * cr - r * sr,
        (q * sr + r * cr) / cp,
    )


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi] (exact for angles already inside)."""
    return math.remainder(angle_rad, 2.0 * math.pi)
