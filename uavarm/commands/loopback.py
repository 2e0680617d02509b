"""``uavarm loopback``: random commands through the host link to the firmware over a noisy wire.

``--sil`` starts the native firmware build on a pseudo-terminal with virtual XL-320s on its
servo bus (``uavarm sim servos --pty``); ``--port DEVICE|auto`` talks to a real board. The run
damages ``--garbage`` of the bytes on the wire (bit flips in frames, garbage between frames,
both directions) and reports what was sent, answered, lost and executed twice (see
:mod:`uavarm.host.loopback`). Exit code 0 when nothing was lost or duplicated and every
answer was the expected one, 1 otherwise (also when it could not run: no handshake, the
firmware refused or stopped answering), 2 for bad options. A terminal shows the commands
sent as a progress bar (``-q``: none).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

from uavarm.cliutil import (
    EXIT_FAILED,
    EXIT_UNAVAILABLE,
    Steps,
    UsageError,
    add_json,
    add_port_option,
    add_seed_option,
    check_positive,
    verbosity,
)

SERVO_PTY = re.compile(r"/dev/\S+")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the loopback's options."""
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument(
        "--sil",
        action="store_true",
        help="start the native firmware (with virtual servos) on a pty",
    )
    add_port_option(target, "a real board instead of --sil")
    parser.add_argument(
        "--no-servos",
        action="store_true",
        help="--sil without virtual servos (motion must then be refused)",
    )
    parser.add_argument("--count", type=int, default=1000, help="commands to send (default 1000)")
    parser.add_argument(
        "--garbage",
        type=float,
        default=0.0,
        metavar="RATE",
        help="fraction of wire bytes damaged, e.g. 0.001 (default 0)",
    )
    add_seed_option(parser, "the commands and the damage")
    parser.add_argument("--window", type=int, default=8, help="commands in flight (1..12)")
    parser.add_argument(
        "--clean-rx",
        action="store_true",
        help="damage host -> firmware only (firmware -> host clean)",
    )
    parser.add_argument(
        "--timeout-ms", type=float, default=20.0, help="command retry timeout (default 20 ms)"
    )
    parser.add_argument("--retries", type=int, default=8, help="retries per command (default 8)")
    parser.add_argument(
        "--heartbeat-timeout-ms",
        type=int,
        default=None,
        help="firmware heartbeat timeout during the run (default: as it is set)",
    )
    parser.add_argument(
        "--link-slack-ms",
        type=float,
        default=None,
        help="host link heartbeat-reply and silence timeouts and clock-jump threshold "
        "(default 250, 300, 200 ms)",
    )
    parser.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the handshake (default 10)",
    )
    add_json(parser)


@contextlib.contextmanager
def sil_target(servos: bool = True) -> Iterator[str]:
    """Start virtual servos and the native firmware on them; yield the host-link path.

    Without servos the firmware's bus is an idle pty: nothing answers, the servo faults
    latch, and motion must be refused.
    """
    from uavarm.sim.wholestack.firmware_process import FirmwareProcess

    if not servos:
        firmware = FirmwareProcess.start(lockstep=False)
        try:
            yield firmware.host_link_path
        finally:
            firmware.stop()
        return
    # -P: the installed uavarm even when run from a checkout, whose uavarm/ would shadow it.
    server = subprocess.Popen(
        [sys.executable, "-P", "-m", "uavarm", "sim", "servos", "--pty"],
        stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        assert server.stdout is not None
        found = SERVO_PTY.search(server.stdout.readline())
        if found is None:
            raise RuntimeError("the virtual servos did not report their pty")
        firmware = FirmwareProcess.start(lockstep=False, servo_port=found.group(0))
        # The servos and the firmware stand in for hardware, which never waits for a CPU: on
        # a busy machine a stalled servo process latches SERVO*_NO_REPLY (5 missed cycles,
        # 12.5 ms). Raise their priority where allowed (root); it is only a help.
        for pid in (server.pid, firmware.process.pid):
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, pid, -5)
        try:
            yield firmware.host_link_path
        finally:
            firmware.stop()
    finally:
        server.terminate()
        try:
            server.wait(timeout=5)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        if server.stdout is not None:
            server.stdout.close()


def _print_table(data: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"loopback on {data['port']} (garbage {data['garbage_rate']:g}, "
                        f"{data['directions']})")  # fmt: skip
    table.add_column("figure")
    table.add_column("value", justify="right")
    keys = ("sent", "acked", "nacked", "lost", "duplicated", "expected_nacks",
            "expected_nacks_received", "unexpected_nacks", "unexpected_acks",
            "wrong_nack_codes", "retries", "fast_resends", "crc_errors", "resyncs", "rtt_ms_p50",
            "rtt_ms_p99", "rtt_ms_max", "mix_s", "commands_per_s")  # fmt: skip
    for key in keys:
        value = data[key]
        table.add_row(key, f"{value:.3g}" if isinstance(value, float) else str(value))
    fw = data["firmware"]
    for key in ("rx_bad_crc", "rx_resyncs", "rx_cobs_error", "rx_too_short", "rx_duplicates"):
        table.add_row(f"firmware {key}", str(fw[key]))
    for key in ("bad_crc", "resyncs"):
        table.add_row(f"host {key}", str(data["host_decoder"][key]))
    console = Console()
    console.print(table)
    for m in data["mismatches"]:
        console.print(f"mismatch: {m['kind']} seq {m['seq']}: expected {m['expected']}, "
                      f"got {m['got']}")  # fmt: skip
    for note in data["notes"]:
        console.print(f"note: {note}")
    if data["aborted"]:
        console.print(f"[red]aborted[/red] after {data['sent']} of {data['count']} commands: "
                      f"{data['aborted']}")  # fmt: skip
    console.print("[green]OK[/green]" if data["ok"] else "[red]FAILED[/red]")


def _run_with_progress(path: str, options: Any, steps: Steps) -> Any:
    """Run the loopback on ``path``, the commands sent so far shown as a bar."""
    from uavarm.host.link.ports import serial_opener
    from uavarm.host.loopback.runner import LoopbackRun, monotonic_us

    with steps.step(f"{options.count} commands", total=options.count) as step:
        runs: list[LoopbackRun] = []
        shown_us = [0]

        def clock() -> int:
            # The run asks for the time all along: a throttled hook into its progress.
            now = monotonic_us()
            if runs and now - shown_us[0] >= 100_000:
                shown_us[0] = now
                step.update(min(runs[0].link.stats().commands, options.count))
            return now

        runs.append(LoopbackRun(serial_opener(path), options, clock))
        return runs[0].run()


def run(args: argparse.Namespace) -> int:
    """Run the loopback and report."""
    from uavarm.host.loopback.runner import LoopbackError, LoopbackOptions

    try:
        options = LoopbackOptions(
            count=args.count, garbage_rate=args.garbage, seed=args.seed, window=args.window,
            corrupt_rx=not args.clean_rx, command_timeout_ms=args.timeout_ms,
            command_retries=args.retries,
            connect_timeout_s=args.connect_timeout,
            heartbeat_timeout_ms=args.heartbeat_timeout_ms,
            link_slack_ms=args.link_slack_ms,
        )  # fmt: skip
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    check_positive(args.connect_timeout, "--connect-timeout")
    if args.sil:
        from uavarm.sim.wholestack.firmware_process import native_program

        try:
            native_program()
        except FileNotFoundError as exc:
            print(f"uavarm loopback: {exc}", file=sys.stderr)
            return EXIT_UNAVAILABLE
    steps = Steps("loopback", verbosity(args))
    try:
        with steps, contextlib.ExitStack() as stack:
            path = args.port
            if args.sil:
                with steps.step("starting the native firmware and virtual servos"):
                    path = stack.enter_context(sil_target(servos=not args.no_servos))
            report = _run_with_progress(path, options, steps)
    except (LoopbackError, RuntimeError) as exc:
        # It ran and failed: no handshake, the firmware refused, it stopped answering.
        print(f"uavarm loopback: {exc}", file=sys.stderr)
        return EXIT_FAILED
    data = report.to_json()
    if args.json:
        json.dump(data, sys.stdout, indent=None, default=str)
        sys.stdout.write("\n")
    else:
        _print_table(data)
    return 0 if report.ok else EXIT_FAILED
