"""``uavarm identify LOG_DIR... --out model.json``: the disturbance model from flight logs.

Reads the logs, identifies the thesis's models (eqs. 42, 46) and the structures chosen on
held-out data, writes the model file, optionally the figures, and prints the fits per axis (a
table, or one JSON object with ``--json``). Bad or too-short logs give a message on stderr
and exit status 2; so does an output path that cannot be written, checked before the work
starts. Progress of the steps is shown on a terminal (``-q``: none).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from uavarm.cliutil import (
    Steps,
    add_json,
    add_out_option,
    check_input_file,
    check_output_dir,
    check_output_file,
    verbosity,
)
from uavarm.host.ident import (
    AXES,
    AxisStructure,
    DisturbanceModel,
    IdentificationError,
    IdentOptions,
    LoadOptions,
    LogDataError,
    SearchSpace,
    SplitPlan,
    identify,
    load_dataset,
    model_to_dict,
    save_model,
)

EXIT_BAD_INPUT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``identify`` options."""
    parser.add_argument("logs", nargs="*", metavar="LOG_DIR", help="flight log directories")
    add_out_option(parser, "the model file to write (JSON; required)", metavar="model.json")
    parser.add_argument(
        "--uav-log", action="append", type=Path, metavar="FILE.ulg|FILE.bin",
        help="the autopilot's own log of the same flight (PX4 ULog or ArduPilot DataFlash), one "
        "per LOG_DIR in order: its state estimate replaces the daemon's, aligned by the "
        "daemon's MAVLink time sync",
    )  # fmt: skip
    parser.add_argument(
        "--uav-only", action="store_true",
        help="only the UAV side: what identification takes from the one --uav-log (no LOG_DIR, "
        "no --out)",
    )  # fmt: skip
    parser.add_argument("--figures", type=Path, metavar="DIR", help="write figures (PNG) here")
    add_json(parser)
    parser.add_argument("--ts", type=float, default=0.01, help="sample period in s (0.01)")
    parser.add_argument(
        "--wrench-source",
        choices=("measured", "planned"),
        default="measured",
        help="which wrench rows of the log drive the model (measured)",
    )
    parser.add_argument("--sg-window", type=int, help="Savitzky-Golay window (samples, odd)")
    parser.add_argument("--sg-order", type=int, default=3, help="Savitzky-Golay order (3)")
    parser.add_argument(
        "--sg-cutoff-hz",
        type=float,
        help="choose the window for this cut-off (default: the measured signal bandwidth)",
    )
    parser.add_argument(
        "--derivatives-from",
        choices=("pos", "vel"),
        default="pos",
        help="acceleration from position (deriv 2, the thesis's way) or velocity (deriv 1)",
    )
    parser.add_argument("--max-delay", type=int, default=10, help="largest input delay tried")
    parser.add_argument("--max-output-lags", type=int, default=3, help="most output lags tried")
    parser.add_argument("--max-input-lags", type=int, default=3, help="most input lags tried")
    parser.add_argument(
        "--refine-top",
        type=int,
        default=12,
        help="candidates refined by output error after the least-squares ranking (12)",
    )
    parser.add_argument("--chunk-s", type=float, default=5.0, help="held-out chunk length (5 s)")
    parser.add_argument(
        "--axes", default=",".join(AXES), help=f"axes to identify ({','.join(AXES)})"
    )
    parser.add_argument("--min-samples", type=int, default=500, help="shortest usable stretch")


def _options(args: argparse.Namespace) -> tuple[LoadOptions, IdentOptions]:
    axes = tuple(a.strip() for a in args.axes.split(",") if a.strip())
    unknown = [a for a in axes if a not in AXES]
    if unknown:
        raise ValueError(f"unknown axis {', '.join(unknown)}; axes: {', '.join(AXES)}")
    load = LoadOptions(ts_s=args.ts, wrench_source=args.wrench_source, min_samples=args.min_samples)
    ident = IdentOptions(
        sg_window=args.sg_window,
        sg_order=args.sg_order,
        sg_cutoff_hz=args.sg_cutoff_hz,
        derivatives_from=args.derivatives_from,
        split=SplitPlan(chunk_s=args.chunk_s),
        space=SearchSpace(
            max_output_lags=args.max_output_lags,
            max_input_lags=args.max_input_lags,
            max_delay=args.max_delay,
            refine_top=args.refine_top,
        ),
        axes=axes,
    )
    return load, ident


def _short(s: AxisStructure) -> str:
    extra = [f for f in s.feedback if f != ("ang_err" if s.axis == "yaw" else "vel_err")]
    tail = "".join(f" +{f}" for f in extra) + (" +bias" if s.bias else "")
    return f"na{s.output_lags} nb{s.input_lags} nk{s.delay}{tail}"


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def _print_table(model: DisturbanceModel, out: Path, figures: list[Path]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    sg = model.sg
    console.print(
        f"[bold]model[/bold] {out}  ts = {model.ts_s} s, Savitzky-Golay window {sg.window} "
        f"({sg.window_s:.2f} s), order {sg.order}, cut-off {sg.cutoff_hz:.2f} Hz "
        f"({sg.chosen_by}); derivatives from {sg.derivatives_from}"
    )
    samples = model.split.get("samples", {})
    console.print(
        f"data: fit {samples.get('fit')}, select {samples.get('select')}, "
        f"test {samples.get('test')} samples"
    )
    table = Table(title="fit % on held-out test data (free run / one step)")
    for col in (
        "axis",
        "selected structure",
        "estimator",
        "selected",
        "thesis shared x/y",
        "thesis own",
        "residual rms",
    ):
        table.add_column(col)
    for axis, am in model.axes.items():
        q = am.quality
        shared = model.thesis.shared_fit.get(axis)
        own = getattr(model.thesis, axis, None) if axis in ("x", "y", "yaw") else None
        own_q = own.quality if own is not None else None
        table.add_row(
            axis,
            _short(am.structure),
            am.estimator,
            f"{_pct(q.free_run_fit_pct)} / {_pct(q.one_step_fit_pct)}" if q else "-",
            f"{_pct(shared.free_run_fit_pct)} / {_pct(shared.one_step_fit_pct)}" if shared else "-",
            f"{_pct(own_q.free_run_fit_pct)} / {_pct(own_q.one_step_fit_pct)}" if own_q else "-",
            f"{q.one_step_residual_rms:.3g}" if q else "-",
        )
    console.print(table)
    if model.thesis.shared_xy is not None:
        p = model.thesis.shared_xy
        console.print(
            f"thesis eq. 42 shared x/y: p1 = {p[0]:.4f}, p2 = {p[1]:.4f}, p3 = {p[2]:.4f}, "
            f"p4 = {p[3]:.4f}"
        )
    if model.thesis.yaw is not None:
        p = model.thesis.yaw.parameters
        console.print(f"thesis eq. 46 yaw: p5 = {p[0]:.4f}, p6 = {p[1]:.4f}, p7 = {p[2]:.4f}")
    if model.q is not None:
        qe = model.q
        console.print(
            f"q = {qe.q_rad_per_mps2:.4f} rad per m/s^2 (1/q = {1.0 / qe.q_rad_per_mps2:.2f}); "
            f"thesis 1/6.35 = {qe.thesis_value:.4f}, physical 1/g = {qe.physical_value:.4f}"
        )
    for axis, why in model.skipped.items():
        console.print(f"[yellow]axis {axis} not identified:[/yellow] {why}")
    for ref in model.logs:
        for note in ref.notes:
            console.print(f"[dim]{ref.path}: {note}[/dim]")
    for f in figures:
        console.print(f"figure: {f}")


def run(args: argparse.Namespace) -> int:
    """Identify, write the model file (and figures), print the fits."""
    if args.uav_only:
        return _uav_only(args)
    if args.out is None or not args.logs:
        print("uavarm identify: give LOG_DIR... and --out model.json (or --uav-only "
              "--uav-log FILE)", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    uav_logs = args.uav_log or None
    if uav_logs is not None:
        if len(uav_logs) != len(args.logs):
            print(f"uavarm identify: {len(uav_logs)} --uav-log for {len(args.logs)} LOG_DIR: "
                  "give one per flight, in the same order", file=sys.stderr)  # fmt: skip
            return EXIT_BAD_INPUT
        for f in uav_logs:
            check_input_file(f, "--uav-log")
    # Every output is checked before the work: identification takes minutes.
    check_output_file(args.out, "--out")
    if args.figures is not None:
        check_output_dir(args.figures, "--figures")
    steps = Steps("identify", verbosity(args))
    with steps:
        try:
            load_opts, ident_opts = _options(args)
            with steps.step(f"reading {len(args.logs)} log(s)"):
                dataset = load_dataset(args.logs, load_opts, uav_logs)
            with steps.step(f"identifying ({', '.join(ident_opts.axes)})"):
                result = identify(dataset, ident_opts)
        except (LogDataError, IdentificationError, ValueError) as exc:
            print(f"uavarm identify: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        model = result.model
        out = save_model(model, args.out)
        figures: list[Path] = []
        if args.figures is not None:
            from uavarm.host.ident.figures import plot_all

            with steps.step("figures"):
                figures = plot_all(result, args.figures)
    if args.json:
        content: dict[str, Any] = model_to_dict(model)
        content["model_file"] = str(out)
        content["figures"] = [str(f) for f in figures]
        print(json.dumps(content, allow_nan=False))
    else:
        _print_table(model, out, figures)
    return 0


def _uav_only(args: argparse.Namespace) -> int:
    """Print what identification takes from one autopilot log (``--uav-only``)."""
    from uavarm.host.ident.autopilot_side import load_autopilot_log, uav_side

    if args.logs or not args.uav_log or len(args.uav_log) != 1 or args.out is not None:
        print("uavarm identify: --uav-only takes exactly one --uav-log FILE, no LOG_DIR and no "
              "--out", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    check_input_file(args.uav_log[0], "--uav-log")
    try:
        side = uav_side(load_autopilot_log(args.uav_log[0]), min_s=args.min_samples * args.ts)
    except LogDataError as exc:
        print(f"uavarm identify: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        print(json.dumps(side.to_dict(), allow_nan=False))
        return 0
    armed = "-" if side.armed_fraction is None else f"{100 * side.armed_fraction:.0f} %"
    print(f"UAV side   {side.path} ({side.format}, {side.autopilot}), {side.duration_s:.1f} s")
    for name, n in side.samples.items():
        print(f"  {name:<10} {n:>7} samples  {side.rates_hz[name]:7.1f} Hz")
    print(f"  reference  {'logged' if side.reference else 'not logged (from the daemon log)'}")
    print(f"  armed      {armed}")
    print(f"  stretches  {side.stretches} usable, longest {side.longest_s:.1f} s")
    print(f"verdict    {side.verdict}")
    return 0
