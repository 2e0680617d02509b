"""Running a :class:`DaemonLoop` in real time, and stopping it cleanly.

The runner sleeps on the serial descriptor until bytes arrive or the next cycle is due, so
telemetry is timestamped when it arrives and a WRENCH is turned into a correction at once
(``cycle_on_wrench``); without telemetry the cycle still runs on the fixed ``rate_hz`` grid
and publishes zero corrections. Stopping applies the configured torque policy (waiting a
bounded time for the firmware's ACK) and closes the log.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType

from uavarm.host.daemon.loop import DaemonLoop


def monotonic_us() -> int:
    """Host monotonic clock in µs (the daemon's time base)."""
    return time.monotonic_ns() // 1000


@dataclass(frozen=True)
class RunSummary:
    """How a run ended."""

    cycles: int
    overruns: int  # cycles that started more than one period late
    stop_outcome: str  # "acked", "nacked", "timed_out", "link_lost", "not_sent", "no_answer"


def run_realtime(
    loop: DaemonLoop,
    stop: threading.Event,
    clock: Callable[[], int] = monotonic_us,
    after_cycle: Callable[[int], None] | None = None,
    stopping: Callable[[], None] | None = None,
) -> RunSummary:
    """Run until ``stop`` is set, then apply the stop policy; returns how it went.

    ``after_cycle(now_us)`` runs after every cycle (the control socket, systemd's watchdog);
    ``stopping()`` once when the loop ends, before the stop policy.

    Raises
    ------
    uavarm.host.link.session.SchemaMismatchError
        From the link: the firmware speaks another schema (the log gets the event first).
    """
    period_us = round(1e6 / loop.config.rate_hz)
    next_tick = clock()
    last_cycle = next_tick - period_us
    overruns = 0
    while not stop.is_set():
        now = clock()
        wait_us = next_tick - now
        if wait_us > 0:
            # Short waits keep signal handling and reconnect attempts responsive.
            loop.link.wait_readable(min(wait_us, period_us) / 1e6)
        now = clock()
        loop.poll_link(now)
        on_wrench = (
            loop.config.cycle_on_wrench
            and loop.new_wrench_rx_us is not None
            and now - last_cycle >= period_us // 2
        )
        if now >= next_tick or on_wrench:
            if not on_wrench and now - next_tick > period_us:
                overruns += 1
            loop.cycle(now)
            last_cycle = now
            if after_cycle is not None:
                after_cycle(now)
            # Following the wrench stream, the grid is only the fallback for a late wrench.
            next_tick = now + (period_us + period_us // 2 if on_wrench else period_us)
    if stopping is not None:
        stopping()
    return RunSummary(loop.stats().cycles, overruns, apply_stop_policy(loop, clock))


def apply_stop_policy(loop: DaemonLoop, clock: Callable[[], int] = monotonic_us) -> str:
    """Send HOLD or TORQUE off as configured and wait (bounded) for the answer."""
    now = clock()
    try:
        seq = loop.send_stop_policy(now)
    except Exception as exc:  # the link may be anything but up: report, do not hang
        loop.event(now, "stop", f"stop policy {loop.config.on_stop.value} not sent: {exc}")
        return "not_sent"
    if seq is None:
        why = "policy none" if loop.config.on_stop.value == "none" else "link down"
        loop.event(now, "stop", f"stop policy {loop.config.on_stop.value} not sent ({why})")
        return "not_sent"
    deadline = now + round(loop.config.stop_timeout_ms * 1000.0)
    while clock() < deadline:
        loop.link.wait_readable(0.005)
        loop.poll_link(clock())
        for r in loop.command_results:
            if r.seq == seq:
                loop.event(clock(), "stop", f"{r.name} {r.outcome.value} ({r.attempts} sends)")
                return r.outcome.value
        loop.cycle(clock())  # keep publishing (zero once stale) while waiting
    loop.event(
        clock(),
        "stop",
        f"no answer to the stop command within {loop.config.stop_timeout_ms:.0f} ms",
    )
    return "no_answer"


@contextmanager
def stop_on_signals(stop: threading.Event) -> Iterator[None]:
    """Set ``stop`` on SIGINT or SIGTERM while inside the block (main thread only)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        stop.set()

    old_int = signal.signal(signal.SIGINT, handler)
    old_term = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
