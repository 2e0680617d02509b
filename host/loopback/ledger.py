"""Accounting of a loopback run (pure): what was sent, what came back, what the firmware did.

The :class:`Ledger` is fed every command sent, every command result of the link, every
PARAM_VALUE, and the firmware's trajectory counter before and after; :meth:`Ledger.summary`
turns that into :class:`CommandSummary`. Definitions:

- ``lost``: no ACK/NACK after every retry (the link's ``TIMED_OUT``), the link went down
  before the answer (``LINK_LOST``), or still no answer when the run had to end.
- ``duplicated``: executions beyond the first, seen from the firmware's side. A SET_PARAM or
  GET_PARAM answers every execution with a PARAM_VALUE carrying the command's sequence (a
  recognised retransmission gets only its ACK again), so a second PARAM_VALUE for one command
  is a second execution. Every accepted SET_JOINT_TARGET, STOP and TORQUE-on increments the
  firmware's ``trajectory_id`` (in JOINT_STATE), and so does the firmware's own hold of the
  present pose (``boot_torque`` HOLD) when a CLEAR_FAULTS ends a fault that took the torque
  or BOOT ends after one (:meth:`Ledger.firmware_may_hold`: at most one each); more
  increments than all of these are executions the host never asked for. Commands with no
  visible effect (TORQUE off, refused commands) cannot be counted this way;
  STATUS.rx_duplicates says how many retransmissions the firmware recognised and did not
  execute.
- an expected NACK (a command built to be refused, answered with its code) is not a loss; a
  NACK where an ACK was due, an ACK where a NACK was due, and a NACK with another code are
  counted apart, except SERVO_FAULT / WRONG_MODE answered within ``fault_window_us`` of a
  STATUS showing a newly latched fault or the end of BOOT (``fault_refusals``: the firmware
  was right, the host's model had not heard of the change yet).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uavarm.host.link.commands import CommandResult, Outcome
from uavarm.host.loopback.mix import Planned, f32
from uavarm.protocol.messages import NackCode, ParamValue

U16 = 1 << 16
# What motion and torque get when a fault latched under them.
_FAULT_CODES = (NackCode.SERVO_FAULT, NackCode.WRONG_MODE)


@dataclass
class _Entry:
    planned: Planned
    seq: int
    phase: str
    result: CommandResult | None = None
    param_values: int = 0
    readback: float | None = None  # the first PARAM_VALUE's value


@dataclass(frozen=True)
class Mismatch:
    """A command whose answer was not the expected one (the first few are kept)."""

    kind: str
    seq: int
    expected: str
    got: str
    after_fault: bool = False  # answered just as a fault latched (the model lagged)


@dataclass(frozen=True)
class PhaseSummary:
    """Counts of one phase (the mix, or the set-up and tear-down commands)."""

    sent: int
    acked: int
    nacked: int
    lost: int


@dataclass(frozen=True)
class CommandSummary:
    """Everything the ledger can say about the commands."""

    sent: int
    acked: int
    nacked: int
    lost: int  # timed out, link lost, or still unanswered when the run ended
    unanswered: int  # ... of which the run ended before their retries were used up
    duplicated: int
    duplicated_param_values: int
    duplicated_trajectories: int | None  # None: the trajectory counter was not observed
    trajectory_id_delta: int | None
    motion_acks: int
    firmware_holds: int  # CLEAR_FAULTS ACKs and BOOT ends: the firmware may hold (+1 each)
    expected_nacks: int  # commands built to be refused
    expected_nacks_received: int  # ... answered with exactly the expected code
    unexpected_nacks: int  # NACK where an ACK was due
    unexpected_acks: int  # ACK where a NACK was due
    wrong_nack_codes: int  # NACK, but another code or detail than expected
    fault_refusals: int  # NACK SERVO_FAULT / WRONG_MODE as a fault latched or BOOT ended
    readback_checks: int  # PARAM_VALUEs compared with the value that must be in force
    readback_mismatches: int
    readback_missing: int  # ACKed parameter commands whose PARAM_VALUE was lost on the way
    attempts_max: int
    rtt_ms_p50: float | None
    rtt_ms_p90: float | None
    rtt_ms_p99: float | None
    rtt_ms_max: float | None
    nack_codes: dict[str, int]
    kinds: dict[str, int]
    mismatches: tuple[Mismatch, ...]
    other_phases: PhaseSummary
    unmatched_param_values: int


def _code_name(code: int | None) -> str:
    if code is None:
        return "ACK"
    try:
        return f"NACK {NackCode(code).name}"
    except ValueError:
        return f"NACK {code}"


@dataclass
class Ledger:
    """Collects a run's commands and answers; ``mix`` is the phase that is reported."""

    mix_phase: str = "mix"
    keep_mismatches: int = 20
    _entries: list[_Entry] = field(default_factory=list)
    _by_seq: dict[int, _Entry] = field(default_factory=dict)
    _trajectory_before: int | None = None
    _trajectory_after: int | None = None
    _unmatched_param_values: int = 0
    _fault_times_us: list[int] = field(default_factory=list)
    fault_window_us: int = 250_000
    _firmware_holds: int = 0

    def fault_latched(self, t_us: int) -> None:
        """Note a STATUS received at ``t_us`` showing a new fault (or the end of BOOT)."""
        self._fault_times_us.append(t_us)

    def _near_fault(self, t_us: int) -> bool:
        # The fault latched up to a STATUS period (and the transit) before its STATUS came;
        # the model follows it once that STATUS is in.
        w = self.fault_window_us
        return any(f - w <= t_us <= f + w for f in self._fault_times_us)

    def firmware_may_hold(self) -> None:
        """Note a CLEAR_FAULTS ACK or the end of BOOT: the firmware may hold the present pose.

        With ``boot_torque`` HOLD, a CLEAR_FAULTS that ends a fault which took the torque
        holds where the arm hangs (a new trajectory), and so does the end of the BOOT a
        cleared servo fault starts; the counter then moves once without a motion command.
        """
        self._firmware_holds += 1

    def sent(self, planned: Planned, seq: int, phase: str) -> None:
        """Record a command as sent with sequence ``seq`` (a later reuse of ``seq`` wins)."""
        entry = _Entry(planned, seq, phase)
        self._entries.append(entry)
        self._by_seq[seq] = entry

    def result(self, result: CommandResult) -> Planned | None:
        """Record the end of a command; returns its plan (None for a command not sent here)."""
        entry = self._by_seq.get(result.seq)
        if entry is None or entry.result is not None:
            return None
        entry.result = result
        return entry.planned

    def param_value(self, msg: ParamValue) -> None:
        """Record a PARAM_VALUE (one per execution of a SET_PARAM / GET_PARAM)."""
        entry = self._by_seq.get(msg.request_seq)
        if entry is None or entry.planned.param_value is None:
            self._unmatched_param_values += 1
            return
        entry.param_values += 1
        if entry.readback is None:
            entry.readback = f32(msg.value)

    def trajectory_ids(self, before: int | None, after: int | None) -> None:
        """Take the firmware's trajectory_id before the first and after the last command."""
        self._trajectory_before = before
        self._trajectory_after = after

    @property
    def pending(self) -> int:
        """Commands without a result yet."""
        return sum(1 for e in self._entries if e.result is None)

    def summary(self) -> CommandSummary:
        """Count everything."""
        mix = [e for e in self._entries if e.phase == self.mix_phase]
        others = [e for e in self._entries if e.phase != self.mix_phase]
        mismatches: list[Mismatch] = []
        n = dict.fromkeys(
            (
                "expected_nacks",
                "expected_ok",
                "unexpected_nacks",
                "unexpected_acks",
                "wrong_codes",
                "fault_refusals",
            ),
            0,
        )
        nack_codes: dict[str, int] = {}
        kinds: dict[str, int] = {}
        rtts: list[int] = []
        for e in mix:
            kinds[e.planned.spec.kind] = kinds.get(e.planned.spec.kind, 0) + 1
            expect = e.planned.expect
            if not expect.ack:
                n["expected_nacks"] += 1
            r = e.result
            if r is None or r.outcome not in (Outcome.ACKED, Outcome.NACKED):
                continue
            rtts.append(r.rtt_us)
            if r.outcome is Outcome.NACKED:
                name = _code_name(r.nack_code).removeprefix("NACK ")
                nack_codes[name] = nack_codes.get(name, 0) + 1
            got = r.nack_code if r.outcome is Outcome.NACKED else None
            if expect.matches(got, r.nack_detail):
                if not expect.ack:
                    n["expected_ok"] += 1
                continue
            if got in _FAULT_CODES and self._near_fault(r.done_us):
                n["fault_refusals"] += 1  # refused because a fault had just latched
                key = "fault_refusals"
            else:
                key = (
                    "unexpected_nacks" if expect.ack
                    else "unexpected_acks" if got is None
                    else "wrong_codes"
                )  # fmt: skip
                n[key] += 1
            if len(mismatches) < self.keep_mismatches:
                detail = f" detail {r.nack_detail}" if got is not None else ""
                got_text = _code_name(got) + detail
                mismatches.append(Mismatch(e.planned.spec.kind, e.seq, expect.describe(),
                                           got_text, key == "fault_refusals"))  # fmt: skip
        every = self._entries
        dup_params = sum(max(0, e.param_values - 1) for e in every)
        motion = [e for e in every if e.planned.moves_trajectory]
        motion_acks = _count(motion, Outcome.ACKED)
        # A lost motion command may have run (only its answer was lost): not a duplicate.
        motion_lost = sum(1 for e in motion if e.planned.expect.ack and _lost([e]))
        delta: int | None = None
        dup_traj: int | None = None
        if self._trajectory_before is not None and self._trajectory_after is not None:
            delta = (self._trajectory_after - self._trajectory_before) % U16
            dup_traj = max(0, delta - motion_acks - motion_lost - self._firmware_holds)
        readback = [
            e for e in every
            if e.planned.param_value is not None and e.result is not None
            and e.result.outcome is Outcome.ACKED
        ]  # fmt: skip
        checked = [e for e in readback if e.readback is not None]
        bad = sum(
            1 for e in checked
            if e.planned.param_value is not None and e.readback != e.planned.param_value[1]
        )  # fmt: skip
        p50 = p90 = p99 = pmax = None
        if rtts:
            v = np.asarray(rtts, dtype=np.float64) / 1000.0
            p50, p90, p99 = (float(x) for x in np.percentile(v, (50.0, 90.0, 99.0)))
            pmax = float(v.max())
        return CommandSummary(
            sent=len(mix),
            acked=_count(mix, Outcome.ACKED),
            nacked=_count(mix, Outcome.NACKED),
            lost=_lost(mix),
            unanswered=sum(1 for e in mix if e.result is None),
            duplicated=dup_params + (dup_traj or 0),
            duplicated_param_values=dup_params,
            duplicated_trajectories=dup_traj,
            trajectory_id_delta=delta,
            motion_acks=motion_acks,
            firmware_holds=self._firmware_holds,
            expected_nacks=n["expected_nacks"],
            expected_nacks_received=n["expected_ok"],
            unexpected_nacks=n["unexpected_nacks"],
            unexpected_acks=n["unexpected_acks"],
            wrong_nack_codes=n["wrong_codes"],
            fault_refusals=n["fault_refusals"],
            readback_checks=len(checked),
            readback_mismatches=bad,
            readback_missing=len(readback) - len(checked),
            attempts_max=max((e.result.attempts for e in mix if e.result is not None), default=0),
            rtt_ms_p50=p50,
            rtt_ms_p90=p90,
            rtt_ms_p99=p99,
            rtt_ms_max=pmax,
            nack_codes=dict(sorted(nack_codes.items())),
            kinds=dict(sorted(kinds.items())),
            mismatches=tuple(mismatches),
            other_phases=PhaseSummary(
                len(others),
                _count(others, Outcome.ACKED),
                _count(others, Outcome.NACKED),
                _lost(others),
            ),
            unmatched_param_values=self._unmatched_param_values,
        )


def _count(entries: list[_Entry], outcome: Outcome) -> int:
    return sum(1 for e in entries if e.result is not None and e.result.outcome is outcome)


def _lost(entries: list[_Entry]) -> int:
    ended = (Outcome.TIMED_OUT, Outcome.LINK_LOST)
    return sum(1 for e in entries if e.result is None or e.result.outcome in ended)
