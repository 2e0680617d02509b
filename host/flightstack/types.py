"""What passes between the daemon and the flight stack (frozen value objects).

In: the latest desired attitude and thrust and the UAV state estimate (the types themselves,
:class:`~uavarm.host.cycle.AttitudeSetpoint` and :class:`~uavarm.host.cycle.UavStateEstimate`,
are the shared vocabulary of ``uavarm.host.cycle``). Out: the correction as published
(Euler-angle additions, position-reference offset, mass parameter, flags) and the corrected
attitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.host.cycle import AttitudeSetpoint, CorrectionFlags, UavStateEstimate, Vec3


@dataclass(frozen=True)
class FlightStackInput:
    """The latest of each input, with the host time it arrived (None: nothing yet)."""

    setpoint: AttitudeSetpoint | None = None
    setpoint_rx_us: int | None = None
    state: UavStateEstimate | None = None
    state_rx_us: int | None = None


@dataclass(frozen=True)
class CorrectionOutput:
    """What the daemon publishes each cycle.

    ``corrected`` is the latest desired attitude plus the additions (yaw wrapped to
    (-pi, pi]; the thrust addition on its thrust); ``None`` until a setpoint has arrived.
    ``mass_kg`` is NaN when the daemon has no mass parameter to set (keep the flight stack's
    own). ``thrust_n`` is the addition to the collective thrust (N): a payload's weight fed
    forward at its pick-up (0 unless one was announced; ``uavarm.host.correct.mass``).
    """

    t_us: int  # host time
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    offset_w_m: Vec3
    mass_kg: float
    flags: CorrectionFlags
    corrected: AttitudeSetpoint | None = None
    thrust_n: float = 0.0


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, math.tau)
    return math.pi if wrapped == -math.pi else wrapped


def apply_correction(desired: AttitudeSetpoint, out: CorrectionOutput) -> AttitudeSetpoint:
    """Add the correction to a desired attitude and thrust (thesis eq. 55: the adder)."""
    return AttitudeSetpoint(
        desired.t_us,
        desired.roll_rad + out.roll_rad,
        desired.pitch_rad + out.pitch_rad,
        wrap_angle_rad(desired.yaw_rad + out.yaw_rad),
        desired.thrust_n + out.thrust_n,
        desired.seq,
    )
