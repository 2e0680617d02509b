"""Tilt that cancels a horizontal force, and frame rotations (conventions in ``types``).

Derivation. With R_WB = Rz(yaw) Ry(pitch) Rx(roll), the thrust direction z_B expressed in H
(W turned by yaw) is d = (cos roll sin pitch, -sin roll, cos roll cos pitch). The controller's
thrust vector is T d_D. The arm adds a horizontal force F_H (its x, y in B equal those in H to
first order in the tilt; the firmware puts the arm's weight along -z_B, so that part has no
horizontal component, as the real weight has none in H). To cancel it, the corrected thrust
vector must be t = T d_D - (F_x, F_y, 0): the vertical part is unchanged (the altitude loop
keeps it), the horizontal one cancels the arm. Its direction gives the corrected angles

    pitch = atan2(t_x, t_z),    roll = atan2(-t_y, hypot(t_x, t_z)),

and the additions are their differences from the desired angles. Near hover (d_D = e_z,
T = m g) this is pitch_add = atan2(-F_x, m g) ≈ -F_x / (m g) and roll_add ≈ +F_y / (m g): a
force toward +x_B gives a negative pitch (nose up), which tilts the thrust toward -x.
"""

from __future__ import annotations

import math

G_MPS2 = 9.80665


def thrust_direction_h(roll_rad: float, pitch_rad: float) -> tuple[float, float, float]:
    """Return the unit thrust direction z_B in H for the given roll and pitch."""
    cr = math.cos(roll_rad)
    return (cr * math.sin(pitch_rad), -math.sin(roll_rad), cr * math.cos(pitch_rad))


def angles_of_direction(t: tuple[float, float, float]) -> tuple[float, float]:
    """Return the roll and pitch whose thrust points along ``t`` (in H, any length)."""
    pitch = math.atan2(t[0], t[2])
    roll = math.atan2(-t[1], math.hypot(t[0], t[2]))
    return roll, pitch


def tilt_for_force(
    force_x_n: float, force_y_n: float, thrust_n: float, roll_rad: float, pitch_rad: float
) -> tuple[float, float]:
    """Return roll and pitch additions whose thrust cancels the horizontal force (F_x, F_y).

    ``thrust_n`` and the angles are the controller's desired thrust and attitude.
    """
    d = thrust_direction_h(roll_rad, pitch_rad)
    t = (thrust_n * d[0] - force_x_n, thrust_n * d[1] - force_y_n, thrust_n * d[2])
    roll_new, pitch_new = angles_of_direction(t)
    return roll_new - roll_rad, pitch_new - pitch_rad


def euler_additions_for_body_offset(
    roll_rad: float, pitch_rad: float, offset_b_rad: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Return Euler-angle additions that turn the attitude setpoint by ``offset_b_rad`` in B.

    An SO(3) attitude controller sees the error ``e_R = vee(R_d^T R - R^T R_d) / 2``. The
    torque feed-forward wants it to be exactly ``-offset`` (a rotation vector in the body
    frame) while the UAV holds the setpoint ``R = Rz(yaw) Ry(pitch) Rx(roll)``: the setpoint
    must then be ``R Exp(offset)``. Adding the offset's components to the Euler angles instead
    is right only to first order: with roll and pitch offsets of a few degrees each, the error
    gets a yaw part of about ``offset_x * offset_y / 2`` (0.6 mrad for 2 deg each), which the
    yaw loop then turns into a real yaw drift. The yaw angle does not change the additions
    (it rotates the whole product about world z), so it is not an argument.
    """
    # R = Ry(pitch) Rx(roll) Exp(offset) in scalars (scipy's Rotation costs ~80 us a call).
    # Exp by Rodrigues: E = I + a K + b (w w^T - t^2 I), K = [w]x, a = sin t / t,
    # b = (1 - cos t) / t^2 (Taylor series below 1e-4 rad, exact to double precision).
    wx, wy, wz = (float(v) for v in offset_b_rad)
    t2 = wx * wx + wy * wy + wz * wz
    if t2 < 1e-8:
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    diag = 1.0 - b * t2
    e00, e11, e22 = diag + b * wx * wx, diag + b * wy * wy, diag + b * wz * wz
    e01, e10 = b * wx * wy - a * wz, b * wx * wy + a * wz
    e02, e20 = b * wx * wz + a * wy, b * wx * wz - a * wy
    e12, e21 = b * wy * wz - a * wx, b * wy * wz + a * wx
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    # Rows of Ry(pitch) Rx(roll): (cp, sp sr, sp cr), (0, cr, -sr), (-sp, cp sr, cp cr).
    r00 = cp * e00 + sp * sr * e10 + sp * cr * e20
    r10 = cr * e10 - sr * e20
    r20 = -sp * e00 + cp * sr * e10 + cp * cr * e20
    r21 = -sp * e01 + cp * sr * e11 + cp * cr * e21
    r22 = -sp * e02 + cp * sr * e12 + cp * cr * e22
    # Intrinsic ZYX angles of R = Rz(yaw) Ry(pitch) Rx(roll), pitch in [-pi/2, pi/2].
    yaw_c = math.atan2(r10, r00)
    pitch_c = math.atan2(-r20, math.hypot(r00, r10))
    roll_c = math.atan2(r21, r22)
    dyaw = math.remainder(yaw_c, 2.0 * math.pi)
    return roll_c - roll_rad, pitch_c - pitch_rad, dyaw


def yaw_torque_of_effective_gravity(
    force_b_n: tuple[float, float, float],
    torque_b_nm: tuple[float, float, float],
    total_mass_kg: float,
) -> float:
    """Return the yaw torque the firmware's level-UAV wrench leaves out (N m, about z_B).

    The firmware puts the arm's weight along -z_B. But the thrust has no x/y part in B, so
    the gravity the arm feels in B, less the UAV's acceleration, is tilted by the arm's own
    horizontal force: ``g_eff_xy = -F_xy / M`` (``M`` = UAV + arm + payload, with ``F`` the
    level model's force). Whether the UAV recoils or tilts to hold its place, the arm's weight
    then has a moment about the joint-1 axis: ``dM_z = (r_c x m g_eff)_z``. With the level
    model's static moments ``m g (r_x, r_y) = (M_y, -M_x)`` that is
    ``-(M_x F_x + M_y F_y) / (M g)``. For a payload swept about joint 1 it is
    ``+(m r)^2 theta1'' / M``: the yaw reaction of an arm of inertia J is ``J - (m r)^2 / M``,
    not J (0.5 kg at 0.15 m under a 2.6 kg UAV: 16 % less).
    """
    if not (math.isfinite(total_mass_kg) and total_mass_kg > 0.0):
        return 0.0
    fx, fy = force_b_n[0], force_b_n[1]
    mx, my = torque_b_nm[0], torque_b_nm[1]
    return -(mx * fx + my * fy) / (total_mass_kg * G_MPS2)


def heading_to_world(x_h: float, y_h: float, yaw_rad: float) -> tuple[float, float]:
    """Rotate a horizontal vector from H into W."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * x_h - s * y_h, s * x_h + c * y_h
