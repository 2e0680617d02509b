"""The setpoints the MAVLink adapter corrects, and how (pure).

**SET_POSITION_TARGET_LOCAL_NED** (PX4 offboard, ArduPilot Guided): the correction enters as
the acceleration feed-forward (:mod:`.mavlink_frames`), added to whatever acceleration the
application sent, and the yaw addition is added to its yaw (or, when it sends only a yaw
rate, the addition's rate to its yaw rate). Position and velocity pass through. The type
mask (POSITION_TARGET_TYPEMASK: a set bit means "ignore") changes accordingly:

- the acceleration bits are cleared (the feed-forward is in them);
- a position without a velocity gets a zero velocity: PX4 treats a missing velocity as a
  zero feed-forward anyway, and ArduPilot's Guided mode takes a position with an
  acceleration only together with a velocity (its "pos+vel+accel" combination);
- a setpoint in another frame than MAV_FRAME_LOCAL_NED, a force setpoint (bit 512), or one
  with no position, velocity or acceleration passes unchanged (:attr:`Corrected.why` says).

**SET_ATTITUDE_TARGET** (a position controller on the companion, MRS-style): thesis eq. 55
on the quaternion: its Euler angles (ENU / FLU) plus the additions, back to a quaternion;
body rates, thrust and type mask pass through. One with the attitude ignored (bit 128,
rates only) passes unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from uavarm.host.flightstack.mavlink_frames import (
    Feedforward,
    Quat,
    euler_enu_to_quat_ned,
    quat_ned_to_euler_enu,
    wrap_pi,
)

MAV_FRAME_LOCAL_NED = 1
# POSITION_TARGET_TYPEMASK (common.xml): a set bit means "ignore this field".
IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
FORCE_SET = 512
IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048
IGNORE_POSITION = IGNORE_X | IGNORE_Y | IGNORE_Z
IGNORE_VELOCITY = IGNORE_VX | IGNORE_VY | IGNORE_VZ
IGNORE_ACCELERATION = IGNORE_AX | IGNORE_AY | IGNORE_AZ
# ATTITUDE_TARGET_TYPEMASK.
ATTITUDE_IGNORE = 128
THROTTLE_IGNORE = 64


@dataclass(frozen=True)
class PositionTarget:
    """The fields of SET_POSITION_TARGET_LOCAL_NED (NED, m, m/s, m/s^2, rad, rad/s)."""

    time_boot_ms: int
    target_system: int
    target_component: int
    coordinate_frame: int
    type_mask: int
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    afx: float = 0.0
    afy: float = 0.0
    afz: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0

    @classmethod
    def of(cls, msg: Any) -> PositionTarget:
        """Take the fields of a pymavlink message."""
        return cls(**{f.name: getattr(msg, f.name) for f in fields(cls)})

    def values(self) -> tuple[Any, ...]:
        """Return the fields in the message's order (for pymavlink's ``..._encode``)."""
        return tuple(getattr(self, f.name) for f in fields(self))

    def gives(self, bits: int) -> bool:
        """Tell whether any of the fields ``bits`` names is given (its ignore bit clear)."""
        return (self.type_mask & bits) != bits


@dataclass(frozen=True)
class AttitudeTarget:
    """The fields of SET_ATTITUDE_TARGET (quaternion NED to FRD, body rates FRD, thrust 0..1)."""

    time_boot_ms: int
    target_system: int
    target_component: int
    type_mask: int
    q: Quat
    body_roll_rate: float = 0.0
    body_pitch_rate: float = 0.0
    body_yaw_rate: float = 0.0
    thrust: float = 0.0

    @classmethod
    def of(cls, msg: Any) -> AttitudeTarget:
        """Take the fields of a pymavlink message."""
        q = tuple(float(v) for v in msg.q)
        return cls(
            msg.time_boot_ms, msg.target_system, msg.target_component, msg.type_mask,
            (q[0], q[1], q[2], q[3]), msg.body_roll_rate, msg.body_pitch_rate,
            msg.body_yaw_rate, msg.thrust,
        )  # fmt: skip

    def values(self) -> tuple[Any, ...]:
        """Return the fields in the message's order (for pymavlink's ``..._encode``)."""
        return (
            self.time_boot_ms, self.target_system, self.target_component, self.type_mask,
            list(self.q), self.body_roll_rate, self.body_pitch_rate, self.body_yaw_rate,
            self.thrust,
        )  # fmt: skip


@dataclass(frozen=True)
class Corrected:
    """A setpoint after the adapter: the corrected one, or the original and why not."""

    target: PositionTarget | AttitudeTarget
    corrected: bool
    why: str = ""  # why it passed unchanged (empty when corrected)


def correct_position_target(
    sp: PositionTarget, ff: Feedforward, yaw_rate_add_ned_rad_s: float = 0.0
) -> Corrected:
    """Add the feed-forward to an application's position setpoint (module docstring)."""
    if sp.coordinate_frame != MAV_FRAME_LOCAL_NED:
        return Corrected(sp, False, f"frame {sp.coordinate_frame} is not MAV_FRAME_LOCAL_NED")
    if sp.type_mask & FORCE_SET:
        return Corrected(sp, False, "a force setpoint (type_mask bit 512)")
    gives_pos = sp.gives(IGNORE_POSITION)
    gives_vel = sp.gives(IGNORE_VELOCITY)
    if not (gives_pos or gives_vel or sp.gives(IGNORE_ACCELERATION)):
        return Corrected(sp, False, "no position, velocity or acceleration to correct")
    mask = sp.type_mask & ~IGNORE_ACCELERATION
    a = ff.accel_ned_mps2
    out = replace(
        sp,
        afx=(0.0 if sp.type_mask & IGNORE_AX else sp.afx) + a[0],
        afy=(0.0 if sp.type_mask & IGNORE_AY else sp.afy) + a[1],
        afz=(0.0 if sp.type_mask & IGNORE_AZ else sp.afz) + a[2],
    )
    if gives_pos and not gives_vel:
        out = replace(out, vx=0.0, vy=0.0, vz=0.0)
        mask &= ~IGNORE_VELOCITY
    if gives_pos and any(ff.offset_ned_m):
        o = ff.offset_ned_m
        out = replace(out, x=out.x + o[0], y=out.y + o[1], z=out.z + o[2])
    if not sp.type_mask & IGNORE_YAW:
        out = replace(out, yaw=wrap_pi(sp.yaw + ff.yaw_ned_rad))
    elif not sp.type_mask & IGNORE_YAW_RATE:
        out = replace(out, yaw_rate=sp.yaw_rate + yaw_rate_add_ned_rad_s)
    return Corrected(replace(out, type_mask=mask), True)


def correct_attitude_target(
    sp: AttitudeTarget, roll_add_rad: float, pitch_add_rad: float, yaw_add_rad: float
) -> Corrected:
    """Thesis eq. 55 on an attitude setpoint's quaternion (ENU / FLU Euler additions)."""
    if sp.type_mask & ATTITUDE_IGNORE:
        return Corrected(sp, False, "attitude ignored (type_mask bit 128): rates only")
    if not math.isfinite(sum(sp.q)) or not any(sp.q):
        return Corrected(sp, False, "no usable quaternion")
    roll, pitch, yaw = quat_ned_to_euler_enu(sp.q)
    q = euler_enu_to_quat_ned(roll + roll_add_rad, pitch + pitch_add_rad,
                              wrap_pi(yaw + yaw_add_rad))  # fmt: skip
    return Corrected(replace(sp, q=q), True)


def hold_target(
    time_boot_ms: int,
    target: tuple[int, int],
    pos_ned_m: tuple[float, float, float],
    yaw_ned_rad: float,
    ff: Feedforward | None,
) -> PositionTarget:
    """Return the daemon's own position hold: position, zero velocity, acceleration, yaw.

    ``ff`` None (stale corrections): the same hold without the feed-forward.
    """
    mask = IGNORE_YAW_RATE  # position + velocity + acceleration + yaw
    sp = PositionTarget(time_boot_ms, target[0], target[1], MAV_FRAME_LOCAL_NED, mask,
                        *pos_ned_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_ned_rad, 0.0)  # fmt: skip
    if ff is None:
        return sp
    a = ff.accel_ned_mps2
    o = ff.offset_ned_m
    return replace(
        sp, afx=a[0], afy=a[1], afz=a[2], x=sp.x + o[0], y=sp.y + o[1], z=sp.z + o[2],
        yaw=wrap_pi(yaw_ned_rad + ff.yaw_ned_rad),
    )  # fmt: skip
