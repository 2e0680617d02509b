"""The offset between the daemon's host clock and an autopilot's boot clock (pure).

The daemon's MAVLink adapter logs every time-sync sample with the autopilot in the flight
log's ``autopilot_clock`` stream: TIMESYNC round trips (host send time, the autopilot's time,
host receive time; the autopilot's time taken to be at the midpoint) and SYSTEM_TIME arrivals
(ms resolution, one-way delay unknown). A ULog's ``timestamp`` and DataFlash's ``TimeUS`` run
on the same boot clock as PX4's and ArduPilot's TIMESYNC answers, so
``host_us = autopilot_us - offset_us``.

:func:`clock_offset` uses the TIMESYNC samples whose round trip is within 1 ms of the
shortest (the least delayed: delays are only ever positive) and takes their median offset;
the spread of those is reported. Without TIMESYNC it falls back to SYSTEM_TIME (the median
of ``time_boot_ms - arrival``, late by the one-way delay, +-1 ms of resolution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavarm.host.log.reader import FlightLog

RTT_MARGIN_US = 1000.0


class ClockSyncError(ValueError):
    """The flight log holds no time sync with an autopilot."""


@dataclass(frozen=True)
class ClockOffset:
    """``host_us = autopilot_us - offset_us``; how it was found and how well it agrees."""

    offset_us: float
    source: str  # "timesync" or "system_time"
    samples: int
    spread_us: float  # (max - min) of the offsets used
    rtt_us: float  # the shortest round trip (NaN for system_time)


def clock_offset(log: FlightLog) -> ClockOffset:
    """Estimate the autopilot's clock offset from a flight log's ``autopilot_clock`` stream.

    Raises
    ------
    ClockSyncError
        When the log has no sample (not flown with ``--flight-stack mavlink://``).
    """
    s = log["autopilot_clock"]
    if len(s) == 0:
        raise ClockSyncError(
            f"{log.path}: no time sync with an autopilot (autopilot_clock.csv is missing or "
            "empty): fly with --flight-stack mavlink://... so the daemon logs it"
        )
    source = s["source"]
    offsets = s["offset_us"].astype(np.float64)
    rtt = s["rtt_us"].astype(np.float64)
    ts = (source == "timesync") & np.isfinite(rtt) & np.isfinite(offsets)
    if ts.any():
        best = float(rtt[ts].min())
        use = ts & (rtt <= best + RTT_MARGIN_US)
        o = offsets[use]
        return ClockOffset(float(np.median(o)), "timesync", int(use.sum()),
                           float(o.max() - o.min()), best)  # fmt: skip
    st = (source == "system_time") & np.isfinite(offsets)
    if not st.any():
        raise ClockSyncError(f"{log.path}: autopilot_clock.csv holds no usable sample")
    o = offsets[st]
    return ClockOffset(float(np.median(o)), "system_time", int(st.sum()),
                       float(o.max() - o.min()), float("nan"))  # fmt: skip
