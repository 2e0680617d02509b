"""``uavarm limits``: sweep payload, joint speed, noise and attitude bandwidth; the results doc.

Flies, in one process pool (``--jobs``, default every core), the comparison of every method
on the default scenarios and on scenarios unlike them, the accuracy-limit sweeps, and the
payload pick-up with and without the mass update; then writes the figures to
``<doc dir>/figures/`` and the results document (``--out``: a ``.md`` file or a directory,
default out/results.md in the repository; the tracked docs/results.md is regenerated only on
request, ``--out docs/results.md``). The output paths are checked before any flight. Finished
runs are cached and reused (``--resume``, the default; ``--no-resume`` redoes them).
``--quick`` flies fewer sweep points and one seed. ``--profile`` (default px4) is the
flight-controller profile of every section; the default and variant comparisons fly again on
each other profile, with models identified from that profile's own flights.

Exit status: 0 all ran; 1 some run failed (the document is then left as it was, unless
``--allow-failures``); 2 bad input; 3 a method was not available (the document says which).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from uavarm.cliutil import (
    add_experiment_options,
    add_json,
    add_model_option,
    add_out_option,
    add_profile_option,
    add_seeds_option,
    check_model_file,
    check_output_dir,
    check_output_file,
    verbosity,
)
from uavarm.config import ConfigError
from uavarm.paths import work_dir
from uavarm.sim.experiments.cache import RunCache, code_version
from uavarm.sim.experiments.compare import eval_seeds
from uavarm.sim.experiments.identification import (
    DEFAULT_IDENT_FLIGHTS,
    ModelInfo,
    ModelUnavailable,
    given_model,
    identify_model,
)
from uavarm.sim.experiments.limits import limits_plan
from uavarm.sim.experiments.limits_run import doc_paths, run_limits
from uavarm.sim.experiments.methods import DEFAULT_METHODS, MODEL_FREE, parse_methods
from uavarm.sim.experiments.pool import PoolOptions
from uavarm.sim.experiments.runs import group_failures
from uavarm.sim.scenario.params import DEFAULT_PROFILE

# Not docs/results.md: a plain run must never overwrite the tracked document.
DEFAULT_OUT = work_dir() / "out" / "results.md"
FULL_SEEDS = 2
QUICK_SEEDS = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``limits`` options."""
    add_out_option(
        parser, "the results document, a .md file or a directory (figures go next to it in "
        "figures/; the tracked document: --out docs/results.md)", metavar="FILE.md|DIR",
        default=DEFAULT_OUT, default_text="out/results.md",
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="fewer sweep points, one seed")
    add_seeds_option(parser, None, f"{FULL_SEEDS}; quick {QUICK_SEEDS}")
    add_model_option(parser, "skips identification")
    add_experiment_options(parser)
    add_json(parser, "a summary")
    parser.add_argument(
        "--allow-failures", action="store_true",
        help="write the document even when runs failed (they are listed in it)",
    )  # fmt: skip
    add_profile_option(
        parser, f"of every section (default {DEFAULT_PROFILE}); the comparison is flown again "
        "on the other profiles as comparison blocks", default=DEFAULT_PROFILE,
    )  # fmt: skip


def _command(args: argparse.Namespace, seeds: int) -> str:
    """Return the command line that regenerates this document (canonical form)."""
    parts = ["uavarm", "limits"]
    out = args.out
    for base in (Path.cwd(), work_dir()):
        try:
            out = args.out.resolve().relative_to(base.resolve())
            break
        except ValueError:
            continue
    parts += ["--out", str(out)]
    if args.quick:
        parts.append("--quick")
    default_seeds = QUICK_SEEDS if args.quick else FULL_SEEDS
    if seeds != default_seeds:
        parts += ["--seeds", str(seeds)]
    if args.methods != ",".join(DEFAULT_METHODS):
        parts += ["--methods", args.methods]
    if args.model is not None:
        parts += ["--model", str(args.model)]
    if args.ident_flights != DEFAULT_IDENT_FLIGHTS:
        parts += ["--ident-flights", str(args.ident_flights)]
    if args.profile != DEFAULT_PROFILE:
        parts += ["--profile", args.profile]
    return " ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Fly the sweeps and write the results document."""
    err = Console(stderr=True)
    n_seeds = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else FULL_SEEDS)
    try:
        methods = parse_methods(args.methods)
        seeds = eval_seeds(n_seeds)
        if args.jobs < 0 or args.ident_flights < 1:
            raise ValueError("--jobs must be >= 0 and --ident-flights >= 1")
        plan = limits_plan(args.quick, seeds, methods, profile=args.profile)
    except (ConfigError, ValueError) as exc:
        print(f"uavarm limits: {exc}", file=sys.stderr)
        return 2
    if args.model is not None:
        check_model_file(args.model)
    doc, fig_dir = doc_paths(args.out)
    if doc == args.out:
        check_output_file(doc, "--out", create_parents=True)
    else:
        check_output_dir(args.out, "--out")
    check_output_dir(fig_dir, "--out")
    check_output_dir(args.cache, "--cache")
    level = verbosity(args)
    cache = RunCache(args.cache)
    cv = code_version()
    live = not (args.no_progress or level.quiet) and err.is_terminal
    pool = PoolOptions(jobs=args.jobs, resume=args.resume, progress=live, title="limits")
    model: ModelInfo | None = None
    other_models: dict[str, ModelInfo | None] = {}
    try:
        if args.model is not None:
            model = given_model(args.model)
        elif any(m.method not in MODEL_FREE for m in methods):
            model = identify_model(
                cache, cv, pool, err, flights=args.ident_flights, profile=plan.profile
            )
        if any(m.method not in MODEL_FREE for m in methods):
            for block in plan.others:  # each profile's methods use its own flights' model
                other_models[block.profile] = identify_model(
                    cache, cv, pool, err, flights=args.ident_flights, profile=block.profile
                )
    except ModelUnavailable as exc:
        # Without the model most of the document would be empty: leave it as it was.
        print(f"uavarm limits: {exc}; {args.out} not written", file=sys.stderr)
        return 2 if args.model is not None else 1
    result = run_limits(
        plan, model, cache, cv, pool, args.out, _command(args, n_seeds), err,
        write_on_failure=args.allow_failures, other_models=other_models,
    )  # fmt: skip
    if result.written and not level.quiet:
        err.print(f"wrote {result.document} and {len(result.figures)} figures")
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False, default=str))
    for name, why in result.unavailable.items():
        err.print(f"[yellow]{name} not run:[/yellow] {why}")
    groups = group_failures(result.outcomes)
    for g in groups:
        err.print(f"[red]failed:[/red] {escape(g.describe())}")
    if groups:
        if not result.written:
            err.print(
                f"[red]{result.document} not written[/red]: runs failed (finished runs are "
                "cached: run again to retry only the failed ones, or --allow-failures)"
            )
        return 1
    return 3 if result.unavailable else 0
