"""``uavarm sim [flight|servos]``: a simulated flight, or the virtual servos on their own.

``uavarm sim [flight] [options]`` flies a scenario and reports the UAV's position and yaw
errors. Modes: the whole stack (native firmware + daemon + world in lockstep, the default)
and ``--physics-only`` (no firmware process: joint goals go straight into the virtual servos'
registers; compensations ``none`` and ``oracle``). Output: a summary table, ``--json`` (the
summary on stdout), ``--out DIR`` (``flight.csv``, every signal at 100 Hz, and
``summary.json``). The flight itself is the library's
(:func:`uavarm.sim.wholestack.run.run_flight`); this module checks the input and reports.

``uavarm sim servos --pty`` serves the virtual XL-320 bus on a pseudo-terminal for any
Dynamixel tool (:mod:`uavarm.sim.servos.serve`); its first line on stdout is the pty's path.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavarm.cliutil import (
    EXIT_FAILED,
    EXIT_OK,
    EXIT_UNAVAILABLE,
    Steps,
    UsageError,
    add_config_option,
    add_flight_stack_option,
    add_json,
    add_log_dir_option,
    add_model_option,
    add_out_option,
    add_payload_options,
    add_profile_option,
    add_seed_option,
    add_verbosity,
    check_input_file,
    check_model_file,
    check_output_dir,
    check_output_file,
    run_guarded,
    verbosity,
)

if TYPE_CHECKING:
    from uavarm.sim.flight.physics_only import FlightResult
    from uavarm.sim.scenario.config import Scenario
    from uavarm.sim.wholestack.run import FlightOptions

# ``uavarm sim --config ...`` is ``uavarm sim flight --config ...`` (uavarm/cli.py).
ACTIONS = ("flight", "servos")
DEFAULT_ACTION = "flight"
COMPENSATIONS = ("none", "mass_only", "thesis", "feedforward", "oracle", "mirrored")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the parts, ``flight`` (the default) and ``servos``, with their options."""
    parser.description = (
        "a simulated flight of the whole stack (PART flight, the default: `uavarm sim "
        "--config ...`), or the virtual XL-320 bus on a pty (PART servos)"
    )
    parts = parser.add_subparsers(dest="sim_part", metavar="PART", required=True)
    flight = parts.add_parser(
        "flight", help="a simulated flight (default); `uavarm sim flight --help`",
        description="Fly a scenario and report the UAV's position and yaw errors.",
    )  # fmt: skip
    add_flight_arguments(flight)
    add_verbosity(flight, suppress=True)
    servos = parts.add_parser(
        "servos", help="the virtual XL-320 bus on a pty; `uavarm sim servos --help`",
        description="Serve virtual XL-320s in real time on a pseudo-terminal.",
    )  # fmt: skip
    add_servos_arguments(servos)
    add_verbosity(servos, suppress=True)


def run(args: argparse.Namespace) -> int:
    """Run the chosen part."""
    if args.sim_part == "servos":
        # Its messages say which part refused (``uavarm sim servos: ...``).
        return run_guarded("sim servos", lambda: run_servos(args), args)
    return run_flight(args)


# ----------------------------------------------------------------------------- flight


def add_flight_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of a simulated flight."""
    from uavarm.sim.wholestack.run import MAVLINK_MODES, MODES

    add_config_option(
        parser, "the scenario to fly ([arm], [uav], [controller], [[maneuver]]...; configs/)",
        required=True,
    )  # fmt: skip
    parser.add_argument("--mode", choices=MODES, default="whole-stack", help="what runs")
    parser.add_argument(
        "--physics-only",
        dest="mode",
        action="store_const",
        const="physics-only",
        help="same as --mode physics-only",
    )
    parser.add_argument("--compensation", choices=COMPENSATIONS, default="none")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds")
    add_seed_option(parser, "every random draw of the flight")
    parser.add_argument(
        "--eval-from", type=float, default=0.0, help="summarise errors from this time (s)"
    )
    add_out_option(parser, "a directory for flight.csv (every signal at 100 Hz) and summary.json")
    add_model_option(parser, "for thesis, mirrored and feedforward")
    add_log_dir_option(parser, "whole stack: a new directory for this flight's log")
    add_profile_option(parser, "default: the scenario's own, px4 unless it says")
    add_payload_options(parser)
    add_flight_stack_option(parser, "whole stack")
    parser.add_argument(
        "--mavlink-mode", choices=MAVLINK_MODES, default="proxy",
        help="with --flight-stack mavlink: proxy the simulated offboard application (default) "
        "or let the daemon hold position itself",
    )  # fmt: skip
    parser.add_argument(
        "--tlog", type=Path, default=None,
        help="with --flight-stack mavlink: record the vehicle's MAVLink traffic (tlog)",
    )  # fmt: skip
    add_json(parser, "the summary")


def _check_paths(args: argparse.Namespace) -> None:
    """Check every file the flight reads or writes before it starts (UsageError if bad)."""
    check_input_file(args.config, "--config")
    if args.model is not None:
        check_model_file(args.model)
    if args.out is not None:
        check_output_dir(args.out, "--out")
    if args.log_dir is not None and args.mode != "physics-only":
        check_output_dir(args.log_dir, "--log-dir", fresh=True)
    if args.flight_stack == "mavlink" and args.mode == "physics-only":
        raise UsageError("--flight-stack mavlink needs the whole stack (not --physics-only)")
    if args.tlog is not None:
        if args.flight_stack != "mavlink":
            raise UsageError("--tlog records MAVLink traffic: it needs --flight-stack mavlink")
        check_output_file(args.tlog, "--tlog", suffixes=(".tlog",))


def _options(args: argparse.Namespace) -> FlightOptions:
    """Return the flight's options as the arguments give them (checked by ``_check``)."""
    from uavarm.sim.wholestack.run import FlightOptions

    return FlightOptions(
        compensation=args.compensation, mode=args.mode, duration_s=args.duration,
        seed=args.seed, eval_from_s=args.eval_from, model_path=args.model,
        log_dir=args.log_dir, profile=args.profile, flight_stack=args.flight_stack,
        mavlink_mode=args.mavlink_mode, tlog=args.tlog, payload_error=args.payload_error,
        payload_source=args.payload_source,
    )  # fmt: skip


def _check(options: FlightOptions, scenario: Scenario) -> None:
    """Refuse values the flight cannot take, naming the flag (UsageError)."""
    from uavarm.sim.flight.physics_only import PHYSICS_ONLY_COMPENSATIONS

    duration = options.duration_s
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UsageError("--duration must be a positive number")
    if options.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {options.seed}")
    duration_s = options.flight_duration_s(scenario)
    eval_from_s = options.eval_from_s
    if not (math.isfinite(eval_from_s) and 0.0 <= eval_from_s < duration_s):
        raise UsageError(
            f"--eval-from must be >= 0 and before the end of the flight ({duration_s:g} s), "
            f"got {eval_from_s:g}"
        )
    if options.mode == "physics-only" and options.compensation not in PHYSICS_ONLY_COMPENSATIONS:
        raise UsageError(
            f"compensation '{options.compensation}' needs the whole stack "
            f"(physics-only offers {', '.join(PHYSICS_ONLY_COMPENSATIONS)})"
        )


def run_flight(args: argparse.Namespace) -> int:
    """Fly; 0 on success, 1 for a move refused in flight, 2 on bad input, 3: no firmware."""
    from uavarm.sim.scenario.config import load_scenario
    from uavarm.sim.wholestack.run import run_flight as fly

    _check_paths(args)
    options = _options(args)
    scenario = options.scenario(load_scenario(args.config))
    _check(options, scenario)
    if options.mode == "physics-only":
        return report(fly(scenario, options), args.out, args.json)
    from uavarm.sim.wholestack.compensation import make_step_factory
    from uavarm.sim.wholestack.firmware_process import native_program

    try:
        make_step_factory(options.compensation, options.model_path)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        native_program()
    except FileNotFoundError as exc:
        print(f"uavarm sim: {exc}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    return report(_fly_with_progress(scenario, options, args), args.out, args.json)


def _fly_with_progress(
    scenario: Scenario, options: FlightOptions, args: argparse.Namespace
) -> FlightResult:
    """Fly the whole stack with a progress bar in simulated seconds."""
    from dataclasses import replace

    from uavarm.sim.wholestack.run import run_flight as fly

    duration_s = options.flight_duration_s(scenario)
    with Steps("sim", verbosity(args)) as steps:
        label = f"{scenario.name}: {options.compensation}, {duration_s:g} s simulated"
        with steps.step(label, total=duration_s) as step:
            shown_s = [0.0]

            def show(t_s: float) -> None:
                if t_s - shown_s[0] >= 0.1:
                    shown_s[0] = t_s
                    step.update(min(t_s, duration_s))

            return fly(scenario, replace(options, progress=show))


def report(result: FlightResult, out: Path | None, as_json: bool) -> int:
    """Write and print a flight's outcome (both modes); 1 when the firmware refused a move."""
    from uavarm.sim.flight.recorder import write_csv

    summary = result.summary_dict()
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "flight.csv", result.series)
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if as_json:
        print(json.dumps(summary))
    else:
        _print_table(summary)
    if result.rejected_moves:
        # The flight did not fly the scenario as written: a failure, not a result.
        which = "; ".join(result.rejected) or "see rejected_moves in --json"
        print(
            f"uavarm sim: {result.rejected_moves} move(s)/command(s) refused in flight: {which}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def _print_table(summary: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    e = summary["errors"]
    table = Table(
        title=(
            f"{summary['scenario']}: {summary['mode']}, compensation {summary['compensation']}, "
            f"seed {summary['seed']}, {summary['duration_s']:.1f} s "
            f"({summary['realtime_factor']:.0f}x real time)"
        )
    )
    table.add_column("axis")
    table.add_column("RMS", justify="right")
    table.add_column("peak", justify="right")
    for axis, unit, scale in (("x_m", "cm", 100.0), ("y_m", "cm", 100.0), ("z_m", "cm", 100.0)):
        table.add_row(
            axis[0],
            f"{e['rms_' + axis] * scale:.2f} {unit}",
            f"{e['peak_' + axis] * scale:.2f} {unit}",
        )
    table.add_row("yaw", f"{e['rms_yaw_deg']:.3f} deg", f"{e['peak_yaw_deg']:.3f} deg")
    Console().print(table)


# ----------------------------------------------------------------------------- servos


def add_servos_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sim servos`` options."""
    from uavarm.sim.servos.serve import DEFAULT_SUPPLY_V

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
        "--supply-v", type=float, default=DEFAULT_SUPPLY_V,
        help=f"servo supply voltage (default {DEFAULT_SUPPLY_V:g} V)",
    )  # fmt: skip
    parser.add_argument(
        "--duration", type=float, default=None, help="stop after this many seconds (default: run)"
    )


def run_servos(args: argparse.Namespace) -> int:
    """Serve the virtual servos on a pty until interrupted (SIGINT, SIGTERM, --duration)."""
    from uavarm.sim.servos import serve

    if not args.pty:
        raise UsageError("only --pty is supported")
    ids = list(args.ids)
    if len(set(ids)) != len(ids):
        raise UsageError("duplicate servo IDs")
    if any(not 0 <= i <= serve.MAX_ID for i in ids):
        raise UsageError(f"servo IDs must be 0..{serve.MAX_ID}")
    delay = args.return_delay_us
    if delay is not None and not 0 <= delay <= serve.MAX_RETURN_DELAY_US:
        raise UsageError(f"--return-delay-us must be 0..{serve.MAX_RETURN_DELAY_US}")
    # Present Voltage holds the supply in 0.1 V steps in one byte.
    if not (math.isfinite(args.supply_v) and 0.0 < args.supply_v <= serve.MAX_SUPPLY_V):
        raise UsageError(
            f"--supply-v must be above 0 and at most {serve.MAX_SUPPLY_V} V, got {args.supply_v:g}"
        )
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0.0):
        raise UsageError(
            f"--duration must be a positive number of seconds, got {args.duration:g}"
        )
    servos = serve.make_servos(ids, delay, args.supply_v)
    return serve.serve_pty(servos, args.duration, lambda path: print(path, flush=True))
