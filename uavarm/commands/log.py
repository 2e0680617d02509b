"""``uavarm log info|plot LOG``: what a flight log holds, and a figure of it.

A path that is not a readable flight log, or an image path that cannot be written, is an
input error (exit status 2, one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavarm.cliutil import (
    EXIT_USAGE,
    add_json,
    add_verbosity,
    check_output_file,
    print_json,
    verbosity,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``info`` and ``plot`` with their options."""
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="streams, rows, duration, rates, events")
    info.add_argument("log", type=Path, help="flight log directory")
    add_json(info, "the summary")
    add_verbosity(info, suppress=True)
    plot = sub.add_parser("plot", help="plot position, attitude, wrench, joints, correction")
    plot.add_argument("log", type=Path, help="flight log directory")
    plot.add_argument(
        "--out", type=Path, default=None,
        help="image file, its type from the name: .png, .pdf, .svg... (default LOG/log.png)",
    )  # fmt: skip
    add_verbosity(plot, suppress=True)


def _image_suffixes() -> tuple[str, ...]:
    from matplotlib.figure import Figure

    return tuple(f".{ext}" for ext in Figure().canvas.get_supported_filetypes())


def run(args: argparse.Namespace) -> int:
    """Run the chosen action; 2 with a message when the log cannot be read."""
    from uavarm.host.log.reader import LogReadError, read_log

    try:
        log = read_log(args.log)
    except LogReadError as exc:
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
