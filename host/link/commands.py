"""Acknowledged commands: sequence bookkeeping, retries with the same sequence, outcomes (pure).

The firmware executes a command once and acknowledges every copy of it, so a retry reuses
the original frame bytes (same sequence) and can never make the arm move twice.

A copy is resent after its timeout, or at once when an answer shows that it was lost: the
firmware takes frames in the order they were written and answers each as it takes it, so an
answer to a frame written after a copy means the firmware is past that copy, and a copy still
unanswered then was lost on the way there or its answer on the way back (:meth:`passed`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Outcome(enum.Enum):
    """How a command ended."""

    ACKED = "acked"
    NACKED = "nacked"
    TIMED_OUT = "timed_out"  # no ACK/NACK after every retry
    LINK_LOST = "link_lost"  # the link went down before an answer; not resent after a reconnect


@dataclass(frozen=True)
class CommandResult:
    """The end of one command."""

    seq: int
    msg_id: int
    name: str
    outcome: Outcome
    attempts: int  # times the frame was sent
    sent_us: int  # first send, host time
    done_us: int
    nack_code: int | None = None
    nack_detail: int | None = None

    @property
    def rtt_us(self) -> int:
        """First send to answer (to giving up, for failures)."""
        return self.done_us - self.sent_us


U16 = 1 << 16


def seq_after(a: int, b: int) -> bool:
    """Tell whether sequence ``a`` comes after ``b`` (16-bit serial number order)."""
    return 0 < (a - b) % U16 < U16 // 2


@dataclass
class _Pending:
    seq: int
    msg_id: int
    name: str
    frame: bytes
    sent_us: int
    last_sent_us: int
    attempts: int
    # The newest sequence number given to any frame when the latest copy was written: an
    # answer to a frame numbered after it was written after that copy.
    horizon: int


@dataclass(frozen=True)
class Resend:
    """A frame to send again now."""

    seq: int
    frame: bytes


class CommandTracker:
    """Commands awaiting an answer.

    Parameters
    ----------
    timeout_us
        Time after a send without answer before the next copy goes out.
    max_retries
        Copies after the first; then the command ends as ``TIMED_OUT``.
    """

    def __init__(self, timeout_us: int = 50_000, max_retries: int = 3) -> None:
        if timeout_us <= 0 or max_retries < 0:
            raise ValueError("timeout_us must be > 0 and max_retries >= 0")
        self.timeout_us = timeout_us
        self.max_retries = max_retries
        self._pending: dict[int, _Pending] = {}
        self.retries = 0  # copies resent, after a timeout or at once (fast_resends)
        self.fast_resends = 0  # copies resent because a later frame's answer came first
        self.late_answers = 0  # ACK/NACK for a sequence no longer pending

    def __len__(self) -> int:
        return len(self._pending)

    def is_pending(self, seq: int) -> bool:
        """Tell whether ``seq`` still awaits its answer."""
        return seq in self._pending

    def add(self, seq: int, msg_id: int, name: str, frame: bytes, now_us: int) -> None:
        """Record a command just sent for the first time."""
        if seq in self._pending:
            raise ValueError(f"sequence {seq} is still pending")
        self._pending[seq] = _Pending(seq, msg_id, name, frame, now_us, now_us, 1, seq)

    def answer(
        self,
        seq: int,
        msg_id: int,
        now_us: int,
        nack_code: int | None = None,
        nack_detail: int | None = None,
    ) -> CommandResult | None:
        """Match an ACK (``nack_code`` None) or NACK; None when nothing was pending for it."""
        p = self._pending.get(seq)
        if p is None or p.msg_id != msg_id:
            self.late_answers += 1
            return None
        del self._pending[seq]
        outcome = Outcome.ACKED if nack_code is None else Outcome.NACKED
        return CommandResult(
            p.seq, p.msg_id, p.name, outcome, p.attempts, p.sent_us, now_us, nack_code, nack_detail
        )

    def passed(self, seq: int, newest_seq: int, now_us: int) -> list[Resend]:
        """Return the copies an answer to frame ``seq`` shows lost; they count as resent now.

        ``seq`` is a frame the firmware answered (an ACK or NACK of a command, the TIME_SYNC
        of a HEARTBEAT); ``newest_seq`` the newest sequence number given to a frame so far.
        Some copy of ``seq`` reached the firmware, and every copy is written after the first,
        so the firmware has taken every frame written before ``seq`` was first: a pending
        command whose latest copy is among them and still has no answer lost that copy or
        its answer. Its next copy goes out now (same bytes: the firmware's record answers it
        again if it ran), within the same retry limit; a command out of retries is left to
        its timeout.
        """
        resend: list[Resend] = []
        for p in self._pending.values():
            if p.seq == seq or not seq_after(seq, p.horizon) or p.attempts > self.max_retries:
                continue
            p.attempts += 1
            p.last_sent_us = now_us
            p.horizon = newest_seq
            self.retries += 1
            self.fast_resends += 1
            resend.append(Resend(p.seq, p.frame))
        return resend

    def due(
        self, now_us: int, newest_seq: int | None = None
    ) -> tuple[list[Resend], list[CommandResult]]:
        """Return the frames to resend now and the commands that ran out of retries.

        ``newest_seq``: the newest sequence number given to a frame so far (see
        :meth:`passed`); None keeps each command's earlier one.
        """
        resend: list[Resend] = []
        failed: list[CommandResult] = []
        for p in list(self._pending.values()):
            if now_us - p.last_sent_us < self.timeout_us:
                continue
            if p.attempts > self.max_retries:
                del self._pending[p.seq]
                failed.append(
                    CommandResult(
                        p.seq, p.msg_id, p.name, Outcome.TIMED_OUT, p.attempts, p.sent_us, now_us
                    )
                )
                continue
            p.attempts += 1
            p.last_sent_us = now_us
            if newest_seq is not None:
                p.horizon = newest_seq
            self.retries += 1
            resend.append(Resend(p.seq, p.frame))
        return resend, failed

    def drop_all(self, now_us: int) -> list[CommandResult]:
        """End every pending command as ``LINK_LOST`` (the link went down)."""
        lost = [
            CommandResult(p.seq, p.msg_id, p.name, Outcome.LINK_LOST, p.attempts, p.sent_us, now_us)
            for p in self._pending.values()
        ]
        self._pending.clear()
        return lost
