"""``uavarm compare``: compensation methods on the same maneuvers and seeds, side by side.

Runs every scenario (default: the thesis's x swing, its joint-1 sweep for yaw and y, and a
combined move) with each method on the same seeds in the whole-stack simulation, and prints
the UAV's RMS and peak error per axis, the settling time, the end-effector error in the world
frame and the change against ``none`` (rich tables, or one JSON object with ``--json``).
Unless ``--model`` is given, the model comes from random-excitation identification flights on
seeds disjoint from the evaluation seeds. Finished runs are cached (``--cache``) and reused.
``--out DIR`` writes ``compare.json`` and one error-over-time figure per scenario.
``--payload-error FRACTION`` tells the firmware (1 + FRACTION) of every true payload and
``--payload-source`` switches its online payload estimate on (every scenario; the identification
flights stay as they are).
``--profile`` flies every scenario with that flight-controller profile (px4, ardupilot, stiff;
default: each scenario's own, px4 unless the file says otherwise); ``--profile all`` flies
each profile with a model identified from its own flights and prints one block per profile
(``--json``: ``{"profiles": {name: the comparison}}``). Every table says its profile.

Exit status: 0 all ran; 1 some run failed; 2 bad input; 3 a requested method is not
available here (the rest ran and are reported).
"""

from __future__ import annotations

import argparse
import json
import sys

from rich.console import Console
from rich.markup import escape

from uavarm.cliutil import (
    Verbosity,
    add_config_option,
    add_experiment_options,
    add_flight_stack_option,
    add_json,
    add_model_option,
    add_out_option,
    add_payload_options,
    add_profile_option,
    add_seeds_option,
    check_input_file,
    check_model_file,
    check_output_dir,
    verbosity,
)
from uavarm.config import ConfigError
from uavarm.sim.experiments.cache import RunCache, code_version
from uavarm.sim.experiments.compare import (
    DEFAULT_SCENARIOS,
    DEFAULT_SEEDS,
    CompareResult,
    collect,
    compare_specs,
    definitions,
    eval_seeds,
    load_scenarios,
)
from uavarm.sim.experiments.identification import (
    ModelInfo,
    ModelUnavailable,
    given_model,
    identify_model,
)
from uavarm.sim.experiments.methods import MODEL_FREE, MethodSpec, availability, parse_methods
from uavarm.sim.experiments.outputs import write_compare_figures, write_json
from uavarm.sim.experiments.pool import PoolOptions, run_all
from uavarm.sim.experiments.runs import RunOutcome, group_failures
from uavarm.sim.experiments.tables import rich_tables
from uavarm.sim.flight.physics_only import PHYSICS_ONLY_COMPENSATIONS
from uavarm.sim.scenario.config import (
    Scenario,
    with_payload_error,
    with_payload_source,
    with_profile,
)
from uavarm.sim.scenario.params import PROFILES

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_UNAVAILABLE = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``compare`` options."""
    defaults = ", ".join(p.name for p in DEFAULT_SCENARIOS)
    add_config_option(
        parser, f"a scenario to fly (repeatable; default: {defaults})", repeatable=True
    )
    add_seeds_option(parser, DEFAULT_SEEDS, str(DEFAULT_SEEDS))
    add_model_option(parser, "skips identification")
    add_experiment_options(parser)
    add_json(parser)
    add_out_option(parser, "a directory for compare.json and the error-over-time figures")
    parser.add_argument(
        "--physics-only",
        action="store_true",
        help="no firmware or daemon (methods none and oracle only; fast)",
    )
    add_profile_option(
        parser, "default: each scenario's own, px4 unless it says otherwise; all: one block "
        "per profile, each with its own identified model", allow_all=True,
    )  # fmt: skip
    add_flight_stack_option(parser, "mavlink proxies the simulated offboard application")
    add_payload_options(parser)


def _model(
    args: argparse.Namespace,
    methods: tuple[MethodSpec, ...],
    cache: RunCache,
    cv: str,
    pool: PoolOptions,
    err: Console,
    profile: str | None = None,
) -> tuple[ModelInfo | None, str]:
    """Return the model and, when there is none, why."""
    if args.model is not None:
        return given_model(args.model), ""
    if args.physics_only or all(m.method in MODEL_FREE for m in methods):
        return None, "no model needed"
    try:
        model = identify_model(
            cache, cv, pool, err, flights=args.ident_flights, profile=profile
        )
        return model, ""
    except ModelUnavailable as exc:
        return None, str(exc)


def describe_run(out: RunOutcome) -> str:
    """Return the one line ``-v`` prints per finished run."""
    s = out.spec
    state = "ok" if out.ok else f"failed: {out.error}"
    where = "from the cache" if out.cached else f"{out.wall_s:.1f} s"
    return f"{s.scenario.name} {s.method.name} seed {s.seed}: {state} ({where})"


def _print(result: CompareResult, console: Console) -> None:
    title = f"profile {result.profile}: all scenarios ({len(result.seeds)} seeds)"
    for t in rich_tables(title, result.methods):
        console.print(t)
    if len(result.scenarios) > 1:
        for name, per in result.scenarios.items():
            for t in rich_tables(f"profile {result.profile}: {name}", per):
                console.print(t)
    if result.model is not None:
        fits = ", ".join(
            f"{a} {v.get('free_run_fit_pct', float('nan')):.0f} %"
            for a, v in result.model.fits.items() if isinstance(v, dict) and "structure" in v
        )  # fmt: skip
        console.print(
            f"model: {result.model.path} ({result.model.source}); held-out free-run fit {fits}"
        )
    for k, v in definitions().items():
        console.print(f"[dim]{k}: {escape(v)}[/dim]")
    for name, why in result.unavailable.items():
        console.print(f"[yellow]{name} not run:[/yellow] {why}")
    for g in group_failures(result.failed):
        console.print(f"[red]failed:[/red] {escape(g.describe())}")


def run(args: argparse.Namespace) -> int:
    """Run the comparison and report it."""
    err = Console(stderr=True)
    level = verbosity(args)
    try:
        methods = parse_methods(args.methods)
        seeds = eval_seeds(args.seeds)
        if args.jobs < 0 or args.ident_flights < 1:
            raise ValueError("--jobs must be >= 0 and --ident-flights >= 1")
        if args.physics_only and args.flight_stack == "mavlink":
            raise ValueError("--flight-stack mavlink needs the whole stack (not --physics-only)")
        for config in args.config or ():
            check_input_file(config, "--config")
        scenarios = tuple(
            with_payload_source(with_payload_error(s, args.payload_error), args.payload_source)
            for s in load_scenarios(args.config or list(DEFAULT_SCENARIOS))
        )
    except (ConfigError, ValueError) as exc:
        print(f"uavarm compare: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.model is not None:
        check_model_file(args.model)
    if args.out is not None:
        check_output_dir(args.out, "--out")
    check_output_dir(args.cache, "--cache")
    cache = RunCache(args.cache)
    cv = code_version()
    live = not (args.no_progress or level.quiet) and err.is_terminal
    pool = PoolOptions(jobs=args.jobs, resume=args.resume, progress=live, title="compare")
    profiles: tuple[str | None, ...] = (
        PROFILES if args.profile == "all" else (args.profile,)
    )
    results: list[CompareResult] = []
    for profile in profiles:
        flown = (
            scenarios
            if profile is None
            else tuple(with_profile(s, profile) for s in scenarios)
        )
        try:
            results.append(
                _compare(args, methods, seeds, flown, profile, cache, cv, pool, err, level)
            )
        except ModelUnavailable as exc:
            print(f"uavarm compare: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    if args.out is not None:
        if len(results) == 1:
            write_json(args.out / "compare.json", results[0].to_json())
        else:
            write_json(args.out / "compare.json", _all_json(results))
        for result in results:
            sub = args.out if len(results) == 1 else args.out / result.profile
            sub.mkdir(parents=True, exist_ok=True)
            for f in write_compare_figures(result, cache, sub):
                if not level.quiet:
                    err.print(f"figure: {f}")
    if args.json:
        content = results[0].to_json() if len(results) == 1 else _all_json(results)
        print(json.dumps(content, allow_nan=False))
    else:
        for result in results:
            _print(result, Console())
    if any(r.failed for r in results):
        return EXIT_FAILED
    return EXIT_UNAVAILABLE if any(r.unavailable for r in results) else 0


def _all_json(results: list[CompareResult]) -> dict[str, object]:
    """Return ``--profile all``'s JSON: one comparison object per profile."""
    return {"profiles": {r.profile: r.to_json() for r in results}}


def _compare(
    args: argparse.Namespace,
    methods: tuple[MethodSpec, ...],
    seeds: tuple[int, ...],
    scenarios: tuple[Scenario, ...],
    profile: str | None,
    cache: RunCache,
    cv: str,
    pool: PoolOptions,
    err: Console,
    level: Verbosity,
) -> CompareResult:
    """Fly one comparison (one profile) and collect it."""
    model, why_no_model = _model(args, methods, cache, cv, pool, err, profile)
    mode = "physics-only" if args.physics_only else "whole-stack"
    if not args.physics_only and args.flight_stack == "mavlink":
        mode = "whole-stack-mavlink"
    if args.physics_only:
        unavailable = {
            m.name: "needs the whole stack (physics-only offers none, oracle)"
            for m in methods
            if m.method not in PHYSICS_ONLY_COMPENSATIONS
        }
    else:
        unavailable = availability(methods, None if model is None else model.path)
        if model is None and why_no_model != "no model needed":
            for m in methods:
                if m.method not in MODEL_FREE:
                    unavailable.setdefault(m.name, f"no model: {why_no_model}")
    runnable = tuple(m for m in methods if m.name not in unavailable)
    specs = compare_specs(scenarios, runnable, seeds, model, mode)
    on_done = (lambda out: err.print(escape(describe_run(out)))) if level.verbose else None
    outcomes = run_all(specs, cache, cv, pool, err, on_done=on_done)
    return collect(outcomes, runnable, seeds, model, unavailable, mode)



