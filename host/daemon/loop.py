"""One daemon cycle: link poll -> telemetry snapshot -> correction step -> publish -> log.

:class:`DaemonLoop` owns no clock and no thread: :meth:`DaemonLoop.poll_link` and
:meth:`DaemonLoop.cycle` take the host time, so the real-time runner and the simulator's
lockstep drive the same code. The hard rules live here, not in the correction step: zero
attitude additions while telemetry is stale (older than ``stale_ms``) or the link is down, a
hard clamp, and zero when the step fails.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from uavarm.host.cycle import (
    Correction,
    CorrectionStatus,
    CorrectionStep,
    Snapshot,
    correction_flags,
)
from uavarm.host.daemon import records
from uavarm.host.daemon.config import DaemonConfig, StopPolicy
from uavarm.host.daemon.telemetry import TelemetryStore
from uavarm.host.flightstack.adapter import FlightStackAdapter
from uavarm.host.flightstack.types import CorrectionOutput, apply_correction
from uavarm.host.link.commands import CommandResult
from uavarm.host.link.session import Link, LinkEvent, PollResult, SchemaMismatchError
from uavarm.host.log.writer import FlightLogWriter
from uavarm.protocol.messages import JointState, Stop, StopKind, Torque, Wrench, WrenchPreview

EventSink = Callable[[LinkEvent], None]


@dataclass(frozen=True)
class CycleResult:
    """What one cycle did."""

    snapshot: Snapshot
    correction: Correction  # after the shell's rules (zeroed when stale)
    output: CorrectionOutput  # as published
    compute_us: float  # snapshot to publish, wall time


@dataclass(frozen=True)
class LoopStats:
    """Cycle counters and timing percentiles (µs) over the recent window."""

    cycles: int
    stale_cycles: int
    step_errors: int
    clamped: int
    compute_p50_us: float | None
    compute_p99_us: float | None
    latency_p50_us: float | None  # WRENCH read from the port to correction published
    latency_p99_us: float | None


def _percentiles(values: deque[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    p50, p99 = np.percentile(np.fromiter(values, dtype=np.float64), (50.0, 99.0))
    return float(p50), float(p99)


class DaemonLoop:
    """The daemon's cycle over a link, a flight-stack adapter, a step and a flight log.

    Parameters
    ----------
    link
        The firmware link (polled by :meth:`poll_link`).
    flight_stack
        Where desired attitude and UAV state come from and the correction goes.
    step
        The correction step.
    log
        The flight log (None: no log, e.g. for ``uavarm monitor``).
    config
        Rates, staleness bound, limits.
    on_event
        Also called with every event (the command line prints them).
    """

    def __init__(
        self,
        link: Link,
        flight_stack: FlightStackAdapter,
        step: CorrectionStep,
        log: FlightLogWriter | None,
        config: DaemonConfig,
        on_event: EventSink | None = None,
    ) -> None:
        self.link = link
        self.flight_stack = flight_stack
        self.step = step
        self.log = log
        self.config = config
        self.store = TelemetryStore(stale_us=round(config.stale_ms * 1000.0))
        self._on_event = on_event
        self._max_tilt_rad = math.radians(config.max_tilt_deg)
        self._max_yaw_rad = math.radians(config.max_yaw_deg)
        self._link_log_period_us = round(1e6 / config.link_log_hz) if config.link_log_hz else 0
        self._next_link_log_us = 0
        self._last_state_rx_us: int | None = None
        self._was_stale: bool | None = None
        self._last_status: Correction | None = None
        self._step_failing = False
        self._last_mass_kg = math.nan
        self._last_method = "none"
        self.new_wrench_rx_us: int | None = None  # arrival of a wrench not yet cycled on
        self.command_results: list[CommandResult] = []
        self._compute_us: deque[float] = deque(maxlen=2000)
        self._latency_us: deque[float] = deque(maxlen=2000)
        self._n = {"cycles": 0, "stale": 0, "step_errors": 0, "clamped": 0}
        self.last_cycle: CycleResult | None = None
        self.closed = False  # set by whoever closes the log, flight stack and link

    # ------------------------------------------------------------------ events and log
    def event(self, t_us: int, kind: str, text: str) -> None:
        """Record a daemon event in the log and pass it on."""
        ev = LinkEvent(t_us, kind, text)
        if self.log is not None:
            self.log.event(t_us, kind, text)
        if self._on_event is not None:
            self._on_event(ev)

    def _append(self, stream: str, row: records.Row) -> None:
        if self.log is not None:
            self.log.append(stream, row)

    # ------------------------------------------------------------------ link side
    def poll_link(self, now_us: int) -> PollResult:
        """Read the link: telemetry into the store and the log, events into the log.

        Raises
        ------
        uavarm.host.link.session.SchemaMismatchError
            When the firmware was built from another schema (the daemon must stop).
        """
        try:
            result = self.link.poll(now_us)
        except SchemaMismatchError as exc:
            self.event(now_us, "refused", str(exc))
            raise
        for ev in result.events:
            if ev.kind == "reboot":
                self.store.reset()  # samples from before the reset are not current
            self.event(ev.t_us, ev.kind, ev.text)
        for r in result.received:
            self.store.add(r)
            msg = r.message
            if isinstance(msg, Wrench):
                planned, measured = records.wrench_rows(r, msg)
                self._append("wrench", planned)
                self._append("wrench", measured)
                self.new_wrench_rx_us = r.rx_us
            elif isinstance(msg, JointState):
                self._append("joint_state", records.joint_row(r, msg))
            elif isinstance(msg, WrenchPreview):
                for row in records.preview_rows(r, msg):
                    self._append("preview", row)
        self.command_results.extend(result.commands)
        return result

    # ------------------------------------------------------------------ the cycle
    def cycle(self, now_us: int) -> CycleResult:
        """Run one cycle at host time ``now_us`` and publish its correction."""
        t_start = time.perf_counter_ns()
        flight = self.flight_stack.poll(now_us)
        if flight.state is not None and flight.state_rx_us != self._last_state_rx_us:
            self._last_state_rx_us = flight.state_rx_us
            row = records.uav_state_row(flight.state_rx_us or now_us, flight.state)
            self._append("uav_state", row)
        snap = self.store.snapshot(now_us, self.link.is_up, flight)
        cmd = self._correct(snap)
        out = self._output(now_us, snap, cmd)
        self.flight_stack.publish(out)
        t_end = time.perf_counter_ns()
        compute_us = (t_end - t_start) / 1000.0
        self._compute_us.append(compute_us)
        if self.new_wrench_rx_us is not None:
            # The wrench arrived at new_wrench_rx_us on the caller's clock; now_us is the same
            # clock at the cycle's start, and the publish happened compute_us later.
            self._latency_us.append(now_us - self.new_wrench_rx_us + compute_us)
            self.new_wrench_rx_us = None
        self._n["cycles"] += 1
        self._log_cycle(now_us, snap, cmd, out)
        result = CycleResult(snap, cmd, out, compute_us)
        self.last_cycle = result
        return result

    def _correct(self, snap: Snapshot) -> Correction:
        try:
            cmd = self.step(snap)
            ok = isinstance(cmd, Correction) and cmd.finite()
            problem = "" if ok else f"step returned an unusable correction: {cmd!r}"
        except Exception as exc:  # a failing step must not stop the daemon
            cmd, problem = Correction(), f"step raised {type(exc).__name__}: {exc}"
        if problem:
            self._n["step_errors"] += 1
            if not self._step_failing:
                self.event(snap.now_us, "fault", problem)
            self._step_failing = True
            return Correction(
                mass_kg=self._last_mass_kg,
                method=self._last_method,
                status=CorrectionStatus.OFF,
                reason="step_error",
            )
        if self._step_failing:
            self.event(snap.now_us, "fault", "step works again")
        self._step_failing = False
        if not math.isnan(cmd.mass_kg):
            self._last_mass_kg = cmd.mass_kg
        self._last_method = cmd.method
        if snap.stale:
            self._n["stale"] += 1
            # Zero attitude and offset; the mass parameter stays (it is not a transient).
            return Correction(
                mass_kg=cmd.mass_kg, method=cmd.method, status=CorrectionStatus.STALE
            )
        return self._clamp(cmd)

    def _clamp(self, cmd: Correction) -> Correction:
        def clip(v: float, limit: float) -> float:
            return max(-limit, min(limit, v))

        r = clip(cmd.roll_rad, self._max_tilt_rad)
        p = clip(cmd.pitch_rad, self._max_tilt_rad)
        y = clip(cmd.yaw_rad, self._max_yaw_rad)
        if (r, p, y) == (cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad):
            return cmd
        self._n["clamped"] += 1
        return replace(cmd, roll_rad=r, pitch_rad=p, yaw_rad=y)

    def _output(self, now_us: int, snap: Snapshot, cmd: Correction) -> CorrectionOutput:
        out = CorrectionOutput(
            now_us,
            cmd.roll_rad,
            cmd.pitch_rad,
            cmd.yaw_rad,
            cmd.offset_w_m,
            cmd.mass_kg,
            correction_flags(cmd, snap.link_up),
        )
        sp = snap.setpoint
        return replace(out, corrected=apply_correction(sp, out)) if sp is not None else out

    def _log_cycle(
        self, now_us: int, snap: Snapshot, cmd: Correction, out: CorrectionOutput
    ) -> None:
        if snap.stale != self._was_stale:
            if snap.stale:
                if not snap.link_up:
                    why = "link down"
                elif snap.age_us is None:
                    why = "no wrench yet"
                else:
                    why = f"wrench {snap.age_us / 1000:.0f} ms old"
                self.event(now_us, "stale", f"telemetry stale ({why}): zero correction")
            elif self._was_stale is not None:
                self.event(now_us, "stale", "telemetry fresh: correction resumes")
            self._was_stale = snap.stale
        last = self._last_status
        if last is None or (cmd.status, cmd.reason) != (last.status, last.reason):
            if cmd.status.switched_off:
                why = cmd.reason or cmd.status.value
                self.event(now_us, "switch_off", f"{cmd.method}: {why}")
            elif (
                last is not None
                and last.status.switched_off
                and cmd.status is not CorrectionStatus.STALE
            ):
                self.event(now_us, "switch_on", f"{cmd.method}: {cmd.status_text}")
            self._last_status = cmd
        self._append("correction", records.correction_row(out, cmd.method, cmd.status_text))
        if self._link_log_period_us and now_us >= self._next_link_log_us:
            self._next_link_log_us = now_us + self._link_log_period_us
            self._append("link", records.link_row(now_us, self.link.stats(now_us)))
        if self.log is not None:
            self.log.maybe_flush()

    # ------------------------------------------------------------------ stopping
    def send_stop_policy(self, now_us: int) -> int | None:
        """Send the configured stop command; its sequence, or None (policy none, link down)."""
        policy = self.config.on_stop
        if policy is StopPolicy.NONE or not self.link.is_up:
            return None
        msg = Stop(StopKind.DECELERATE) if policy is StopPolicy.HOLD else Torque(0)
        return self.link.send_command(msg, now_us)

    def stats(self) -> LoopStats:
        """Return cycle counters and timing."""
        c50, c99 = _percentiles(self._compute_us)
        l50, l99 = _percentiles(self._latency_us)
        n = self._n
        return LoopStats(
            n["cycles"], n["stale"], n["step_errors"], n["clamped"], c50, c99, l50, l99
        )
