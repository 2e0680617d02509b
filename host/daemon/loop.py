"""One daemon cycle: link poll -> telemetry snapshot -> correction step -> publish -> log.

:class:`DaemonLoop` owns no clock and no thread: :meth:`DaemonLoop.poll_link` and
:meth:`DaemonLoop.cycle` take the host time, so the real-time runner and the simulator's
lockstep drive the same code. The hard rules live here, not in the correction step
(:mod:`uavarm.host.daemon.safety`): zero attitude additions while telemetry is stale (older
than ``stale_ms``) or the link is down; zero and a latched switch-off when an input (the
firmware's telemetry, the flight stack's setpoint or state) is not finite or the step fails
(raises, answers something that is not a finite, plausible correction); and, last, on every
published number, the one safety clamp (tilt magnitude, yaw, position offset, mass band).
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
from uavarm.host.daemon.safety import (
    FALLBACK_MASS_BAND_KG,
    Limits,
    SwitchOff,
    final_clamp,
    nonfinite_inputs,
    output_problem,
    thrust_limit_n,
    without_nonfinite,
)
from uavarm.host.daemon.telemetry import TelemetryStore
from uavarm.host.flightstack.adapter import FlightStackAdapter
from uavarm.host.flightstack.types import CorrectionOutput, apply_correction
from uavarm.host.link.commands import CommandResult
from uavarm.host.link.session import Link, LinkEvent, PollResult, SchemaMismatchError
from uavarm.host.log.writer import FlightLogWriter
from uavarm.protocol.messages import (
    JointState,
    Payload,
    PayloadEvent,
    Stop,
    StopKind,
    Torque,
    Wrench,
    WrenchPreview,
)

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
    nonfinite_inputs: int = 0  # cycles with a NaN or an infinity in an input
    switched_off_cycles: int = 0  # cycles the shell's latched switch-off held at zero
    mass_refused: int = 0  # cycles whose mass parameter was outside the band (sent as NaN)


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
    mass_band_kg
        The plausible mass parameter (kg); None: from the configured masses, else
        :data:`~uavarm.host.daemon.safety.FALLBACK_MASS_BAND_KG`.
    """

    def __init__(
        self,
        link: Link,
        flight_stack: FlightStackAdapter,
        step: CorrectionStep,
        log: FlightLogWriter | None,
        config: DaemonConfig,
        on_event: EventSink | None = None,
        mass_band_kg: tuple[float, float] | None = None,
    ) -> None:
        self.link = link
        self.flight_stack = flight_stack
        self.step = step
        self.log = log
        self.config = config
        self.store = TelemetryStore(stale_us=round(config.stale_ms * 1000.0))
        self._on_event = on_event
        band = mass_band_kg or config.mass_band_kg() or FALLBACK_MASS_BAND_KG
        self.limits = Limits(
            max_tilt_rad=math.radians(config.max_tilt_deg),
            max_yaw_rad=math.radians(config.max_yaw_deg),
            max_offset_m=config.max_offset_m,
            mass_band_kg=band,
            max_thrust_n=thrust_limit_n(band),
        )
        self._switch_off = SwitchOff(round(config.recover_s * 1e6))
        self._input_failing = False
        self._mass_failing = False
        self._link_log_period_us = round(1e6 / config.link_log_hz) if config.link_log_hz else 0
        self._next_link_log_us = 0
        self._last_state_rx_us: int | None = None
        self._was_stale: bool | None = None
        self._last_status: Correction | None = None
        self._off_logged = False  # a switch_off event waits for its switch_on
        self._step_failing = False
        self._last_mass_kg = math.nan
        self._last_thrust_n = 0.0
        self._last_method = "none"
        self.new_wrench_rx_us: int | None = None  # arrival of a wrench not yet cycled on
        self.command_results: list[CommandResult] = []
        self._compute_us: deque[float] = deque(maxlen=2000)
        self._latency_us: deque[float] = deque(maxlen=2000)
        self._n = dict.fromkeys(
            ("cycles", "stale", "step_errors", "clamped", "nonfinite", "off", "mass"), 0
        )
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
            elif isinstance(msg, Payload) and self.store.payload is not None:
                self._append("payload", records.payload_row(self.store.payload))
        self.command_results.extend(result.commands)
        return result

    # ------------------------------------------------------------------ the cycle
    def cycle(self, now_us: int) -> CycleResult:
        """Run one cycle at host time ``now_us`` and publish its correction."""
        t_start = time.perf_counter_ns()
        flight = self.flight_stack.poll(now_us)
        for text in self.flight_stack.stats.take_notices():
            self.event(now_us, "flight_stack", text)
        take_clock = getattr(self.flight_stack, "take_clock_samples", None)
        if callable(take_clock):  # a MAVLink autopilot's time sync, for aligning its own log
            for c in take_clock():
                self._append(
                    "autopilot_clock", [c.t_us, c.source, c.autopilot_us, c.rtt_us, c.offset_us]
                )
        if flight.state is not None and flight.state_rx_us != self._last_state_rx_us:
            self._last_state_rx_us = flight.state_rx_us
            row = records.uav_state_row(flight.state_rx_us or now_us, flight.state)
            self._append("uav_state", row)
        snap = self.store.snapshot(now_us, self.link.is_up, flight)
        cmd = self._limit(now_us, self._correct(snap))
        self._send_step_commands(now_us)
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

    def _send_step_commands(self, now_us: int) -> None:
        """Send what the step asks the firmware for: PAYLOAD_EVENTs only (a step is a plug-in).

        A step may have ``take_commands()`` (feedforward's payload from the hover thrust); each
        command is sent once, and logged as a ``payload`` event.
        """
        take = getattr(self.step, "take_commands", None)
        if not callable(take):
            return
        try:
            wanted = list(take())
        except Exception as exc:  # a failing step must not stop the daemon
            self.event(now_us, "fault", f"step's commands raised {type(exc).__name__}: {exc}")
            return
        for msg in wanted:
            if not isinstance(msg, PayloadEvent) or not self.link.is_up:
                continue
            seq = self.link.send_command(msg, now_us)
            self.event(
                now_us, "payload",
                f"{msg.kind.name} {msg.mass_kg:.3f} kg ({msg.timing.name} {msg.t_us}), seq {seq}",
            )  # fmt: skip

    def _correct(self, snap: Snapshot) -> Correction:
        """Call the step and apply the rules: switch-off, staleness (the clamp comes after)."""
        now = snap.now_us
        bad = self.store.take_nonfinite() + nonfinite_inputs(snap)
        input_problem = ""
        if bad:
            self._n["nonfinite"] += 1
            input_problem = "non-finite input: " + ", ".join(dict.fromkeys(bad))
            snap = without_nonfinite(snap)  # the step sees no NaN, and a gap: it ramps to zero
            if not self._input_failing:
                self.event(now, "fault", f"{input_problem}: zero correction, switched off")
        elif self._input_failing:
            self.event(now, "fault", "inputs finite again")
        self._input_failing = bool(bad)
        try:
            cmd = self.step(snap)
            step_problem = output_problem(cmd, self.limits)
        except Exception as exc:  # a failing step must not stop the daemon
            cmd, step_problem = Correction(), f"step raised {type(exc).__name__}: {exc}"
        if step_problem:
            self._n["step_errors"] += 1
            if not self._step_failing:
                self.event(now, "fault", step_problem)
        elif self._step_failing:
            self.event(now, "fault", "step works again")
        self._step_failing = bool(step_problem)
        problem = input_problem or ("step_error" if step_problem else "")
        reason = self._switch_off.update(now, problem)
        if reason is not None:
            self._n["off"] += 1
            return Correction(
                mass_kg=self._last_mass_kg,
                thrust_n=self._last_thrust_n,
                method=self._last_method,
                status=CorrectionStatus.OFF,
                reason=reason,
            )
        self._last_method = cmd.method
        if snap.stale:
            self._n["stale"] += 1
            # Zero attitude and offset; the mass parameter and the thrust addition (a
            # payload's weight) stay: they are not transients.
            return Correction(
                mass_kg=cmd.mass_kg, thrust_n=cmd.thrust_n, method=cmd.method,
                status=CorrectionStatus.STALE,
            )  # fmt: skip
        return cmd

    def _limit(self, now_us: int, cmd: Correction) -> Correction:
        """Apply the final clamp: every published number within the limits (safety.py)."""
        result = final_clamp(cmd, self.limits)
        if result.clamped:
            self._n["clamped"] += 1
        if result.mass_refused:
            self._n["mass"] += 1
            if not self._mass_failing:
                lo, hi = self.limits.mass_band_kg
                self.event(
                    now_us,
                    "fault",
                    f"mass parameter {cmd.mass_kg:g} kg outside the plausible "
                    f"{lo:.2f} .. {hi:.2f} kg: not published (NaN)",
                )
            self._mass_failing = True
        elif not math.isnan(cmd.mass_kg):
            if self._mass_failing:
                self.event(now_us, "fault", "mass parameter plausible again")
            self._mass_failing = False
            self._last_mass_kg = cmd.mass_kg  # kept through a switch-off
        if cmd.status is not CorrectionStatus.OFF:
            self._last_thrust_n = result.correction.thrust_n  # kept through one too
        return result.correction

    def _output(self, now_us: int, snap: Snapshot, cmd: Correction) -> CorrectionOutput:
        out = CorrectionOutput(
            now_us,
            cmd.roll_rad,
            cmd.pitch_rad,
            cmd.yaw_rad,
            cmd.offset_w_m,
            cmd.mass_kg,
            correction_flags(cmd, snap.link_up),
            thrust_n=cmd.thrust_n,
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
                self._off_logged = True
            elif self._off_logged and cmd.status is not CorrectionStatus.STALE:
                self.event(now_us, "switch_on", f"{cmd.method}: {cmd.status_text}")
                self._off_logged = False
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
            n["cycles"], n["stale"], n["step_errors"], n["clamped"], c50, c99, l50, l99,
            n["nonfinite"], n["off"], n["mass"],
        )
