"""``uavarm monitor``: a live terminal view of link health, joints, wrench and correction.

``--port`` opens the firmware link itself (the daemon must not be running on that port);
``--log`` follows a running daemon's flight log instead, which also shows its correction.
``--once`` prints one snapshot and exits (``--json``: as one JSON object). A log path that
is not a flight log and a bad ``--hz``/``--wait`` are input errors (exit status 2).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavarm.cliutil import (
    EXIT_REFUSED,
    UsageError,
    add_json,
    add_port_option,
    check_positive,
    print_json,
)

if TYPE_CHECKING:
    from uavarm.host.daemon.monitor import MonitorView


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the monitor's options."""
    src = parser.add_mutually_exclusive_group()
    add_port_option(src, "talk to the firmware directly (no daemon may have the port open)")
    src.add_argument(
        "--log", type=Path, default=None, help="flight log (or log directory) of a running daemon"
    )
    parser.add_argument("--once", action="store_true", help="print one snapshot and exit")
    parser.add_argument(
        "--wait", type=float, default=2.0, help="--once: seconds to wait for telemetry"
    )
    parser.add_argument("--hz", type=float, default=5.0, help="screen refreshes per second")
    add_json(parser, "the --once snapshot")


def view_json(view: MonitorView) -> dict[str, Any]:
    """Return a snapshot as JSON-ready data (``--once --json``), labelled as on the screen."""
    joint_keys = ("joint", "measured_deg", "planned_deg", "rate_deg_s", "load")

    def rows(keys: tuple[str, ...], table: tuple[tuple[str, ...], ...]) -> list[dict[str, str]]:
        return [{k: v.strip() for k, v in zip(keys, row, strict=False)} for row in table]

    return {
        "source": view.source,
        "link_state": view.link_state,
        "telemetry_age_ms": view.telemetry_age_ms,
        "link": dict(view.link),
        "joints": rows(joint_keys, view.joints),
        "wrench": rows(("quantity", "measured", "planned"), view.wrench),
        "correction": dict(view.correction),
        "events": rows(("t_s", "kind", "text"), view.events),
    }


def _show(args: argparse.Namespace, view: MonitorView) -> None:
    from rich.console import Console

    from uavarm.host.daemon.monitor import render

    if args.json:
        print_json(view_json(view))
    else:
        Console().print(render(view))


def _newest_flight(path: Path) -> Path | None:
    if (path / "meta.json").is_file():
        return path
    flights = sorted(
        (p for p in path.glob("*/meta.json")), key=lambda p: p.stat().st_mtime, reverse=True
    )
    return flights[0].parent if flights else None


def _now_us() -> int:
    return time.monotonic_ns() // 1000


def _run_log(args: argparse.Namespace) -> int:
    from rich.live import Live
    from rich.panel import Panel

    from uavarm.host.daemon.monitor import render, view_from_tail
    from uavarm.host.log.reader import LogReadError, check_log_dir
    from uavarm.host.log.tail import LogTail

    if not args.log.is_dir():
        raise UsageError(f"--log {args.log}: not a directory (a flight log or a log directory)")
    flight = _newest_flight(args.log)
    if flight is None:
        raise UsageError(f"--log {args.log}: no flight log in it (no meta.json)")
    try:
        check_log_dir(flight)
    except LogReadError as exc:
        raise UsageError(f"--log {args.log}: {exc}") from None
    tail = LogTail(flight)
    events: deque[tuple[str, str, str]] = deque(maxlen=20)

    def view() -> Panel:
        events.extend(tail.poll().events)
        return render(view_from_tail(tail, list(events), _now_us()))

    if args.once:
        events.extend(tail.poll().events)
        _show(args, view_from_tail(tail, list(events), _now_us()))
        return 0
    with Live(view(), refresh_per_second=args.hz) as live:
        try:
            while True:
                time.sleep(1.0 / args.hz)
                live.update(view())
        except KeyboardInterrupt:
            return 0


def _run_port(args: argparse.Namespace) -> int:
    from rich.live import Live

    from uavarm.host.daemon.monitor import render, view_from_link
    from uavarm.host.daemon.telemetry import TelemetryStore
    from uavarm.host.link.ports import serial_opener
    from uavarm.host.link.session import Link, LinkEvent, SchemaMismatchError
    from uavarm.host.link.transport import PortBusyError

    link = Link(serial_opener(args.port))
    store = TelemetryStore()
    events: deque[LinkEvent] = deque(maxlen=20)

    def pump(until_us: int) -> None:
        while _now_us() < until_us:
            result = link.poll(_now_us())
            if isinstance(link.open_error, PortBusyError):
                raise link.open_error  # another program (the daemon) holds the port
            events.extend(result.events)
            for r in result.received:
                store.add(r)
            link.wait_readable(0.005)

    try:
        if args.once:
            deadline = _now_us() + round(args.wait * 1e6)
            while _now_us() < deadline and not (link.is_up and store.wrench and store.joint):
                pump(_now_us() + 20_000)
            _show(args, view_from_link(link, store, list(events), _now_us()))
            if not link.is_up:
                why = events[-1].text if events else "no answer"
                print(f"uavarm monitor: link not up after {args.wait} s: {why}", file=sys.stderr)
                return 1
            return 0
        with Live(
            render(view_from_link(link, store, [], _now_us())), refresh_per_second=args.hz
        ) as live:
            try:
                while True:
                    pump(_now_us() + round(1e6 / args.hz))
                    live.update(render(view_from_link(link, store, list(events), _now_us())))
            except KeyboardInterrupt:
                return 0
    except SchemaMismatchError as exc:
        print(f"uavarm monitor: refusing to operate: {exc}", file=sys.stderr)
        return EXIT_REFUSED  # as the daemon: the firmware speaks another protocol
    except PortBusyError as exc:
        print(f"uavarm monitor: {exc}", file=sys.stderr)
        return 1
    finally:
        link.close()


def run(args: argparse.Namespace) -> int:
    """Show the view (live, or once)."""
    check_positive(args.hz, "--hz")
    if not (math.isfinite(args.wait) and args.wait >= 0.0):
        raise UsageError(f"--wait must be a number >= 0, got {args.wait:g}")
    if args.json and not args.once:
        raise UsageError("--json needs --once (the live view is for a terminal)")
    if args.log is not None:
        return _run_log(args)
    if args.port is None:
        args.port = "auto"
    return _run_port(args)
