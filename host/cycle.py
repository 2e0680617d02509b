"""What one daemon cycle sees and what it answers: the shared vocabulary of the correction path.

Every cycle the daemon (``host/daemon``) freezes the firmware's telemetry and the flight stack's
inputs into one :class:`Snapshot`; a correction step (``host/correct``'s methods, or a
plug-in) answers with one :class:`Correction`; :func:`correction_flags` turns its status into
the flags the flight stack receives. The daemon and the correction methods both speak this
module and neither imports the other.

Frames and conventions (the same as ``uavarm.config``'s frame B, z up):

- W: world, ENU (x east, y north, z up). B: body, x forward, y left, z up (FLU).
- Attitude: Z-Y-X Euler angles, R_WB = Rz(yaw) Ry(pitch) Rx(roll). Positive pitch turns the
  nose down and tilts the thrust toward +x_B; positive roll tilts it toward -y_B.
- The thesis's eq. 55 calls pitch θ, roll ψ and yaw ϕ (its ϕ is yaw, section 6.3).
- H: W turned by yaw about z; H and B differ only by roll and pitch.
- Times are host time in µs (the daemon's monotonic clock; simulated time in the simulator);
  firmware sample times are mapped to it by the link's clock fit.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from uavarm.config import ArmParams
from uavarm.protocol.messages import PARAMS_BY_NAME

FloatArray = npt.NDArray[np.float64]
Vec3 = tuple[float, float, float]
Pair = tuple[float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


# ------------------------------------------------------------------------------ the arm


@dataclass(frozen=True)
class WrenchPayload:
    """The payload a WRENCH frame was computed with, and the changes of it by then.

    ``rev`` is the firmware's payload-schedule revision in force at the sample (a preview of
    another revision was computed for another expected payload); ``changes`` counts the
    changes of the payload in use that took effect by the sample, ``events`` those of them
    that were PAYLOAD_EVENTs, announced ahead (a pick-up or release: the physical payload
    changed). A change that is not an event is knowledge only: ``m3_kg`` set, or the online
    estimate adopted.
    """

    mass_kg: float
    rev: int
    changes: int
    events: int


@dataclass(frozen=True)
class WrenchSample:
    """The arm's wrench on the UAV at host time ``t_us``, in B (one half of a WRENCH frame).

    Force in N, torque about B's origin in N m; ``com_b_m`` is the combined UAV + arm centre
    of mass r_c. The firmware computes all of it for a level UAV (gravity along -z_B), once
    from the measured joint state and once from the planned one, with the payload
    ``payload`` (None: not known, a sample not from a WRENCH frame).
    """

    t_us: int
    force_b_n: Vec3
    torque_b_nm: Vec3
    com_b_m: Vec3 = ZERO3
    payload: WrenchPayload | None = None

    def as_array(self) -> FloatArray:
        """Force and torque as one 6-vector (force_b_n xyz, torque_b_nm xyz)."""
        return np.array((*self.force_b_n, *self.torque_b_nm), dtype=np.float64)


# How far ahead the firmware's wrench preview reaches as shipped: preview_samples samples at
# preview_dt_ms (the parameters' defaults: 32 x 10 ms = 320 ms).
PREVIEW_HORIZON_S = (
    PARAMS_BY_NAME["preview_samples"].default * PARAMS_BY_NAME["preview_dt_ms"].default / 1000.0
)


@dataclass(frozen=True)
class WrenchPreview:
    """An assembled WRENCH_PREVIEW: the wrench predicted along the planned trajectory.

    Sample k is for host time ``t0_us + k * step_us``; ``wrench_b`` has rows (force_b_n xyz,
    torque_b_nm xyz). ``received_us`` is when its last chunk arrived.
    """

    t0_us: int
    step_us: int
    wrench_b: FloatArray  # (n, 6)
    received_us: int
    preview_id: int = 0
    trajectory_id: int = 0
    payload_rev: int | None = None  # the payload schedule it was computed for (None: unknown)

    def __post_init__(self) -> None:
        if self.step_us <= 0:
            raise ValueError("preview step must be positive")
        if self.wrench_b.ndim != 2 or self.wrench_b.shape[1] != 6 or self.wrench_b.shape[0] < 1:
            raise ValueError("preview wrench must be an (n >= 1, 6) array")

    @property
    def force_b_n(self) -> FloatArray:
        """Force of every sample, (n, 3)."""
        force: FloatArray = self.wrench_b[:, :3]
        return force

    @property
    def torque_b_nm(self) -> FloatArray:
        """Torque of every sample, (n, 3)."""
        torque: FloatArray = self.wrench_b[:, 3:]
        return torque

    @property
    def t_us(self) -> FloatArray:
        """Host time of every sample."""
        k = np.arange(self.wrench_b.shape[0], dtype=np.float64)
        times: FloatArray = self.t0_us + self.step_us * k
        return times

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


@dataclass(frozen=True)
class JointSample:
    """A JOINT_STATE sampled at host time ``t_us`` (arrived at ``rx_us``): joints 1 and 2.

    ``trajectory_id`` counts the firmware's trajectories; ``mode`` is its ``Mode`` number.
    """

    t_us: int
    rx_us: int
    measured_angle_rad: Pair
    measured_rate_rad_s: Pair
    measured_accel_rad_s2: Pair
    planned_angle_rad: Pair
    planned_rate_rad_s: Pair
    planned_accel_rad_s2: Pair
    servo_load: Pair  # signed fraction of full load
    trajectory_id: int = 0
    mode: int = 0


@dataclass(frozen=True)
class PayloadInfo:
    """A PAYLOAD frame on the host clock.

    The payload the firmware's wrench model uses, its announced changes, and the online
    estimate from joint 2's holding torque. Times are host µs (mapped from the firmware
    clock; None: none). ``source``, ``last_event_kind`` and ``estimate_state`` are the
    ``PayloadSource``, ``PayloadEventKind`` and ``PayloadEstimateState`` numbers of the
    protocol.
    """

    t_us: int
    source: int
    in_use_kg: float
    in_use_radius_m: float
    configured_kg: float
    rev: int
    changes: int
    events_applied: int
    last_change_us: int | None
    last_event_kind: int
    events_pending: int
    next_event_us: int | None
    next_event_kg: float
    estimate_kg: float
    estimate_sigma_kg: float
    estimate_state: int
    estimate_confident: bool
    estimate_samples: int
    estimate_restarts: int
    hold_sin_theta2: float
    next_event_kind: int = 0  # PayloadEventKind of the next pending event (0: none)


# ------------------------------------------------------------------------------ the flight stack


@dataclass(frozen=True)
class AttitudeSetpoint:
    """Desired attitude and collective thrust (Euler angles, rad; thrust in N).

    The position controller's output, the first input of the adder (thesis section 8.3.1).
    """

    t_us: int  # sender's clock
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    thrust_n: float
    seq: int = 0


@dataclass(frozen=True)
class UavStateEstimate:
    """UAV state estimate and the tracker's reference, world frame W (z up)."""

    t_us: int  # sender's clock
    pos_w_m: Vec3 = ZERO3
    vel_w_mps: Vec3 = ZERO3
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    ref_pos_w_m: Vec3 = ZERO3
    ref_yaw_rad: float = 0.0
    ref_vel_w_mps: Vec3 = ZERO3
    seq: int = 0


# ------------------------------------------------------------------------------ one cycle


@dataclass(frozen=True)
class Snapshot:
    """What a correction step sees in one cycle at host time ``now_us``.

    The telemetry fields (``measured``, ``planned``, ``preview``, ``inertia``, ``joint``) are
    the newest the daemon holds, None before the first one and while the link is down.
    ``stale`` is the daemon's verdict (no link, no wrench yet, or the newest older than its
    bound; ``age_us`` is that age); the daemon zeroes the attitude additions of a stale cycle
    whatever the step answers. ``setpoint`` and ``state`` are the flight stack's latest, with
    the host time each arrived (a state's age counts from ``state_rx_us``; when None, from its
    own ``t_us``, which must then be host time). ``payload_kg`` is a payload the daemon has
    been told about (None: the configured one); ``payload`` the firmware's latest PAYLOAD
    frame (its payload, the pending PAYLOAD_EVENTs and the online estimate; None: none yet).

    ``true_wrench`` and ``true_preview`` are the SIMULATOR'S GROUND TRUTH, for the labelled
    ``oracle`` method only; nothing real fills them.
    """

    now_us: int
    measured: WrenchSample | None = None
    preview: WrenchPreview | None = None
    setpoint: AttitudeSetpoint | None = None
    state: UavStateEstimate | None = None
    setpoint_rx_us: int | None = None
    state_rx_us: int | None = None
    planned: WrenchSample | None = None
    inertia: VehicleInertia | None = None
    joint: JointSample | None = None
    link_up: bool = True
    stale: bool = False
    age_us: float | None = None  # now - sample time of the newest wrench (None: none yet)
    payload_kg: float | None = None
    payload: PayloadInfo | None = None
    # Simulator ground truth: only the oracle reads these.
    true_wrench: WrenchSample | None = None
    true_preview: WrenchPreview | None = None


class CorrectionStatus(enum.Enum):
    """Why a correction is what it is (the value starts the flight log's status column)."""

    ACTIVE = "active"
    FADING = "fading"  # telemetry is getting old: output scaled down
    STALE = "stale"  # telemetry older than the bound: output zero
    OFF_RESIDUAL = "off_residual"  # prediction residuals exceeded the bound: switched off
    OFF = "off"  # switched off for another reason (the daemon's: step_error)
    NO_DATA = "no_data"  # nothing to compute from yet (no wrench, no UAV state, no thrust)
    DISABLED = "disabled"  # method "none"

    @property
    def switched_off(self) -> bool:
        """Tell whether the correction is off until its cause goes away."""
        return self in (CorrectionStatus.OFF, CorrectionStatus.OFF_RESIDUAL)


@dataclass(frozen=True)
class Correction:
    """One cycle's answer.

    Additions to the desired attitude (rad, thesis eq. 55), a position-reference offset in W
    (m, used by ``mirrored``), the mass parameter for the altitude controller (kg; NaN: none
    to set, the flight stack keeps its own), an addition to the collective thrust (N: the
    weight of a payload picked up, fed forward at the pick-up; see
    :mod:`uavarm.host.correct.mass`), the method that computed it, and the status with its
    reason. ``oracle`` marks a correction computed from the simulator's ground truth.
    """

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    offset_w_m: Vec3 = ZERO3
    mass_kg: float = math.nan
    method: str = "none"
    status: CorrectionStatus = CorrectionStatus.NO_DATA
    reason: str = ""
    oracle: bool = False
    thrust_n: float = 0.0

    @property
    def status_text(self) -> str:
        """The flight log's status column: ``status`` or ``status:reason``."""
        return f"{self.status.value}:{self.reason}" if self.reason else self.status.value

    def finite(self) -> bool:
        """Tell whether every number is finite (a NaN mass means "unset" and is allowed)."""
        values = (self.roll_rad, self.pitch_rad, self.yaw_rad, *self.offset_w_m, self.thrust_n)
        return all(math.isfinite(v) for v in values) and not math.isinf(self.mass_kg)


class CorrectionFlags(enum.IntFlag):
    """Why a correction is what it is, for the flight stack (bit layout: the UDP format)."""

    NONE = 0
    ACTIVE = 1  # a correction is being applied
    STALE = 2  # telemetry older than the bound: correction forced to zero
    SWITCHED_OFF = 4  # residual bound exceeded (or the step failed): off until it recovers
    LINK_DOWN = 8  # no firmware link
    CORRECTED_VALID = 16  # the corrected attitude fields hold a value


def correction_flags(correction: Correction, link_up: bool) -> CorrectionFlags:
    """Map a correction's status to the flight stack's flags (the one place that does).

    ``STALE`` for a stale status, ``SWITCHED_OFF`` for a switched-off one, else ``ACTIVE``
    when any addition or offset is non-zero; ``LINK_DOWN`` without a firmware link.
    ``CORRECTED_VALID`` is the wire format's business (it knows whether a setpoint exists).
    """
    c = correction
    flags = CorrectionFlags.NONE
    if c.status is CorrectionStatus.STALE:
        flags |= CorrectionFlags.STALE
    elif c.status.switched_off:
        flags |= CorrectionFlags.SWITCHED_OFF
    elif any((c.roll_rad, c.pitch_rad, c.yaw_rad, *c.offset_w_m, c.thrust_n)):
        flags |= CorrectionFlags.ACTIVE
    if not link_up:
        flags |= CorrectionFlags.LINK_DOWN
    return flags


# ------------------------------------------------------------------------------ the plug-in point


class CorrectionStep(Protocol):
    """What the daemon calls once per cycle."""

    def __call__(self, snapshot: Snapshot) -> Correction:
        """Return this cycle's correction for ``snapshot``."""
        ...


@runtime_checkable
class DescribedStep(Protocol):
    """A step that can say what it will do (the daemon logs each line as a ``start`` event)."""

    def describe(self) -> tuple[str, ...]:
        """Return one line per fact worth logging at start."""
        ...


# factory(options, model_path, arm): the [correction] table without ``factory``, the --model
# path (None: none given) and the [arm] parameters (defaults without an [arm] section).
StepFactory = Callable[[Mapping[str, Any], str | None, ArmParams], CorrectionStep]
