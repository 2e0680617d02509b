"""Flight-log rows from telemetry, flight-stack input, corrections and link stats (pure).

Column order follows :mod:`uavarm.host.log.schema`. Telemetry rows carry the firmware sample
time mapped to the host clock (arrival time until the clock fit exists).
"""

from __future__ import annotations

from uavarm.host.cycle import PayloadInfo, UavStateEstimate
from uavarm.host.flightstack.types import CorrectionOutput
from uavarm.host.link.session import Received
from uavarm.host.link.stats import LinkStats
from uavarm.host.log.schema import WRENCH_SOURCE_MEASURED, WRENCH_SOURCE_PLANNED
from uavarm.protocol.messages import JointState, Wrench, WrenchPreview

Row = list[object]


def sample_t_us(r: Received) -> int:
    """Host time of a received sample: its mapped firmware time, else its arrival."""
    return round(r.host_t_us) if r.host_t_us is not None else r.rx_us


def joint_row(r: Received, m: JointState) -> Row:
    """One ``joint_state`` row."""
    return [
        sample_t_us(r),
        r.fw_t_us if r.fw_t_us is not None else m.t_us,
        *m.measured_angle_rad,
        *m.measured_rate_rad_s,
        *m.measured_accel_rad_s2,
        *m.planned_angle_rad,
        *m.planned_rate_rad_s,
        *m.planned_accel_rad_s2,
        *m.servo_load,
    ]


def wrench_rows(r: Received, m: Wrench) -> tuple[Row, Row]:
    """Make the planned and the measured ``wrench`` rows (centre of mass: UAV + arm, r_c)."""
    t = sample_t_us(r)
    planned: Row = [
        t,
        WRENCH_SOURCE_PLANNED,
        *m.planned.force_b_n,
        *m.planned.torque_b_nm,
        *m.planned.combined_com_b_m,
    ]
    measured: Row = [
        t,
        WRENCH_SOURCE_MEASURED,
        *m.measured.force_b_n,
        *m.measured.torque_b_nm,
        *m.measured.combined_com_b_m,
    ]
    return planned, measured


def payload_row(p: PayloadInfo) -> Row:
    """One ``payload`` row (a PAYLOAD frame, its times on the host clock)."""
    nxt = float(p.next_event_us) if p.next_event_us is not None else float("nan")
    return [
        p.t_us, p.in_use_kg, p.configured_kg, p.estimate_kg, p.estimate_sigma_kg,
        p.estimate_state, int(p.estimate_confident), p.changes, p.events_applied,
        p.events_pending, nxt, p.next_event_kg, p.hold_sin_theta2,
    ]  # fmt: skip


def preview_rows(r: Received, m: WrenchPreview) -> list[Row]:
    """One ``preview`` row per valid sample of a chunk."""
    start_t_us = sample_t_us(r)
    rows: list[Row] = []
    for i in range(min(m.count, len(m.force_b_n) // 3)):
        rows.append(
            [
                r.rx_us,
                m.preview_id,
                start_t_us,
                m.dt_us,
                m.start_index + i,
                *m.force_b_n[3 * i : 3 * i + 3],
                *m.torque_b_nm[3 * i : 3 * i + 3],
            ]
        )
    return rows


def uav_state_row(rx_us: int, s: UavStateEstimate) -> Row:
    """One ``uav_state`` row, stamped with its arrival on the host clock."""
    return [
        rx_us,
        *s.pos_w_m,
        *s.vel_w_mps,
        s.roll_rad,
        s.pitch_rad,
        s.yaw_rad,
        *s.ref_pos_w_m,
        s.ref_yaw_rad,
        *s.ref_vel_w_mps,
    ]


def correction_row(out: CorrectionOutput, method: str, status: str) -> Row:
    """One ``correction`` row: what was published this cycle."""
    return [
        out.t_us,
        method,
        out.roll_rad,
        out.pitch_rad,
        out.yaw_rad,
        *out.offset_w_m,
        out.mass_kg,
        out.thrust_n,
        status,
    ]


def link_row(t_us: int, s: LinkStats) -> Row:
    """One ``link`` row."""
    nan = float("nan")
    return [
        t_us,
        s.state,
        s.frames_in,
        s.frames_out,
        s.rejected,
        s.retries,
        s.nacks,
        s.reconnects,
        s.rtt.p50_us if s.rtt else nan,
        s.rtt.p99_us if s.rtt else nan,
        s.clock_offset_us if s.clock_offset_us is not None else nan,
        s.clock_drift_ppm if s.clock_drift_ppm is not None else nan,
    ]
