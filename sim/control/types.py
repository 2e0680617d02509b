"""Value objects passed between the pipeline's stages."""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Reference:
    """Tracker output: position, velocity, acceleration (world W) and yaw."""

    pos_w_m: Vec3
    vel_w_mps: Vec3
    acc_w_mps2: Vec3
    yaw_rad: float


@dataclass(frozen=True)
class AttitudeCommand:
    """Desired attitude (ZYX Euler angles) and collective thrust."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    thrust_n: float


@dataclass(frozen=True)
class Correction:
    """Additions the adder puts on the desired attitude (rad) and collective thrust (N)."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    thrust_n: float = 0.0
