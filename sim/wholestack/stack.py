"""The native firmware and the simulated world, advanced together in simulated time.

The firmware process runs until it yields (it asks to be woken at some time); we advance
the physics to that time, hand it the servo-bus bytes that reached it by then, and let it
run again. Its bus transmissions go into the virtual servos with their simulated wire
times. Nothing here knows what the bytes mean: the firmware is the real one.

Lookahead: with each ADVANCE goes a horizon, the earliest time at which anything we have
not told the firmware yet could reach it: the target time of :meth:`LockstepStack.advance_to`
(the caller's next input, e.g. the daemon's bytes on the host pty, comes after it), the
next master byte the servos have not had (its packet is executed against the servo state
of that moment), and the reply bytes already decided, which go along with their arrival
times. Up to the horizon the firmware runs its loop on its own; a transmission of its own
pulls the horizon in to the earliest time a reply could arrive. It reports what we must see
at its simulated time: each transmission, and its first wake-up after a transmission's end
(a mark: there the servos execute the packet, as they would had it been woken then). When
it yields, we replay these in order, bringing the physics and the bus to each one's time,
so the world sees the same bus traffic at the same simulated times as without lookahead:
the results are identical (``lookahead=False`` is the reference: a round trip at every
wake-up). About one round trip per servo cycle (the reply to a sync read) and one per
daemon cycle remain.
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable
from dataclasses import dataclass

from uavarm.sim.flight.world import World
from uavarm.sim.wholestack.firmware_process import FirmwareProcess
from uavarm.sim.wholestack.lockstep import (
    MAX_FUTURE_BYTES,
    NO_QUIET_US,
    BusTx,
    LockstepError,
    Yield,
)

_getcpu: Callable[[], int] | None
try:  # glibc's sched_getcpu (a vDSO read on Linux)
    _getcpu = ctypes.CDLL(None).sched_getcpu
except (OSError, AttributeError, TypeError):  # pragma: no cover - elsewhere: no following
    _getcpu = None


def _current_cpu() -> int | None:
    """Return the CPU this thread runs on now (None where that cannot be asked)."""
    if _getcpu is None or not hasattr(os, "sched_setaffinity"):
        return None
    cpu = int(_getcpu())
    return cpu if cpu >= 0 else None


@dataclass
class LockstepStats:
    """How much the lockstep exchanged (for the benchmark and the summary).

    ``wakeups``: round trips (ADVANCE + YIELD); ``firmware_wakeups``: every wake-up of the
    firmware's loop, also those it ran on its own inside a horizon.
    """

    wakeups: int = 0
    firmware_wakeups: int = 0
    bus_tx_packets: int = 0
    bus_tx_bytes: int = 0
    bus_rx_bytes: int = 0


class LockstepStack:
    """The world and the firmware process, stepped together.

    Parameters
    ----------
    lookahead
        Let the firmware run ahead to the horizon (False: a round trip at every wake-up).
    """

    def __init__(self, world: World, firmware: FirmwareProcess, lookahead: bool = True) -> None:
        if firmware.lockstep is None:
            raise ValueError("the firmware must run in lockstep mode")
        self.world = world
        self.firmware = firmware
        self.lookahead = lookahead
        self.stats = LockstepStats()
        self._server = firmware.lockstep
        self._fw_cpu: int | None = None
        self._follow = _current_cpu() is not None
        # The firmware starts at t = 0 and runs its boot until its first yield.
        self._fw_wake_us = self._take_yield(self._server.run_until_yield())

    def _follow_cpu(self) -> None:
        """Keep the firmware process on the CPU the simulator runs on.

        The two never run at the same time (lockstep), and a wake-up on the same CPU is a
        plain context switch, where one on the other CPU costs an inter-processor interrupt
        (dear in a virtual machine): measured, a fifth of the wall time of a flight. The
        simulator itself stays free to move (parallel flights must not share a CPU); the
        firmware follows it, checked once per call.
        """
        if not self._follow:
            return
        cpu = _current_cpu()
        if cpu is None or cpu == self._fw_cpu:
            return
        try:
            os.sched_setaffinity(self.firmware.process.pid, {cpu})
        except OSError:  # the process gone, a restricted CPU set: leave it to the kernel
            self._follow = False
            return
        self._fw_cpu = cpu

    def _take_yield(self, y: Yield) -> int:
        """Replay what the firmware did since the last ADVANCE; return when it next runs.

        At each of its transmissions and marks the world and the bus are brought to that
        time, as if the firmware had been woken then: a packet it finished sending is
        executed against the servos' state of that moment. The bytes that arrived by then
        went with the last ADVANCE (no reply can come sooner), and the firmware took them.
        """
        world = self.world
        bus = world.bus
        taken = 0
        for ev in y.events:
            world.advance_to(ev.t_us * 1e-6)
            taken += len(bus.read_until(ev.t_us))
            if isinstance(ev, BusTx):
                self._deliver(ev)
        taken += len(bus.read_until(y.now_us))
        self.stats.bus_rx_bytes += taken
        self.stats.firmware_wakeups += 1 + y.local_wakes
        # Time must move on: a firmware asking for the past is woken a microsecond later.
        return y.wake_us if y.wake_us > y.now_us else y.now_us + 1

    def _deliver(self, tx: BusTx) -> None:
        self.world.bus.write(tx.data, tx.t_us)
        self.stats.bus_tx_packets += 1
        self.stats.bus_tx_bytes += len(tx.data)

    @property
    def firmware_wake_us(self) -> int:
        """When the firmware next wants to run."""
        return self._fw_wake_us

    def advance_to(self, t_us: int) -> None:
        """Run the physics and the firmware until simulated time ``t_us``.

        The firmware runs every wake-up at or before ``t_us``; the first one after it waits
        for the next call (inputs the caller makes at ``t_us`` reach it then).
        """
        self._follow_cpu()
        world = self.world
        bus = world.bus
        server = self._server
        stats = self.stats
        for _ in range(10_000_000):  # bounded; each pass moves time forward
            wake = self._fw_wake_us
            if wake > t_us:
                world.advance_to(t_us * 1e-6)
                return
            world.advance_to(wake * 1e-6)
            rx = bus.read_until(wake)
            stats.bus_rx_bytes += len(rx)
            if self.lookahead:
                view = bus.outlook(wake, t_us + 1, MAX_FUTURE_BYTES)
                quiet = NO_QUIET_US if view.quiet_us is None else view.quiet_us
                server.advance(wake, rx, view.horizon_us, quiet, view.times_us, view.data)
            else:
                server.advance(wake, rx)
            stats.wakeups += 1
            self._fw_wake_us = self._take_yield(server.run_until_yield())
        raise LockstepError("lockstep did not reach the requested time")
