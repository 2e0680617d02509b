"""Running a loopback over a link: handshake, baseline, set-up, the mix, tear-down, counters.

The shell around the pure core. :func:`run_loopback` opens the port through a
:class:`~uavarm.host.loopback.corrupt.CorruptingTransport`, brings the
:class:`~uavarm.host.link.session.Link` up, reads the firmware's parameters and a STATUS with
the line still clean (the baseline and the set-up), then turns the damage on only for the
mix, sent through the link's command tracker (retries after a timeout with the same
sequence), a few commands in flight at a time. The tear-down and the final counters go over
a clean line again: they are the bookkeeping, and at 20 % damage no STATUS would ever arrive
whole. Whatever happens after the handshake, the run ends in a report: a phase that cannot
go on (the link stays down through the damage, an answer never comes) stops the run with
``aborted`` saying why, and the counters are read as they stand.

In flight at once: at most ``window`` commands, no two that conflict (see :mod:`.mix`), and
none more than ``DEDUPE_SPAN`` commands after the oldest unanswered one, because the firmware
remembers the last 16 outcomes only: a retry older than that would be executed again.
Afterwards it restores the parameters and torque it changed and reads the firmware's
counters once more.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from uavarm.host.link.commands import CommandResult, Outcome
from uavarm.host.link.session import Link, LinkConfig, SchemaMismatchError
from uavarm.host.link.stats import LinkStats
from uavarm.host.link.transport import PortBusyError, TransportOpener
from uavarm.host.loopback.corrupt import Switch, corrupting_opener
from uavarm.host.loopback.garbage import GarbageInjector, InjectorStats
from uavarm.host.loopback.ledger import CommandSummary, Ledger
from uavarm.host.loopback.mix import (
    MODE,
    SEVERE_FAULTS,
    CommandMix,
    CommandSpec,
    Expect,
    FirmwareModel,
    Planned,
    f32,
    param_resource,
)
from uavarm.protocol.messages import (
    PARAM_ID_ALL,
    PARAMS,
    PARAMS_BY_NAME,
    ClearFaults,
    FaultBit,
    GetParam,
    JointState,
    Mode,
    ParamValue,
    SetParam,
    Status,
    Stop,
    StopKind,
    Torque,
)

# Commands in flight may reach at most this far past the oldest unanswered one (the
# firmware's SeqDeduper keeps 16 outcomes; the margin covers commands of earlier phases).
DEDUPE_SPAN = 12
MAX_NOTES = 40
SETTLE_TIMEOUT_S = 1.0  # a STATUS (50 Hz) shows a torque change within a few periods
U32 = 1 << 32
FIRMWARE_COUNTERS = (
    "rx_frames_ok", "rx_oversize", "rx_too_short", "rx_bad_crc", "rx_wrong_version",
    "rx_unknown_id", "rx_bad_length", "rx_cobs_error", "rx_resyncs", "rx_duplicates",
    "tx_frames", "tx_dropped", "nacks_sent",
)  # fmt: skip
LINK_COUNTERS = (
    "handshakes", "reconnects", "link_downs", "reboots", "heartbeats", "time_sync_samples",
    "frames_out", "bytes_out", "frames_in", "bytes_in", "ignored_frames", "tx_dropped_bytes",
)  # fmt: skip


def monotonic_us() -> int:
    """Host monotonic clock in µs."""
    return time.monotonic_ns() // 1000


class LoopbackError(Exception):
    """The loopback could not run (no handshake, schema refused, no STATUS)."""


@dataclass(frozen=True)
class LoopbackOptions:
    """How to run."""

    count: int = 1000
    garbage_rate: float = 0.0  # fraction of wire bytes damaged
    seed: int = 0
    window: int = 8  # commands in flight at most
    corrupt_rx: bool = True  # damage firmware -> host too (host -> firmware always)
    command_timeout_ms: float = 20.0
    command_retries: int = 8
    connect_timeout_s: float = 10.0
    boot_timeout_s: float = 10.0  # waiting for BOOT to end (servos pinged) before the run
    run_timeout_s: float = 600.0
    status_hz: int = 50  # STATUS rate during the run (torque changes wait for a STATUS)
    # Slack for a loaded machine (tests): the firmware's heartbeat_timeout_ms during the run
    # (None: leave it), and the host link's heartbeat-reply and silence timeouts and its
    # clock-jump (reboot) threshold (None: the link's defaults).
    heartbeat_timeout_ms: int | None = None
    link_slack_ms: float | None = None

    def __post_init__(self) -> None:
        if self.count < 0:
            raise ValueError("count must be >= 0")
        if not 1 <= self.window <= DEDUPE_SPAN:
            raise ValueError(f"window must be within 1..{DEDUPE_SPAN}")
        if not 0.0 <= self.garbage_rate < 0.5:
            raise ValueError("garbage rate must be within [0, 0.5)")
        if self.command_timeout_ms <= 0 or self.command_retries < 0:
            raise ValueError("command timeout must be > 0 and retries >= 0")


@dataclass(frozen=True)
class LoopbackReport:
    """What a loopback run measured."""

    port: str
    seed: int
    count: int
    garbage_rate: float
    directions: str
    commands: CommandSummary
    retries: int  # copies the link resent (after a timeout, or at once: fast_resends)
    fast_resends: int  # copies resent at once: a later frame's answer came first
    late_answers: int  # answers for commands already answered (to a retry)
    crc_errors: int  # firmware rx_bad_crc + host decoder bad_crc
    resyncs: int  # firmware rx_resyncs + host decoder resyncs
    firmware: dict[str, int]  # STATUS counters over the run (final - baseline)
    host_decoder: dict[str, int]  # the host decoder's counters over the run
    injected_tx: InjectorStats | None
    injected_rx: InjectorStats | None
    link: dict[str, Any]
    wall_s: float  # connect to the last counters
    mix_s: float  # first to last answer of the mix
    firmware_state: dict[str, dict[str, Any]] = field(default_factory=dict)  # baseline, final
    notes: tuple[str, ...] = ()
    aborted: str | None = None  # why the run stopped before its end (None: it did not)

    @property
    def ok(self) -> bool:
        """Ran to the end, nothing lost, nothing executed twice, every answer as expected."""
        c = self.commands
        return (
            self.aborted is None
            and c.sent == self.count
            and c.lost == 0
            and c.duplicated == 0
            and c.duplicated_trajectories is not None
            and c.unexpected_nacks == 0
            and c.unexpected_acks == 0
            and c.wrong_nack_codes == 0
            and c.readback_mismatches == 0
        )  # fault_refusals are the firmware's right answers to a fault (see the notes)

    def to_json(self) -> dict[str, Any]:
        """One flat-topped JSON object (the keys of the issue first)."""
        c = self.commands
        out: dict[str, Any] = {
            "sent": c.sent,
            "acked": c.acked,
            "nacked": c.nacked,
            "lost": c.lost,
            "duplicated": c.duplicated,
            "crc_errors": self.crc_errors,
            "resyncs": self.resyncs,
            "rtt_ms_p50": c.rtt_ms_p50,
            "rtt_ms_p99": c.rtt_ms_p99,
            "ok": self.ok,
            "aborted": self.aborted,
            "expected_nacks": c.expected_nacks,
            "expected_nacks_received": c.expected_nacks_received,
            "unexpected_nacks": c.unexpected_nacks,
            "unexpected_acks": c.unexpected_acks,
            "wrong_nack_codes": c.wrong_nack_codes,
            "fault_refusals": c.fault_refusals,
            "retries": self.retries,
            "fast_resends": self.fast_resends,
            "late_answers": self.late_answers,
            "rtt_ms_p90": c.rtt_ms_p90,
            "rtt_ms_max": c.rtt_ms_max,
            "wall_s": self.wall_s,
            "mix_s": self.mix_s,
            "commands_per_s": c.sent / self.mix_s if self.mix_s > 0 else None,
            "port": self.port,
            "seed": self.seed,
            "count": self.count,
            "garbage_rate": self.garbage_rate,
            "directions": self.directions,
        }
        summary = asdict(c)
        for key in [*out, "mismatches"]:
            summary.pop(key, None)
        out["detail"] = summary
        out["mismatches"] = [asdict(m) for m in c.mismatches]
        out["firmware"] = self.firmware
        out["host_decoder"] = self.host_decoder
        out["injected"] = {
            "host_to_fw": _injector_json(self.injected_tx),
            "fw_to_host": _injector_json(self.injected_rx),
        }
        out["link"] = self.link
        out["firmware_state"] = self.firmware_state
        out["notes"] = list(self.notes)
        return out


def fault_names(bits: int) -> list[str]:
    """Names of the FaultBit flags set in ``bits``."""
    return [b.name or hex(b.value) for b in FaultBit if bits & b.value]


def firmware_state(s: Status) -> dict[str, Any]:
    """Mode, torque and faults of one STATUS, for the report."""
    return {
        "mode": Mode(s.mode).name if s.mode in set(Mode) else s.mode,
        "torque_on": bool(s.torque_on),
        "faults_active": fault_names(s.fault_bits),
        "faults_latched": fault_names(s.fault_latched),
        "uptime_s": s.uptime_s,
    }


def _injector_json(s: InjectorStats | None) -> dict[str, Any] | None:
    if s is None:
        return None
    return {**asdict(s), "damaged_fraction": s.damaged_fraction}


@dataclass
class _Pending:
    order: int
    planned: Planned
    phase: str


@dataclass
class _Seen:
    """Latest telemetry, each with the poll it arrived in (ordering against answers)."""

    status: Status | None = None
    status_poll: int = -1
    joint: JointState | None = None
    joint_poll: int = -1
    param_values: dict[int, float] = field(default_factory=dict)


class LoopbackRun:
    """One loopback run; :meth:`run` does every phase in order."""

    def __init__(
        self,
        opener: TransportOpener,
        options: LoopbackOptions,
        clock: Callable[[], int] = monotonic_us,
    ) -> None:
        self.options = options
        self._clock = clock
        seeds = np.random.SeedSequence(options.seed).spawn(3)
        rate = options.garbage_rate
        self.tx = GarbageInjector(rate, np.random.default_rng(seeds[0])) if rate > 0 else None
        rx_on = rate > 0 and options.corrupt_rx
        self.rx = GarbageInjector(rate, np.random.default_rng(seeds[1])) if rx_on else None
        self._mix_rng = np.random.default_rng(seeds[2])
        self.switch = Switch()
        config = LinkConfig(
            command_timeout_us=round(options.command_timeout_ms * 1000.0),
            command_retries=options.command_retries,
        )
        if options.link_slack_ms is not None:
            slack_us = round(options.link_slack_ms * 1000.0)
            # A stall of either process longer than the clock-jump threshold looks like a
            # firmware restart to the link (a TIME_SYNC far off the fit).
            config = replace(config, heartbeat_reply_timeout_us=slack_us,
                             silence_timeout_us=slack_us, clock_jump_us=slack_us)  # fmt: skip
        self.link = Link(corrupting_opener(opener, self.tx, self.rx, self.switch), config)
        self.ledger = Ledger()
        self.mix: CommandMix | None = None
        self._seen = _Seen()
        self._pending: dict[int, _Pending] = {}
        self._capture_seq: int | None = None
        self._order = 0
        self._poll_no = 0
        self._last_answer_poll = -1
        self._torque_answer_poll = -1
        self._loss_poll = -1
        self._faults_seen = 0
        self._notes: list[str] = []
        self._open_error = ""
        self._unsettled_since_us: int | None = None
        self._original_heartbeat_ms: float | None = None
        self._results: dict[int, CommandResult] = {}
        self._t_start_us = clock()
        self._deadline_us = self._t_start_us + round(options.run_timeout_s * 1e6)
        self._mix_first_us: int | None = None
        self._mix_last_us: int | None = None
        self._initial_params: dict[int, float] = {}
        self._initial_torque = False

    # ------------------------------------------------------------------ polling
    def _pump(self, wait_s: float) -> None:
        if wait_s > 0.0:
            self.link.wait_readable(wait_s)
        now = self._clock()
        try:
            result = self.link.poll(now)
        except SchemaMismatchError as exc:
            raise LoopbackError(f"the firmware refused the session: {exc}") from exc
        self._poll_no += 1
        if isinstance(self.link.open_error, PortBusyError):
            raise LoopbackError(str(self.link.open_error))  # another program holds the port
        for ev in result.events:
            if ev.kind == "open_failed":
                self._open_error = ev.text
            elif ev.kind in ("link_down", "reboot") and self.mix is not None:
                self._note(f"{ev.kind}: {ev.text}")
        for r in result.received:
            msg = r.message
            if isinstance(msg, Status):
                self._seen.status, self._seen.status_poll = msg, self._poll_no
                self._on_status(msg, now)
            elif isinstance(msg, JointState):
                self._seen.joint, self._seen.joint_poll = msg, self._poll_no
                self._on_joint_state(msg)
            elif isinstance(msg, ParamValue):
                if msg.request_seq == self._capture_seq:
                    self._seen.param_values[msg.param_id] = f32(msg.value)
                else:
                    self.ledger.param_value(msg)
        for c in result.commands:
            self._answer(c, now)

    def _on_status(self, msg: Status, now_us: int) -> None:
        new = msg.fault_latched & ~self._faults_seen & SEVERE_FAULTS
        self._faults_seen = msg.fault_latched
        if self.mix is None:
            return
        t_s = (now_us - self._t_start_us) / 1e6
        if new:
            self.ledger.fault_latched(now_us)
            self._note(f"fault latched at {t_s:.2f} s: {', '.join(fault_names(new))}")
        if self.mix.model.booting and msg.mode != Mode.BOOT:
            self.ledger.fault_latched(now_us)  # motion answers change here too
            self.ledger.firmware_may_hold()  # boot_torque HOLD: a hold of its own
            self._note(f"BOOT ended at {t_s:.2f} s")
        self.mix.observe_faults(msg.fault_latched, msg.mode)
        m = self.mix.model
        if not (m.switching or m.torque_unknown):
            return
        torque_pending = any(
            isinstance(p.planned.spec.message, Torque) for p in self._pending.values()
        )
        if not torque_pending and self._poll_no > self._torque_answer_poll:
            self.mix.observe_torque(bool(msg.torque_on))

    def _on_joint_state(self, msg: JointState) -> None:
        if self.mix is None or not self.mix.model.mode_unknown:
            return
        motion_pending = any(MODE in p.planned.spec.writes for p in self._pending.values())
        if not motion_pending and self._poll_no > self._loss_poll:
            self.mix.observe_mode(msg.mode)

    def _answer(self, c: CommandResult, now_us: int) -> None:
        p = self._pending.pop(c.seq, None)
        if p is not None and p.phase == "setup" and self.mix is None:
            self._results[c.seq] = c
        planned = self.ledger.result(c)
        self._last_answer_poll = self._poll_no
        if p is None or planned is None:
            return
        if p.phase == "mix":
            self._mix_last_us = now_us
        if isinstance(planned.spec.message, ClearFaults) and c.outcome is Outcome.ACKED:
            self.ledger.firmware_may_hold()  # the hold that puts a lost torque back
        if isinstance(planned.spec.message, Torque):
            self._torque_answer_poll = self._poll_no
        if self.mix is None:
            return
        if c.outcome in (Outcome.ACKED, Outcome.NACKED):
            code = c.nack_code if c.outcome is Outcome.NACKED else None
            self.mix.observe_answer(planned, code)
        else:
            self._loss_poll = self._poll_no
            self.mix.observe_lost(planned)
            self._note(f"{c.name} seq {c.seq} {c.outcome.value} after {c.attempts} sends")

    def _note(self, text: str) -> None:
        if len(self._notes) < MAX_NOTES:
            self._notes.append(text)
        elif len(self._notes) == MAX_NOTES:
            self._notes.append("(further notes left out)")

    def _time_left(self) -> bool:
        return self._clock() < self._deadline_us

    def _wait_for(self, what: str, done: Callable[[], bool], timeout_s: float) -> None:
        end = self._clock() + round(timeout_s * 1e6)
        while not done():
            if self._clock() >= end:
                raise LoopbackError(f"timed out after {timeout_s:.1f} s waiting for {what}")
            self._pump(0.002)

    # ------------------------------------------------------------------ sending
    def _can_send(self, spec: CommandSpec) -> bool:
        assert self.mix is not None
        if not self.link.is_up or len(self._pending) >= self.options.window:
            return False
        if spec.needs_settled_mode and not self.mix.model.settled:
            return False
        if any(p.planned.conflicts(spec) for p in self._pending.values()):
            return False
        oldest = min((p.order for p in self._pending.values()), default=self._order)
        return self._order - oldest < DEDUPE_SPAN

    def _send(self, spec: CommandSpec, phase: str) -> None:
        assert self.mix is not None
        planned = self.mix.commit(spec)
        now = self._clock()
        seq = self.link.send_command(spec.message, now)
        self.ledger.sent(planned, seq, phase)
        self._pending[seq] = _Pending(self._order, planned, phase)
        self._order += 1
        if phase == "mix" and self._mix_first_us is None:
            self._mix_first_us = now

    def _run_phase(self, specs: Iterator[CommandSpec], phase: str) -> None:
        """Send every spec in order, as fast as the rules allow; wait for every answer.

        Raises
        ------
        LoopbackError
            When the link stays down longer than ``connect_timeout_s`` (no handshake gets
            through the damage): nothing more can be sent.
        """
        held: CommandSpec | None = next(specs, None)
        down_since: int | None = None
        while held is not None or self._pending:
            if not self._time_left():
                self._note(f"run timeout in phase {phase}: stopped sending")
                return
            now = self._clock()
            if self.link.is_up:
                down_since = None
            elif down_since is None:
                down_since = now
            elif now - down_since > round(self.options.connect_timeout_s * 1e6):
                raise LoopbackError(
                    f"the link stayed down for {self.options.connect_timeout_s:.0f} s in "
                    f"phase {phase} (no handshake got through): stopped sending"
                )
            self._settle_watchdog()
            sent_any = False
            while held is not None and self._can_send(held):
                self._send(held, phase)
                sent_any = True
                held = next(specs, None)
            self._pump(0.0 if sent_any else 0.001)

    def _settle_watchdog(self) -> None:
        """Take the firmware's word for torque and mode when no confirmation came in time."""
        assert self.mix is not None
        model = self.mix.model
        now = self._clock()
        if model.settled or any(MODE in p.planned.spec.writes for p in self._pending.values()):
            self._unsettled_since_us = None
            return
        if self._unsettled_since_us is None:
            self._unsettled_since_us = now
            return
        if now - self._unsettled_since_us < round(SETTLE_TIMEOUT_S * 1e6):
            return
        status, joint = self._seen.status, self._seen.joint
        if status is None or joint is None:
            return
        self._note(
            f"torque/mode not confirmed within {SETTLE_TIMEOUT_S:.0f} s: taking STATUS "
            f"(torque {'on' if status.torque_on else 'off'}) and JOINT_STATE "
            f"(mode {Mode(joint.mode).name if joint.mode in set(Mode) else joint.mode})"
        )
        model.torque_on = bool(status.torque_on)
        model.moving = joint.mode == Mode.MOVING
        model.switching = model.torque_unknown = model.mode_unknown = False
        self._unsettled_since_us = None

    # ------------------------------------------------------------------ phases
    def connect(self) -> None:
        """Bring the link up and take the clean baseline (STATUS, JOINT_STATE)."""
        t = self.options.connect_timeout_s
        try:
            self._wait_for("the handshake", lambda: self.link.is_up, t)
        except LoopbackError as exc:
            stats = self.link.stats()
            why = f"; last: {self._open_error}" if self._open_error else ""
            raise LoopbackError(
                f"{exc} (port {stats.port or '-'}: {stats.open_failures} open failures, "
                f"{stats.frames_in} frames in{why})"
            ) from exc
        start = self._poll_no

        self._wait_for("a STATUS", lambda: self._seen.status_poll > start, t)
        if self.options.heartbeat_timeout_ms is not None:
            self._heartbeat_slack(self.options.heartbeat_timeout_ms)

        def booted() -> bool:
            s = self._seen.status
            return s is not None and s.mode != Mode.BOOT

        wait_s = self.options.boot_timeout_s
        try:  # BOOT lasts while the servos are pinged; without servos it never ends
            self._wait_for("the end of BOOT", booted, wait_s)
        except LoopbackError:
            self._note(f"still in BOOT after {wait_s:.0f} s (servos not answering): "
                       "torque and motion are refused")  # fmt: skip
        self._wait_for("a JOINT_STATE", lambda: self._seen.joint is not None, t)

    def _setup_command(self, msg: GetParam | SetParam) -> CommandResult | None:
        """Send one set-up command on its own and wait for its end (PARAM_VALUEs captured)."""
        self._wait_for("the link", lambda: self.link.is_up, self.options.connect_timeout_s)
        seq = self.link.send_command(msg, self._clock())
        self._capture_seq = seq
        self._pending[seq] = _Pending(self._order, _setup_plan(msg), "setup")
        self.ledger.sent(self._pending[seq].planned, seq, "setup")
        self._order += 1

        def answered() -> bool:
            return seq not in self._pending

        self._wait_for(msg.NAME, answered, self.options.connect_timeout_s)
        self._capture_seq = None
        return self._results.pop(seq, None)

    def _heartbeat_slack(self, timeout_ms: int) -> None:
        """Raise the firmware's heartbeat timeout first thing (restored at the end)."""
        hb_id = PARAMS_BY_NAME["heartbeat_timeout_ms"].id
        for _ in range(8):
            if hb_id in self._seen.param_values:
                break
            self._setup_command(GetParam(hb_id))
        if hb_id not in self._seen.param_values:
            raise LoopbackError("heartbeat_timeout_ms never read back")
        self._original_heartbeat_ms = self._seen.param_values[hb_id]
        for _ in range(8):
            r = self._setup_command(SetParam(hb_id, float(timeout_ms)))
            if r is not None and r.outcome is Outcome.ACKED:
                return
        raise LoopbackError(f"heartbeat_timeout_ms = {timeout_ms} not accepted")

    def read_parameters(self) -> dict[int, float]:
        """GET_PARAM all until every parameter's value is known (PARAM_VALUEs can be lost)."""
        self._seen.param_values.clear()
        for _ in range(8):
            if all(p.id in self._seen.param_values for p in PARAMS):
                break
            self._setup_command(GetParam(PARAM_ID_ALL))
        missing = [p.name for p in PARAMS if p.id not in self._seen.param_values]
        if missing:
            raise LoopbackError(f"parameters never read back: {', '.join(missing)}")
        return dict(self._seen.param_values)

    def setup(self) -> None:
        """Build the model from what the firmware reported; stop motion; raise STATUS rate."""
        status = self._seen.status
        assert status is not None
        params = self.read_parameters()
        self._initial_params = dict(params)
        hb_id = PARAMS_BY_NAME["heartbeat_timeout_ms"].id
        if self._original_heartbeat_ms is not None:  # raised before this read
            self._initial_params[hb_id] = self._original_heartbeat_ms
        self._initial_torque = bool(status.torque_on)
        model = FirmwareModel(
            params=params,
            torque_on=bool(status.torque_on),
            moving=status.mode == Mode.MOVING,
        )
        self.mix = CommandMix(model, self._mix_rng)
        self.mix.observe_faults(status.fault_latched, status.mode)
        self._faults_seen = status.fault_latched
        if model.faulted:
            self._clear_faults(status.fault_latched)
        setup: list[CommandSpec] = []
        if model.moving:
            setup.append(_stop_spec())
        hz_id = PARAMS_BY_NAME["status_hz"].id
        if params[hz_id] != self.options.status_hz:
            setup.append(_set_spec(hz_id, float(self.options.status_hz), "status_hz"))
        self._run_phase(iter(setup), "setup")

    def _clear_faults(self, mask: int) -> None:
        """CLEAR_FAULTS what latched before the run; the STATUS after it is the truth."""
        self._note(f"latched before the run, cleared: {', '.join(fault_names(mask))}")
        spec = CommandSpec("clear_faults", ClearFaults(FaultBit(mask)), False, frozenset(),
                           frozenset({MODE}))  # fmt: skip
        self._run_phase(iter([spec]), "setup")
        after = self._poll_no
        self._wait_for("a STATUS after CLEAR_FAULTS", lambda: self._seen.status_poll > after,
                       self.options.connect_timeout_s)  # fmt: skip
        assert self.mix is not None
        model = self.mix.model
        if model.faulted:
            left = fault_names(model.faults_latched) or ["mode FAULT"]
            self._note(f"faults stay latched: {', '.join(left)}: motion is refused")

    def run_mix(self) -> None:
        """Send the N random commands."""
        mix = self.mix
        assert mix is not None

        def specs() -> Iterator[CommandSpec]:
            for _ in range(self.options.count):
                yield mix.draw()

        self._run_phase(specs(), "mix")

    def teardown(self) -> None:
        """Leave the firmware as found: motion stopped, parameters and torque restored."""
        mix = self.mix
        assert mix is not None
        model = mix.model
        if model.moving:
            self._run_phase(iter([_stop_spec()]), "teardown")
        restores = [
            _set_spec(pid, value)
            for pid, value in sorted(self._initial_params.items())
            if model.params.get(pid) != value
        ]
        self._run_phase(iter(restores), "teardown")
        if model.torque_on != self._initial_torque or model.torque_unknown:
            spec = _torque_spec(self._initial_torque)
            self._run_phase(iter([spec]), "teardown")
        try:
            self._wait_for("the torque change to show", lambda: model.settled, 2.0)
        except LoopbackError as exc:
            self._note(str(exc))

    def final_counters(self) -> tuple[Status, JointState | None]:
        """Wait for a STATUS and a JOINT_STATE sent after the last answer."""
        after = self._last_answer_poll
        self._wait_for("a final STATUS", lambda: self._seen.status_poll > after, 5.0)
        try:
            self._wait_for("a final JOINT_STATE", lambda: self._seen.joint_poll > after, 2.0)
        except LoopbackError as exc:
            self._note(str(exc))
        assert self._seen.status is not None
        joint = self._seen.joint if self._seen.joint_poll > after else None
        return self._seen.status, joint

    def run(self) -> LoopbackReport:
        """Every phase; the link is closed at the end.

        Raises
        ------
        LoopbackError
            Only when the link never came up (no handshake, the schema refused, no STATUS):
            after that, every run ends in a report (``aborted`` says why it stopped early).
        """
        aborted: str | None = None
        try:
            self.connect()
            baseline = self._seen.status
            assert baseline is not None and self._seen.joint is not None
            trajectory_before = self._seen.joint.trajectory_id
            host_before = self.link.stats()
            try:
                self.setup()
                self.switch.on = True  # the damage is for the mix
                self.run_mix()
            except LoopbackError as exc:
                aborted = str(exc)
                self._note(f"aborted: {exc}")
            finally:
                self.switch.on = False
            try:
                if self.mix is not None:
                    self.teardown()
                final, joint = self.final_counters()
            except LoopbackError as exc:
                aborted = aborted or str(exc)
                self._note(f"the end of the run: {exc}")
                final = self._seen.status or baseline
                joint = None
            host_after = self.link.stats()
        finally:
            self.link.close()
        reboots = host_after.reboots - host_before.reboots
        if reboots:
            self._note(f"the firmware restarted {reboots} times: counters not comparable")
        after = joint.trajectory_id if joint is not None and not reboots else None
        self.ledger.trajectory_ids(trajectory_before, after)
        return self._report(baseline, final, host_before, host_after, aborted)

    def _report(
        self,
        baseline: Status,
        final: Status,
        before: LinkStats,
        after: LinkStats,
        aborted: str | None = None,
    ) -> LoopbackReport:
        fw = {k: (int(getattr(final, k)) - int(getattr(baseline, k))) % U32
              for k in FIRMWARE_COUNTERS}  # fmt: skip
        host = {k: after.rejects.get(k, 0) - before.rejects.get(k, 0) for k in after.rejects}
        host["resyncs"] = after.resyncs - before.resyncs
        host["frames_ok"] = after.frames_in - before.frames_in
        link: dict[str, Any] = {
            k: int(getattr(after, k)) - int(getattr(before, k)) for k in LINK_COUNTERS
        }
        link["down_reasons"] = {
            k: v - before.down_reasons.get(k, 0) for k, v in after.down_reasons.items()
        }
        summary = self.ledger.summary()
        if fw["rx_duplicates"] > after.retries:
            self._note("firmware saw more duplicates than the host resent")
        o = self.options
        first, last = self._mix_first_us, self._mix_last_us
        return LoopbackReport(
            port=after.port or before.port or "-",
            seed=o.seed,
            count=o.count,
            garbage_rate=o.garbage_rate,
            directions=(
                "none" if self.tx is None else "both" if self.rx is not None else "host_to_fw"
            ),
            commands=summary,
            retries=after.retries - before.retries,
            fast_resends=after.fast_resends - before.fast_resends,
            late_answers=after.late_answers - before.late_answers,
            crc_errors=fw["rx_bad_crc"] + host.get("bad_crc", 0),
            resyncs=fw["rx_resyncs"] + host["resyncs"],
            firmware=fw,
            host_decoder=host,
            injected_tx=self.tx.stats if self.tx is not None else None,
            injected_rx=self.rx.stats if self.rx is not None else None,
            link=link,
            wall_s=(self._clock() - self._t_start_us) / 1e6,
            mix_s=(last - first) / 1e6 if first is not None and last is not None else 0.0,
            firmware_state={"baseline": firmware_state(baseline), "final": firmware_state(final)},
            notes=tuple(self._notes),
            aborted=aborted,
        )


def _setup_plan(msg: GetParam | SetParam) -> Planned:
    spec = CommandSpec(f"setup_{msg.NAME.lower()}", msg, False, frozenset(), frozenset())
    return Planned(-1, spec, Expect(True), None, False)


def _stop_spec() -> CommandSpec:
    return CommandSpec("stop", Stop(StopKind.DECELERATE), False, frozenset(),
                       frozenset({MODE}))  # fmt: skip


def _set_spec(param_id: int, value: float, kind: str = "restore_param") -> CommandSpec:
    return CommandSpec(kind, SetParam(param_id, value), False, frozenset({MODE}),
                       frozenset({param_resource(param_id)}))  # fmt: skip


def _torque_spec(on: bool) -> CommandSpec:
    return CommandSpec("torque_on" if on else "torque_off", Torque(int(on)), False,
                       frozenset({MODE}), frozenset({MODE}))  # fmt: skip


def run_loopback(
    opener: TransportOpener,
    options: LoopbackOptions,
    clock: Callable[[], int] = monotonic_us,
) -> LoopbackReport:
    """Run a loopback through ``opener``'s port.

    Raises
    ------
    LoopbackError
        No handshake, the schema was refused, or the firmware never reported its state.
    """
    return LoopbackRun(opener, options, clock).run()
