"""The fixed streams of a flight log and their columns.

Other components (identification, the simulator's evaluation) read these names: change them
only together with ``LOG_FORMAT_VERSION`` and every reader.

Every ``t_us`` column is host time in microseconds (the daemon's monotonic clock, or simulated
time in the simulator); firmware timestamps are mapped to it by the link's time
synchronisation. ``joint_state.fw_t_us`` keeps the raw firmware clock as well.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

# 2: correction.thrust_n (the payload's weight fed forward), the payload stream.
LOG_FORMAT_VERSION = 2

# Arm joints the firmware reports (2-DOF arm).
JOINT_COUNT = 2


class ColumnKind(enum.Enum):
    """How a column is written and read back."""

    INT = "int"
    FLOAT = "float"
    TEXT = "text"


@dataclass(frozen=True)
class Column:
    """One CSV column."""

    name: str
    kind: ColumnKind


@dataclass(frozen=True)
class StreamSchema:
    """One stream: its file is ``<name>.csv`` with the column names as the header row."""

    name: str
    columns: tuple[Column, ...]
    doc: str
    # A stream that older logs (and flights without its source) lack: missing is no problem.
    optional: bool = False

    @property
    def file_name(self) -> str:
        """File name of the stream inside the flight directory."""
        return f"{self.name}.csv"

    @property
    def column_names(self) -> tuple[str, ...]:
        """Column names in file order."""
        return tuple(c.name for c in self.columns)


def _f(*names: str) -> tuple[Column, ...]:
    return tuple(Column(n, ColumnKind.FLOAT) for n in names)


def _xyz(prefix: str) -> tuple[str, ...]:
    return (f"{prefix}_x", f"{prefix}_y", f"{prefix}_z")


def _per_joint(prefix: str) -> tuple[str, ...]:
    return tuple(f"{prefix}_j{j + 1}" for j in range(JOINT_COUNT))


_T = Column("t_us", ColumnKind.INT)

UAV_STATE = StreamSchema(
    "uav_state",
    (
        _T,
        *_f(*_xyz("pos_w_m"), *_xyz("vel_w_mps"), "roll_rad", "pitch_rad", "yaw_rad"),
        *_f(*_xyz("ref_pos_w_m"), "ref_yaw_rad", *_xyz("ref_vel_w_mps")),
    ),
    "UAV state estimate and reference from the flight stack, world frame W (z up).",
)

WRENCH = StreamSchema(
    "wrench",
    (
        _T,
        Column("source", ColumnKind.INT),
        *_f(*_xyz("force_b_n"), *_xyz("torque_b_nm"), *_xyz("com_b_m")),
    ),
    "Wrench the arm exerts on the UAV in body frame B; source 0 = planned, 1 = measured.",
)

JOINT_STATE = StreamSchema(
    "joint_state",
    (
        _T,
        Column("fw_t_us", ColumnKind.INT),
        *_f(
            *_per_joint("angle_meas_rad"),
            *_per_joint("rate_meas_radps"),
            *_per_joint("accel_meas_radps2"),
            *_per_joint("angle_plan_rad"),
            *_per_joint("rate_plan_radps"),
            *_per_joint("accel_plan_radps2"),
            *_per_joint("load_frac"),
        ),
    ),
    "Measured and planned joint angle, rate, acceleration; servo load as a signed fraction "
    "of full load (-1..1). fw_t_us is the raw (unwrapped) firmware clock.",
)

PREVIEW = StreamSchema(
    "preview",
    (
        _T,
        Column("preview_id", ColumnKind.INT),
        Column("start_t_us", ColumnKind.INT),
        Column("step_us", ColumnKind.INT),
        Column("k", ColumnKind.INT),
        *_f(*_xyz("force_b_n"), *_xyz("torque_b_nm")),
    ),
    "WRENCH_PREVIEW, one row per predicted sample: t_us is when the chunk arrived, sample k of "
    "preview preview_id is predicted for host time start_t_us + k * step_us.",
)

CORRECTION = StreamSchema(
    "correction",
    (
        _T,
        Column("method", ColumnKind.TEXT),
        *_f("roll_rad", "pitch_rad", "yaw_rad", *_xyz("offset_w_m"), "mass_kg", "thrust_n"),
        Column("status", ColumnKind.TEXT),
    ),
    "Correction sent to the flight stack: attitude additions, position-reference offset, "
    "the mass parameter and the thrust addition (a payload's weight fed forward at its "
    "pick-up); status says whether it was active, zeroed (stale) or switched off.",
)

EVENTS = StreamSchema(
    "events",
    (_T, Column("kind", ColumnKind.TEXT), Column("text", ColumnKind.TEXT)),
    "Link up/down, reconnects, faults, switch-off reasons, start and stop.",
)

LINK = StreamSchema(
    "link",
    (
        _T,
        Column("state", ColumnKind.TEXT),
        *(
            Column(n, ColumnKind.INT)
            for n in (
                "frames_in",
                "frames_out",
                "rejects",
                "retries",
                "nacks",
                "reconnects",
            )
        ),
        *_f("rtt_p50_us", "rtt_p99_us", "clock_offset_us", "clock_drift_ppm"),
    ),
    "Link health, sampled by the daemon at a low rate (not needed for identification).",
)

AUTOPILOT_CLOCK = StreamSchema(
    "autopilot_clock",
    (
        _T,
        Column("source", ColumnKind.TEXT),
        Column("autopilot_us", ColumnKind.INT),
        *_f("rtt_us", "offset_us"),
    ),
    "Time sync with a MAVLink autopilot (host/flightstack/mavlink.py): source timesync (a "
    "TIMESYNC round trip of rtt_us, the autopilot's boot time autopilot_us at its midpoint) or "
    "system_time (SYSTEM_TIME at arrival, rtt_us NaN); offset_us = autopilot_us - host time. "
    "Aligns an autopilot's own log (ULog, DataFlash: boot time) with this one.",
    optional=True,
)

PAYLOAD = StreamSchema(
    "payload",
    (
        _T,
        *_f("in_use_kg", "configured_kg", "estimate_kg", "estimate_sigma_kg"),
        *(Column(n, ColumnKind.INT) for n in ("estimate_state", "estimate_confident")),
        *(Column(n, ColumnKind.INT) for n in ("changes", "events_applied", "events_pending")),
        *_f("next_event_t_us", "next_event_kg", "hold_sin_theta2"),
    ),
    "PAYLOAD: the payload the firmware's wrench model uses, the one it is configured with (m3_kg "
    "as the PAYLOAD_EVENTs that took effect left it), the online estimate from joint 2's "
    "holding torque with its sigma and PayloadEstimateState, and the next announced change "
    "(its host time, NaN when none is pending).",
    optional=True,
)

STREAMS: Mapping[str, StreamSchema] = {
    s.name: s
    for s in (
        UAV_STATE, WRENCH, JOINT_STATE, PREVIEW, CORRECTION, EVENTS, LINK, AUTOPILOT_CLOCK,
        PAYLOAD,
    )
}  # fmt: skip

# Wrench.source values.
WRENCH_SOURCE_PLANNED = 0
WRENCH_SOURCE_MEASURED = 1
