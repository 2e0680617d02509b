"""What goes into a correction method and what comes out (frozen value objects).

Frames and conventions (the same as ``uavarm.config``'s frame B, z up):

- W: world, ENU (x east, y north, z up). B: body, x forward, y left, z up (FLU).
- Attitude: Z-Y-X Euler angles, R_WB = Rz(yaw) Ry(pitch) Rx(roll). Positive pitch turns the
  nose down and tilts the thrust toward +x_B; positive roll tilts it toward -y_B.
- The thesis's eq. 55 calls pitch θ, roll ψ and yaw ϕ (its ϕ is yaw, section 6.3).
- H: W turned by yaw about z; H and B differ only by roll and pitch.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uavarm.host.ident.arrays import FloatArray

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class WrenchSample:
    """The arm's wrench on the UAV at host time ``t_us``, in B.

    Force in N, torque about B's origin in N m. The firmware computes it for a level UAV
    (gravity along -z_B).
    """

    t_us: int
    force_b_n: Vec3
    torque_b_nm: Vec3

    def as_array(self) -> FloatArray:
        """Force and torque as one 6-vector (force_b_n xyz, torque_b_nm xyz)."""
        return np.array((*self.force_b_n, *self.torque_b_nm), dtype=np.float64)


@dataclass(frozen=True)
class WrenchPreview:
    """WRENCH_PREVIEW: the wrench predicted along the planned trajectory.

    Sample k is for host time ``t0_us + k * step_us``; ``wrench_b`` has rows (force xyz, torque
    xyz). ``received_us`` is when the last chunk arrived.
    """

    t0_us: int
    step_us: int
    wrench_b: FloatArray  # (n, 6)
    received_us: int

    def __post_init__(self) -> None:
        if self.step_us <= 0:
            raise ValueError("preview step must be positive")
        if self.wrench_b.ndim != 2 or self.wrench_b.shape[1] != 6 or self.wrench_b.shape[0] < 1:
            raise ValueError("preview wrench must be an (n >= 1, 6) array")

    @property
    def end_us(self) -> int:
        """Host time of the last sample."""
        return int(self.t0_us + (self.wrench_b.shape[0] - 1) * self.step_us)

    def covers(self, t_us: int) -> bool:
        """Tell whether ``t_us`` lies within the preview."""
        return self.t0_us <= t_us <= self.end_us

    def at(self, t_us: float) -> FloatArray:
        """Wrench at ``t_us`` (linear between samples, held beyond the ends)."""
        k = (t_us - self.t0_us) / self.step_us
        n = self.wrench_b.shape[0]
        if k <= 0.0:
            first: FloatArray = self.wrench_b[0].copy()
            return first
        if k >= n - 1:
            last: FloatArray = self.wrench_b[-1].copy()
            return last
        i = int(k)
        frac = k - i
        out: FloatArray = (1.0 - frac) * self.wrench_b[i] + frac * self.wrench_b[i + 1]
        return out

    def resample(self, t0_us: float, step_us: float, count: int) -> FloatArray:
        """``count`` samples from ``t0_us`` every ``step_us`` (linear, held beyond the ends)."""
        n = self.wrench_b.shape[0]
        k = (t0_us - self.t0_us + step_us * np.arange(count, dtype=np.float64)) / self.step_us
        k = np.clip(k, 0.0, n - 1.0)
        i = np.minimum(k.astype(np.intp), n - 2) if n > 1 else np.zeros(count, dtype=np.intp)
        if n == 1:
            return np.repeat(self.wrench_b, count, axis=0)
        frac = (k - i)[:, None]
        out: FloatArray = self.wrench_b[i] * (1.0 - frac) + self.wrench_b[i + 1] * frac
        return out


def _sym3(v: Sequence[float]) -> FloatArray:
    xx, yy, zz, xy, xz, yz = (float(e) for e in v)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=np.float64)


@dataclass(frozen=True)
class VehicleInertia:
    """The whole vehicle's (UAV + arm) inertia tensor, 3x3 kg m^2, about r_c, B axes.

    From the firmware's WRENCH telemetry (measured joint state). Tensor elements: the
    off-diagonal ones are ``-sum m x y`` etc.
    """

    combined_c_kgm2: FloatArray

    @classmethod
    def from_six(cls, six: Sequence[float]) -> VehicleInertia | None:
        """From the telemetry's six entries (xx yy zz xy xz yz); None when any is not finite."""
        if len(six) != 6:
            raise ValueError("inertia: need six entries (xx yy zz xy xz yz)")
        if not np.isfinite(np.asarray(six, dtype=np.float64)).all():
            return None
        return cls(_sym3(six))


class UavStateLike(Protocol):
    """The UAV state estimate and reference (W) the flight stack reports (host time ``t_us``)."""

    @property
    def t_us(self) -> int:
        """Host time of the estimate (us)."""

    @property
    def pos_w_m(self) -> Sequence[float]:
        """Position in W (m)."""

    @property
    def vel_w_mps(self) -> Sequence[float]:
        """Velocity in W (m/s)."""

    @property
    def roll_rad(self) -> float:
        """Roll (rad)."""

    @property
    def pitch_rad(self) -> float:
        """Pitch (rad)."""

    @property
    def yaw_rad(self) -> float:
        """Yaw (rad)."""

    @property
    def ref_pos_w_m(self) -> Sequence[float]:
        """Reference position in W (m)."""

    @property
    def ref_yaw_rad(self) -> float:
        """Reference yaw (rad)."""

    @property
    def ref_vel_w_mps(self) -> Sequence[float]:
        """Reference velocity in W (m/s)."""


@dataclass(frozen=True)
class UavState:
    """A concrete :class:`UavStateLike` (tests, benchmarks, replay)."""

    t_us: int
    pos_w_m: Vec3 = ZERO3
    vel_w_mps: Vec3 = ZERO3
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    ref_pos_w_m: Vec3 = ZERO3
    ref_yaw_rad: float = 0.0
    ref_vel_w_mps: Vec3 = ZERO3


class SetpointLike(Protocol):
    """The attitude controller's desired attitude and collective thrust (N)."""

    @property
    def roll_rad(self) -> float:
        """Roll (rad)."""

    @property
    def pitch_rad(self) -> float:
        """Pitch (rad)."""

    @property
    def thrust_n(self) -> float:
        """Collective thrust (N)."""


@dataclass(frozen=True)
class TelemetrySnapshot:
    """The latest telemetry the daemon holds at ``now_us`` (host time).

    ``state_rx_us`` is the host time the UAV state arrived (its age counts from there; when None,
    from the state's own ``t_us``, which must then be host time). ``true_wrench`` and
    ``true_preview`` are the simulator's ground truth: only the ``oracle`` method reads them.
    ``inertia`` is the firmware's mass-properties telemetry (None: not received).
    """

    now_us: int
    measured: WrenchSample | None
    preview: WrenchPreview | None = None
    desired: SetpointLike | None = None
    payload_kg: float | None = None
    state_rx_us: int | None = None
    true_wrench: WrenchSample | None = None
    true_preview: WrenchPreview | None = None
    inertia: VehicleInertia | None = None


class CorrectionStatus(enum.Enum):
    """Why a correction is what it is (the value is what the log's status column holds)."""

    ACTIVE = "active"
    FADING = "fading"  # telemetry is getting old: output scaled down
    STALE = "stale"  # telemetry older than the bound: output zero
    OFF_RESIDUAL = "off_residual"  # prediction residuals exceeded the bound: switched off
    NO_DATA = "no_data"  # nothing to compute from yet (no wrench, no model input, no mass)
    DISABLED = "disabled"  # mode "none"


@dataclass(frozen=True)
class Correction:
    """One cycle's output.

    Additions to the desired attitude (rad), a position-reference offset in W (m, used by
    ``mirrored``), the mass parameter for the altitude controller (kg, NaN when unknown: keep
    the flight stack's), and the status with its reason.
    """

    t_us: int
    mode: str
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    offset_w_m: Vec3
    mass_kg: float
    status: CorrectionStatus
    reason: str
    oracle: bool = False
