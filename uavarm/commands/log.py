"""``uavarm log info|plot LOG``: what a flight log holds, and a figure of it.

``LOG`` is the daemon's flight log directory, a PX4 ULog (pyulog) or an ArduPilot DataFlash
log (pymavlink's DFReader), told apart by their first bytes. An autopilot log shows its UAV
state in the project's frames (ENU / FLU) and its topics; its figure has the UAV panels.
A path that is none of these, or an image path that cannot be written, is an input error
(exit status 2, one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavarm.cliutil import (
    EXIT_USAGE,
    add_json,
    add_out_option,
    add_verbosity,
    check_output_file,
    print_json,
    verbosity,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``info`` and ``plot`` with their options."""
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="streams, rows, duration, rates, events")
    info.add_argument("log", type=Path, help="flight log directory, PX4 .ulg or ArduPilot .bin")
    add_json(info, "the summary")
    add_verbosity(info, suppress=True)
    plot = sub.add_parser("plot", help="plot position, attitude, wrench, joints, correction")
    plot.add_argument("log", type=Path, help="flight log directory, PX4 .ulg or ArduPilot .bin")
    add_out_option(
        plot, "the image file, its type from the name: .png, .pdf, .svg...",
        metavar="FILE", default_text="LOG/log.png; for an autopilot log NAME.png in the "
        "current directory",
    )  # fmt: skip
    add_verbosity(plot, suppress=True)


def _image_suffixes() -> tuple[str, ...]:
    from matplotlib.figure import Figure

    return tuple(f".{ext}" for ext in Figure().canvas.get_supported_filetypes())


def run(args: argparse.Namespace) -> int:
    """Run the chosen action; 2 with a message when the log cannot be read."""
    from uavarm.host.log.autopilot import AutopilotLogError, detect_format
    from uavarm.host.log.reader import LogReadError, read_log

    try:
        kind = detect_format(args.log) if Path(args.log).exists() else "flight_log"
        if kind != "flight_log":
            return _autopilot(args)
        log = read_log(args.log)
    except (LogReadError, AutopilotLogError) as exc:
        print(f"uavarm log: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.log_command == "info":
        from uavarm.host.log.summary import format_summary, summarize, summary_dict

        summary = summarize(log)
        if args.json:
            print_json(summary_dict(summary))
        else:
            print(format_summary(summary))
        return 0
    out = args.out if args.out is not None else Path(args.log) / "log.png"
    check_output_file(out, "--out", suffixes=_image_suffixes())
    from uavarm.host.log.plot import plot_log

    written = plot_log(log, out)
    if not verbosity(args).quiet:
        print(f"wrote {written}")
    return 0


def _autopilot(args: argparse.Namespace) -> int:
    """``info`` or ``plot`` of a PX4 ULog or an ArduPilot DataFlash log."""
    from uavarm.host.log.autopilot import (
        as_flight_log,
        autopilot_summary_dict,
        format_autopilot_summary,
        read_autopilot_log,
    )

    ap = read_autopilot_log(args.log)
    if args.log_command == "info":
        if args.json:
            print_json(autopilot_summary_dict(ap))
        else:
            print(format_autopilot_summary(ap))
        return 0
    out = args.out if args.out is not None else Path(Path(args.log).stem + ".png")
    check_output_file(out, "--out", suffixes=_image_suffixes())
    from uavarm.host.log.plot import plot_log

    written = plot_log(as_flight_log(ap), out)
    if not verbosity(args).quiet:
        print(f"wrote {written}")
    return 0
