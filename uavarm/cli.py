"""The ``uavarm`` command line: a thin shell that dispatches to one module per subcommand.

Each subcommand lives in ``uavarm.commands.<name>`` and provides
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only when
their subcommand runs, so a slow import (pymunk, matplotlib) never slows ``--help``. A
command with actions (``uavarm arm fk``) adds them as sub-parsers; one whose module names a
``DEFAULT_ACTION`` runs it when none is given (``uavarm sim`` is ``uavarm sim flight``).

Every subcommand takes ``-v/--verbose`` and ``-q/--quiet``; bad input (a
:class:`uavarm.cliutil.UsageError`, a :class:`uavarm.config.ConfigError`, an ``OSError`` about
a path the user gave) ends in one line on stderr and exit code 2 (docs/cli.md).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

from uavarm import __version__
from uavarm.cliutil import EXIT_FAILED, EXIT_UNAVAILABLE, EXIT_USAGE, common_parser, run_guarded


@dataclass(frozen=True)
class Subcommand:
    """One CLI subcommand and the one-line help shown by ``uavarm --help``."""

    name: str
    summary: str


SUBCOMMANDS: tuple[Subcommand, ...] = (
    Subcommand("sim", "simulated flight of the whole stack (or its parts: 'sim servos --pty')"),
    Subcommand("compare", "compare compensation methods on the same maneuvers and seeds"),
    Subcommand("identify", "identify the disturbance model from flight logs"),
    Subcommand("daemon", "run the host daemon (serial link, prediction, correction)"),
    Subcommand("flash", "upload a firmware image through the ROBOTIS bootloader"),
    Subcommand("monitor", "live terminal view of link health, joints, wrench, correction"),
    Subcommand("loopback", "protocol loopback test against the firmware (--sil or a port)"),
    Subcommand("arm", "arm kinematics and wrench (fk, ik, wrench); through a running daemon: "
               "move, stop, torque, clear-faults, status"),
    Subcommand("bench", "benchmarks: simulator speed, daemon latency, firmware budget"),
    Subcommand("limits", "sweep payload, joint speed and noise to find accuracy limits"),
    Subcommand("log", "flight logs: info, plot"),
)


def _load(name: str) -> ModuleType | None:
    try:
        return importlib.import_module(f"uavarm.commands.{name}")
    except ModuleNotFoundError as exc:
        if exc.name == f"uavarm.commands.{name}":
            return None
        raise


def build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    """Build the parser; only the subcommand named in ``argv`` gets its full options."""
    parser = argparse.ArgumentParser(
        prog="uavarm",
        description="Firmware link, disturbance compensation and simulation for a UAV-borne arm.",
    )
    parser.add_argument("--version", action="version", version=f"uavarm {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = next((a for a in argv if not a.startswith("-")), None)
    common = common_parser()
    for sub in SUBCOMMANDS:
        sp = subparsers.add_parser(
            sub.name, help=sub.summary, description=sub.summary, parents=[common]
        )
        if sub.name == wanted:
            module = _load(sub.name)
            if module is not None:
                module.add_arguments(sp)
            sp.set_defaults(_module=module)
    return parser


def with_default_action(argv: Sequence[str]) -> list[str]:
    """Insert a command's default action when none is named (``uavarm sim --config X``).

    A command module with actions may name one ``DEFAULT_ACTION`` among its ``ACTIONS``;
    ``uavarm sim --config X`` is then ``uavarm sim flight --config X``. A lone ``-h`` or
    ``--help`` after the command still shows the command's own help (its actions).
    """
    args = list(argv)
    if not args or not any(sub.name == args[0] for sub in SUBCOMMANDS):
        return args
    module = _load(args[0])
    default = getattr(module, "DEFAULT_ACTION", None)
    if default is None:
        return args
    rest = args[1:]
    if rest in (["-h"], ["--help"]) or (rest and rest[0] in getattr(module, "ACTIONS", ())):
        return args
    return [args[0], default, *rest]


def _main(argv: Sequence[str] | None) -> int:
    args_list = with_default_action(sys.argv[1:] if argv is None else argv)
    parser = build_parser(args_list)
    args = parser.parse_args(args_list)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    module = getattr(args, "_module", None)
    if module is None:
        print(f"uavarm {args.command}: not implemented yet", file=sys.stderr)
        return EXIT_UNAVAILABLE
    return run_guarded(args.command, lambda: int(module.run(args)), args, parser)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``uavarm`` console script; returns the process exit code.

    A reader that closes the pipe early (``uavarm ... | head``) ends the command quietly.
    """
    try:
        return _main(argv)
    except BrokenPipeError:
        # Further writes to stdout would fail again at exit: point it at /dev/null.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
