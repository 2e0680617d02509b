"""``uavarm sim servos --pty``: virtual XL-320s served in real time on a pseudo-terminal.

The first line on stdout is the pty's slave path (flushed), so a script or any Dynamixel tool
(DynamixelSDK, Dynamixel Wizard via socat, the native firmware) can open it. Servo dynamics
advance with wall time; bytes are timed as on a 1 Mbps bus but reach the pty as soon as the
bus says they have left the wire (the pty itself has no baud rate). Runs until SIGINT or
SIGTERM; exit code 0.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import select
import signal
import sys
import termios
import time
import tty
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sim servos`` options."""
    parser.add_argument(
        "--pty", action="store_true", help="serve on a new pseudo-terminal (path on line 1)"
    )
    parser.add_argument(
        "--ids",
        type=int,
        nargs="+",
        default=[1, 2],
        metavar="ID",
        help="servo IDs on the bus (default: 1 2)",
    )
    parser.add_argument(
        "--return-delay-us",
        type=int,
        default=None,
        help="initial Return Delay Time in us (even, 0-508; default: the XL-320's 500)",
    )
    parser.add_argument(
        "--supply-v", type=float, default=7.4, help="servo supply voltage (default 7.4 V)"
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="stop after this many seconds (default: run)"
    )


class _Stop:
    """Set by SIGINT/SIGTERM."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


def _make_servos(args: argparse.Namespace) -> list[VirtualXL320] | str:
    ids = list(args.ids)
    if len(set(ids)) != len(ids):
        return "duplicate servo IDs"
    if any(not 0 <= i <= 252 for i in ids):
        return "servo IDs must be 0..252"
    if args.return_delay_us is not None and not 0 <= args.return_delay_us <= 508:
        return "--return-delay-us must be 0..508"
    # Present Voltage holds the supply in 0.1 V steps in one byte.
    if not (math.isfinite(args.supply_v) and 0.0 < args.supply_v <= MAX_SUPPLY_V):
        return f"--supply-v must be above 0 and at most {MAX_SUPPLY_V} V, got {args.supply_v:g}"
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0.0):
        return f"--duration must be a positive number of seconds, got {args.duration:g}"
    params = XL320Params(supply_voltage_v=args.supply_v)
    servos = []
    for servo_id in ids:
        servo = VirtualXL320(servo_id, params)
        if args.return_delay_us is not None:
            servo.table.set(ct.ADDR_RETURN_DELAY, args.return_delay_us // 2)
        servos.append(servo)
    return servos


def run(args: argparse.Namespace) -> int:
    """Serve the virtual servos until interrupted."""
    if not args.pty:
        print("uavarm sim servos: only --pty is supported", file=sys.stderr)
        return 2
    servos = _make_servos(args)
    if isinstance(servos, str):
        print(f"uavarm sim servos: {servos}", file=sys.stderr)
        return 2
    master_fd, slave_fd = os.openpty()
    # Raw slave: no echo or newline translation before a client configures the port. We keep
    # our own slave descriptor open so a client closing the port does not end the session.
    tty.setraw(slave_fd, termios.TCSANOW)
    path = os.ttyname(slave_fd)
    print(path, flush=True)
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        return _serve(master_fd, servos, stop, args.duration)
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


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(prog="uavarm sim servos")
    add_arguments(_parser)
    with contextlib.suppress(KeyboardInterrupt):
        sys.exit(run(_parser.parse_args()))
