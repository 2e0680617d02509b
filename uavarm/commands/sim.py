"""``uavarm sim``: a simulated flight, or one part of the simulator on its own.

``uavarm sim [options]`` flies the whole stack; ``uavarm sim servos --pty`` serves the virtual
XL-320 bus on a pseudo-terminal for any Dynamixel tool.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from uavarm.cliutil import EXIT_UNAVAILABLE, add_verbosity, run_guarded

# Part name -> module providing add_arguments(parser) and run(args) -> int.
_PARTS = {
    "servos": "uavarm.sim.servos.serve",
    "flight": "uavarm.sim.flight_cli",
}


def run_argv(argv: list[str]) -> int:
    """Run ``uavarm sim [PART] [options]``; PART defaults to ``flight``."""
    part = argv[0] if argv and argv[0] in _PARTS else "flight"
    rest = argv[1:] if argv and argv[0] in _PARTS else argv
    if argv and argv[0] in ("-h", "--help") and len(argv) == 1:
        print("usage: uavarm sim [flight|servos] [options]\n\n"
              "  flight  a simulated flight (default); `uavarm sim flight --help`\n"
              "  servos  the virtual XL-320 bus on a pty; `uavarm sim servos --help`\n\n"
              "both take -v/--verbose and -q/--quiet (docs/cli.md)")
        return 0
    wanted = _PARTS[part]
    try:
        module = importlib.import_module(wanted)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (wanted == exc.name or wanted.startswith(exc.name + ".")):
            print(f"uavarm sim {part}: not implemented yet", file=sys.stderr)
            return EXIT_UNAVAILABLE
        raise
    parser = argparse.ArgumentParser(prog=f"uavarm sim {part}")
    module.add_arguments(parser)
    add_verbosity(parser)
    args = parser.parse_args(rest)
    command = "sim" if part == "flight" else f"sim {part}"
    return run_guarded(command, lambda: int(module.run(args)), args, parser)
