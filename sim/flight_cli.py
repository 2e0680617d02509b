"""``uavarm sim [flight]``: fly a scenario and report the UAV's position and yaw errors.

Modes: ``--physics-only`` (no firmware process: joint goals go straight into the virtual
servos' registers; compensations ``none`` and ``oracle``) and the whole stack (firmware +
daemon in lockstep; provided by ``uavarm.sim.wholestack.flight`` when present). Output: a
summary table, ``--json`` (the summary on stdout), ``--out DIR`` (``flight.csv``, every
signal at 100 Hz, and ``summary.json``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from uavarm.cliutil import (
    EXIT_UNAVAILABLE,
    Steps,
    UsageError,
    Verbosity,
    check_input_file,
    check_model_file,
    check_output_dir,
    check_output_file,
    verbosity,
)
from uavarm.config import ConfigError
from uavarm.sim.config import Scenario, load_scenario, validate_scenario
from uavarm.sim.params import PROFILES
from uavarm.sim.physics_only import PHYSICS_ONLY_COMPENSATIONS, FlightResult, run_physics_only
from uavarm.sim.recorder import write_csv

COMPENSATIONS = ("none", "thesis", "feedforward", "oracle", "mirrored")
MODES = ("whole-stack", "physics-only")
# The whole-stack runner (the lead's) exposes run_flight(scenario, args) -> FlightResult.
WHOLE_STACK_MODULE = "uavarm.sim.wholestack.flight"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of a simulated flight."""
    parser.add_argument("--config", required=True, help="scenario TOML file (see configs/)")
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
    parser.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    parser.add_argument(
        "--eval-from", type=float, default=0.0, help="summarise errors from this time (s)"
    )
    parser.add_argument("--out", type=Path, default=None, help="write flight.csv + summary.json")
    parser.add_argument(
        "--model", type=Path, default=None,
        help="identified model (uavarm identify) for thesis, mirrored and feedforward",
    )
    parser.add_argument(
        "--log-dir", type=Path, default=None,
        help="whole stack: keep the daemon's flight log here (input for uavarm identify)",
    )
    parser.add_argument(
        "--profile", choices=PROFILES, default=None,
        help="flight-controller profile (default: the scenario's own, px4 unless it says)",
    )  # fmt: skip
    parser.add_argument(
        "--flight-stack", choices=("sim", "mavlink"), default="sim",
        help="whole stack: the in-process adder (sim, default) or MAVLink over loopback UDP "
        "(the vehicle as a PX4 / ArduPilot endpoint, the daemon's MAVLink adapter)",
    )  # fmt: skip
    parser.add_argument(
        "--mavlink-mode", choices=("proxy", "hold"), default="proxy",
        help="with --flight-stack mavlink: proxy the simulated offboard application (default) "
        "or let the daemon hold position itself",
    )  # fmt: skip
    parser.add_argument(
        "--tlog", type=Path, default=None,
        help="with --flight-stack mavlink: record the vehicle's MAVLink traffic (tlog)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    """Fly; 0 on success, 1 for a move refused in flight, 2 on bad input, 3: no whole stack."""
    _check_paths(args)
    try:
        scenario = load_scenario(args.config)
        if args.profile is not None and args.profile != scenario.controller.profile:
            controller = replace(scenario.controller, profile=args.profile)
            scenario = replace(scenario, controller=controller)
            validate_scenario(scenario)
    except ConfigError as exc:
        print(f"uavarm sim: {exc}", file=sys.stderr)
        return 2
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        print("uavarm sim: --duration must be a positive number", file=sys.stderr)
        return 2
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    duration_s = scenario.duration_s if args.duration is None else args.duration
    if not (math.isfinite(args.eval_from) and 0.0 <= args.eval_from < duration_s):
        raise UsageError(
            f"--eval-from must be >= 0 and before the end of the flight ({duration_s:g} s), "
            f"got {args.eval_from:g}"
        )
    if args.mode == "physics-only":
        if args.compensation not in PHYSICS_ONLY_COMPENSATIONS:
            print(
                f"uavarm sim: compensation '{args.compensation}' needs the whole stack "
                f"(physics-only offers {', '.join(PHYSICS_ONLY_COMPENSATIONS)})",
                file=sys.stderr,
            )
            return 2
        result = run_physics_only(
            scenario, args.duration, args.seed, args.compensation, args.eval_from
        )
    else:
        try:
            module = importlib.import_module(WHOLE_STACK_MODULE)
        except ModuleNotFoundError as exc:
            if exc.name is not None and WHOLE_STACK_MODULE.startswith(exc.name):
                print(
                    "uavarm sim: the whole-stack mode is not available yet; use --physics-only",
                    file=sys.stderr,
                )
                return EXIT_UNAVAILABLE
            raise
        from uavarm.sim.wholestack.compensation import make_step_factory
        from uavarm.sim.wholestack.firmware_process import native_program

        try:
            factory = make_step_factory(args.compensation, args.model)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        try:
            native_program()
        except FileNotFoundError as exc:
            print(f"uavarm sim: {exc}", file=sys.stderr)
            return EXIT_UNAVAILABLE
        result = _fly_whole_stack(module, factory, scenario, args, verbosity(args))
    return report(result, args.out, args.json)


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


def _fly_whole_stack(
    module: Any, factory: Any, scenario: Scenario, args: argparse.Namespace, level: Verbosity
) -> FlightResult:
    """Fly with the firmware and the daemon in lockstep, with progress in simulated seconds."""
    duration_s = scenario.duration_s if args.duration is None else args.duration
    with Steps("sim", level) as steps:
        label = f"{scenario.name}: {args.compensation}, {duration_s:g} s simulated"
        with steps.step(label, total=duration_s) as step:
            shown_s = [0.0]

            def show(world: Any) -> None:
                if world.t_s - shown_s[0] >= 0.1:
                    shown_s[0] = world.t_s
                    step.update(min(world.t_s, duration_s))

            def observed(world: Any, sc: Scenario) -> Any:
                world.on_control(show)
                return factory(world, sc)

            result: FlightResult = module.fly(
                scenario, duration_s=args.duration, seed=args.seed,
                compensation=args.compensation, eval_from_s=args.eval_from,
                step_factory=observed, log_dir=args.log_dir,
                flight_stack=args.flight_stack, mavlink_mode=args.mavlink_mode,
                tlog=args.tlog,
            )  # fmt: skip
    return result


def report(result: FlightResult, out: Path | None, as_json: bool) -> int:
    """Write and print a flight's outcome (shared by both modes)."""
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
        return 1
    return 0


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
