"""Identification's UAV side from an autopilot's own log (PX4 ULog, ArduPilot DataFlash).

The daemon's flight log has the arm (``wrench.csv``, host time) and, from a MAVLink flight,
its time sync with the autopilot (``autopilot_clock.csv``). :func:`with_autopilot_state`
replaces the log's ``uav_state`` (what the MAVLink stream carried) by the autopilot log's
own state estimate, mapped to host time with the offset of
:func:`uavarm.host.log.align.clock_offset`; where the autopilot log has no position
reference, the daemon's (POSITION_TARGET_LOCAL_NED as it arrived) is interpolated in.
:func:`uav_side` says what identification can take from an autopilot log alone: samples and
rates, the stretches without gaps, whether it flew.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.host.ident.errors import LogDataError
from uavarm.host.log.align import ClockOffset, ClockSyncError, clock_offset
from uavarm.host.log.autopilot import (
    AutopilotLog,
    AutopilotLogError,
    read_autopilot_log,
    uav_state_rows,
)
from uavarm.host.log.reader import FlightLog, StreamData
from uavarm.host.log.schema import UAV_STATE

_REF = ("ref_pos_w_m_x", "ref_pos_w_m_y", "ref_pos_w_m_z", "ref_yaw_rad",
        "ref_vel_w_mps_x", "ref_vel_w_mps_y", "ref_vel_w_mps_z")  # fmt: skip


def load_autopilot_log(path: str | Path) -> AutopilotLog:
    """Read an autopilot log, its problems as :class:`LogDataError`."""
    try:
        return read_autopilot_log(path)
    except AutopilotLogError as exc:
        raise LogDataError(str(exc)) from None


def with_autopilot_state(log: FlightLog, uav_log: AutopilotLog) -> tuple[FlightLog, str]:
    """Return the flight log with its ``uav_state`` from the autopilot log, and a note.

    Raises
    ------
    LogDataError
        Without time sync in the flight log, or no overlap of the two in time.
    """
    try:
        off: ClockOffset = clock_offset(log)
    except ClockSyncError as exc:
        raise LogDataError(str(exc)) from None
    cols = uav_state_rows(uav_log, off.offset_us)
    t = cols["t_us"].astype(np.float64)
    daemon = log["uav_state"]
    if not uav_log.reference.n and len(daemon):
        td = daemon["t_us"].astype(np.float64)
        for name in _REF:
            cols[name] = np.interp(t, td, daemon[name].astype(np.float64), left=math.nan,
                                   right=math.nan)  # fmt: skip
    wrench = log["wrench"]
    if len(wrench):
        tw = wrench["t_us"]
        keep = (t >= float(tw.min())) & (t <= float(tw.max()))
        if not keep.any():
            raise LogDataError(
                f"{uav_log.path} and {log.path} do not overlap in time (offset "
                f"{off.offset_us / 1e6:.3f} s from {off.source}): the same flight?"
            )
        cols = {k: v[keep] for k, v in cols.items()}
    stream = StreamData(UAV_STATE.name, UAV_STATE.column_names, cols)
    note = (
        f"UAV state from {Path(uav_log.path).name} ({uav_log.format}), autopilot clock offset "
        f"{off.offset_us / 1e6:.6f} s from {off.samples} {off.source} sample(s) (spread "
        f"{off.spread_us / 1e3:.2f} ms)"
        + ("" if uav_log.reference.n else "; position reference from the daemon's log")
    )
    return replace(log, streams={**log.streams, UAV_STATE.name: stream}), note


@dataclass(frozen=True)
class UavSide:
    """What an autopilot log offers identification on its own."""

    path: str
    format: str
    autopilot: str
    duration_s: float
    rates_hz: dict[str, float]
    samples: dict[str, int]
    reference: bool
    armed_fraction: float | None
    stretches: int  # gap-free stretches of position long enough for identification
    longest_s: float
    verdict: str

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dict(self.__dict__)


def _rate(t_us: np.ndarray) -> float:
    if t_us.shape[0] < 2:
        return 0.0
    return float((t_us.shape[0] - 1) / ((t_us[-1] - t_us[0]) * 1e-6))


def uav_side(uav_log: AutopilotLog, max_gap_s: float = 0.1, min_s: float = 5.0) -> UavSide:
    """Summarize an autopilot log as identification's UAV side (pure)."""
    series = {"position": uav_log.position, "attitude": uav_log.attitude,
              "setpoint": uav_log.setpoint, "reference": uav_log.reference}  # fmt: skip
    t = uav_log.position.t_us.astype(np.float64) * 1e-6
    stretches, longest = 0, 0.0
    if t.shape[0] > 1:
        breaks = np.flatnonzero(np.diff(t) > max_gap_s)
        starts = np.concatenate(([0], breaks + 1))
        ends = np.concatenate((breaks, [t.shape[0] - 1]))
        spans = t[ends] - t[starts]
        stretches = int((spans >= min_s).sum())
        longest = float(spans.max())
    armed = float(uav_log.armed.values.mean()) if uav_log.armed.n else None
    rate = _rate(uav_log.position.t_us)
    if stretches == 0:
        verdict = (
            f"no stretch of {min_s:g} s with position samples at most {max_gap_s:g} s apart "
            f"(position at {rate:.1f} Hz; log vehicle_local_position faster, e.g. PX4's "
            "SDLOG_PROFILE high-rate bit, or ArduPilot's default XKF1 rate)"
        )
    elif armed is not None and armed == 0.0:
        verdict = "usable stretches, but the vehicle never armed: no flight to identify"
    else:
        verdict = f"{stretches} usable stretch(es); pair it with the daemon's arm log"
    return UavSide(
        uav_log.path, uav_log.format, uav_log.autopilot,
        (uav_log.end_us - uav_log.start_us) * 1e-6,
        {k: _rate(s.t_us) for k, s in series.items()}, {k: s.n for k, s in series.items()},
        uav_log.reference.n > 0, armed, stretches, longest, verdict,
    )  # fmt: skip
