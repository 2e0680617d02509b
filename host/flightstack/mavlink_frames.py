"""MAVLink's frames and the project's, and the correction as an autopilot input (pure).

The one place where NED / FRD (MAVLink's local frame and body frame) meets the project's ENU
/ FLU (``uavarm.host.cycle``: W x east, y north, z up; B x forward, y left, z up):

- vectors (position, velocity, acceleration): ``ned = (y, x, -z)`` and back the same way;
- body vectors (rates): ``frd = (x, -y, -z)``;
- attitude: with ``T`` swapping x and y and flipping z, and ``T_b = diag(1, -1, -1)``,
  ``R_enu_flu = T R_ned_frd T_b``. For Z-Y-X Euler angles this is exactly
  ``roll_enu = roll_ned``, ``pitch_enu = -pitch_ned``, ``yaw_enu = pi/2 - yaw_ned``, for every
  attitude (``T T_b = Rz(pi/2)`` and ``T_b R(a) T_b`` flips the angles about y and z).
  A yaw *addition* therefore changes sign: +d in ENU is -d in NED.

The correction methods answer with Euler-angle additions for an adder between the position
and the attitude controller (thesis eq. 55). An autopilot that takes position setpoints
(PX4 offboard, ArduPilot Guided) has no such input, but its position controller adds an
acceleration feed-forward to its own output before it turns the acceleration into a tilt
(PX4 ``PositionControl``: body z along ``(a_x, a_y, g)``; ArduPilot: lean angles from the
acceleration). :func:`tilt_to_acceleration_h` is the acceleration whose tilt is the addition:
the thrust direction of ``(roll, pitch)`` in the heading frame H is
``(cos r sin p, -sin r, cos r cos p)``, and with the vertical part holding the weight the
horizontal acceleration is ``g`` times its horizontal part over its vertical part:
``a_H = g (tan p, -tan r / cos p)``. For a level desired attitude the autopilot's tilt is then
exactly the addition; about a tilted one, to first order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G_MPS2 = 9.80665

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # w, x, y, z


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, math.tau)
    return math.pi if wrapped == -math.pi else wrapped


def enu_to_ned(v_enu: Vec3) -> Vec3:
    """Return a world vector in NED (x north, y east, z down) from ENU."""
    return (v_enu[1], v_enu[0], -v_enu[2])


def ned_to_enu(v_ned: Vec3) -> Vec3:
    """Return a world vector in ENU (x east, y north, z up) from NED."""
    return (v_ned[1], v_ned[0], -v_ned[2])


def flu_to_frd(v_flu: Vec3) -> Vec3:
    """Return a body vector in FRD from FLU (the same map both ways)."""
    return (v_flu[0], -v_flu[1], -v_flu[2])


frd_to_flu = flu_to_frd


def euler_ned_to_enu(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Vec3:
    """Return Z-Y-X Euler angles in ENU / FLU from those in NED / FRD (exact)."""
    return (roll_rad, -pitch_rad, wrap_pi(math.pi / 2.0 - yaw_rad))


def euler_enu_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Vec3:
    """Return Z-Y-X Euler angles in NED / FRD from those in ENU / FLU (exact)."""
    return (roll_rad, -pitch_rad, wrap_pi(math.pi / 2.0 - yaw_rad))


def quat_to_euler(q: Quat) -> Vec3:
    """Return the Z-Y-X Euler angles (roll, pitch, yaw) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0:
        raise ValueError("quaternion of zero length")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Return the unit quaternion (w, x, y, z) of Z-Y-X Euler angles."""
    cr, sr = math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0)
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_ned_to_euler_enu(q_ned_frd: Quat) -> Vec3:
    """Return ENU / FLU Euler angles of a MAVLink attitude quaternion (NED to FRD)."""
    return euler_ned_to_enu(*quat_to_euler(q_ned_frd))


def euler_enu_to_quat_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Return the MAVLink attitude quaternion (NED to FRD) of ENU / FLU Euler angles."""
    return euler_to_quat(*euler_enu_to_ned(roll_rad, pitch_rad, yaw_rad))


def tilt_to_acceleration_h(roll_add_rad: float, pitch_add_rad: float) -> tuple[float, float]:
    """Return the horizontal acceleration (m/s^2, frame H, x forward, y left) of a tilt.

    The acceleration a position controller must add so that its own tilt is
    ``(roll_add, pitch_add)`` from level: ``g (tan p, -tan r / cos p)`` (module docstring).
    Positive pitch tilts the thrust toward +x, positive roll toward -y.
    """
    cp = math.cos(pitch_add_rad)
    return (G_MPS2 * math.tan(pitch_add_rad), -G_MPS2 * math.tan(roll_add_rad) / cp)


def body_z_heading_rad(roll_rad: float, pitch_rad: float) -> float:
    """Return the yaw setpoint offset at which PX4's body-z construction gives this attitude.

    PX4 builds its attitude setpoint from the thrust direction z and the yaw setpoint
    (``bodyzToAttitude``: y = z x (cos yaw_sp, sin yaw_sp, 0), x = y x z). For the Z-Y-X Euler
    attitude (roll, pitch, yaw) that needs ``yaw_sp = yaw + atan2(-sin pitch sin roll,
    cos roll)``: a second-order term (0.5 deg at 5 and 6 deg of tilt), which the adapter adds
    so that a tilt sent as an acceleration does not leak into the heading.
    """
    return math.atan2(-math.sin(pitch_rad) * math.sin(roll_rad), math.cos(roll_rad))


def heading_to_world(a_h: tuple[float, float], yaw_enu_rad: float) -> tuple[float, float]:
    """Rotate a horizontal vector from H to W (ENU) by the yaw."""
    c, s = math.cos(yaw_enu_rad), math.sin(yaw_enu_rad)
    return (c * a_h[0] - s * a_h[1], s * a_h[0] + c * a_h[1])


@dataclass(frozen=True)
class Feedforward:
    """The correction as a position-setpoint autopilot takes it, in MAVLink's local frame.

    ``accel_ned_mps2``: acceleration feed-forward (NED; z is 0: the tilt adds no vertical
    acceleration, the thrust magnitude is the autopilot's own). ``yaw_ned_rad``: the addition
    to a yaw setpoint (NED: the ENU addition with its sign flipped). ``offset_ned_m``: the
    position-reference offset (the ``mirrored`` method), NED.
    """

    accel_ned_mps2: Vec3
    yaw_ned_rad: float
    offset_ned_m: Vec3

    @property
    def is_zero(self) -> bool:
        """Tell whether the feed-forward changes nothing."""
        return not any((*self.accel_ned_mps2, self.yaw_ned_rad, *self.offset_ned_m))


def feedforward_ned(
    roll_add_rad: float,
    pitch_add_rad: float,
    yaw_add_rad: float,
    yaw_enu_rad: float,
    offset_w_m: Vec3 = (0.0, 0.0, 0.0),
) -> Feedforward:
    """Turn Euler-angle additions (ENU / FLU) into a NED feed-forward at heading ``yaw_enu_rad``.

    The tilt becomes the acceleration of :func:`tilt_to_acceleration_h`, turned from the
    heading frame into W by the vehicle's yaw and written in NED; the yaw addition becomes its
    NED counterpart (sign flipped); the W offset is written in NED.
    """
    a_h = tilt_to_acceleration_h(roll_add_rad, pitch_add_rad)
    a_w = heading_to_world(a_h, yaw_enu_rad)
    return Feedforward(
        enu_to_ned((a_w[0], a_w[1], 0.0)),
        -yaw_add_rad,
        enu_to_ned(offset_w_m),
    )
