"""Virtual XL-320s served in real time on a pseudo-terminal (``uavarm sim servos --pty``).

The pty's slave path is announced first, so a script or any Dynamixel tool (DynamixelSDK,
Dynamixel Wizard via socat, the native firmware) can open it; the command prints it as the
first line on stdout. Servo dynamics advance with wall time; bytes are timed as on a 1 Mbps
bus but reach the pty as soon as the bus says they have left the wire (the pty itself has no
baud rate). Runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import errno
import math
import os
import select
import signal
import termios
import time
import tty
from collections.abc import Callable, Sequence
from types import FrameType

from uavarm.sim.servos import control_table as ct
from uavarm.sim.servos.bus import ServoBus
from uavarm.sim.servos.servo import VirtualXL320
from uavarm.sim.servos.xl320 import XL320Params

# Loop period when idle; the servos' dynamics are stepped at least this often.
_IDLE_PERIOD_S = 0.001
# Longest single dynamics step after a stall of the process (keeps the integrator sane).
_MAX_STEP_S = 0.02
# Highest supply the Present Voltage register can report (255 x 0.1 V).
MAX_SUPPLY_V = 25.5
DEFAULT_SUPPLY_V = 7.4
MAX_ID = 252
# Return Delay Time is one byte of 2 us steps.
MAX_RETURN_DELAY_US = 508


class _Stop:
    """Set by SIGINT/SIGTERM."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


def make_servos(
    ids: Sequence[int], return_delay_us: int | None = None, supply_v: float = DEFAULT_SUPPLY_V
) -> list[VirtualXL320]:
    """Return one virtual XL-320 per id on a bus of that supply.

    ``return_delay_us``: the initial Return Delay Time (None: the XL-320's own default).

    Raises
    ------
    ValueError
        For duplicate ids or ids outside 0..252, a return delay outside 0..508 us, or a
        supply the Present Voltage register cannot hold.
    """
    if len(set(ids)) != len(ids):
        raise ValueError("duplicate servo IDs")
    if any(not 0 <= i <= MAX_ID for i in ids):
        raise ValueError(f"servo IDs must be 0..{MAX_ID}")
    if return_delay_us is not None and not 0 <= return_delay_us <= MAX_RETURN_DELAY_US:
        raise ValueError(f"the return delay must be 0..{MAX_RETURN_DELAY_US} us")
    if not (math.isfinite(supply_v) and 0.0 < supply_v <= MAX_SUPPLY_V):
        raise ValueError(f"the supply must be above 0 and at most {MAX_SUPPLY_V} V")
    params = XL320Params(supply_voltage_v=supply_v)
    servos = []
    for servo_id in ids:
        servo = VirtualXL320(servo_id, params)
        if return_delay_us is not None:
            servo.table.set(ct.ADDR_RETURN_DELAY, return_delay_us // 2)
        servos.append(servo)
    return servos


def serve_pty(
    servos: list[VirtualXL320],
    duration_s: float | None = None,
    announce: Callable[[str], None] | None = None,
) -> int:
    """Serve ``servos`` on a new pseudo-terminal until SIGINT or SIGTERM (or ``duration_s``).

    ``announce`` is given the pty's slave path as soon as it exists (for a client to open);
    returns the exit code, 0.
    """
    master_fd, slave_fd = os.openpty()
    # Raw slave: no echo or newline translation before a client configures the port. We keep
    # our own slave descriptor open so a client closing the port does not end the session.
    tty.setraw(slave_fd, termios.TCSANOW)
    path = os.ttyname(slave_fd)
    if announce is not None:
        announce(path)
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        return _serve(master_fd, servos, stop, duration_s)
    finally:
        os.close(master_fd)
        os.close(slave_fd)


def _serve(
    master_fd: int, servos: list[VirtualXL320], stop: _Stop, duration_s: float | None
) -> int:
    bus = ServoBus(servos)
    t0 = time.monotonic()
    last = t0
    while not stop.requested:
        now = time.monotonic()
        if duration_s is not None and now - t0 >= duration_s:
            break
        dt = min(now - last, _MAX_STEP_S)
        last = now
        for servo in servos:
            servo.step(dt)
        t_us = round((now - t0) * 1e6)
        out = bus.read_until(t_us)
        if out:
            _write_all(master_fd, out)
        wait = _IDLE_PERIOD_S
        nxt = bus.next_event_us()
        if nxt is not None:
            wait = min(wait, max(0.0, (nxt - t_us) * 1e-6))
        try:
            ready, _, _ = select.select([master_fd], [], [], wait)
        except InterruptedError:
            continue
        if ready:
            try:
                data = os.read(master_fd, 4096)
            except OSError as exc:
                if exc.errno == errno.EIO:  # no client has the port open
                    time.sleep(_IDLE_PERIOD_S)
                    continue
                raise
            if data:
                t_rx = round((time.monotonic() - t0) * 1e6)
                # The bytes were on the wire just before they reached us.
                t_start = max(0, t_rx - round(len(data) * bus.byte_time_us))
                bus.write(data, t_start)
    return 0


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            select.select([], [fd], [], 0.01)
            continue
        except OSError as exc:
            if exc.errno == errno.EIO:
                return  # nobody listening: the reply is lost as on a real bus
            raise
        view = view[n:]

