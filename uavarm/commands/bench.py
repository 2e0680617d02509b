"""``uavarm bench``: the speed and latency targets, measured and reported (never asserted).

Each benchmark lives in ``bench/<file>.py`` of the repository and is loaded from there:
they measure the developer's build (native firmware, qemu, the simulator), not an installed
copy.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

from rich.console import Console
from rich.table import Table

from uavarm.cliutil import add_json, verbosity
from uavarm.paths import require_checkout

# name -> (file in bench/, function, what it measures)
BENCHMARKS: dict[str, tuple[str, str, str]] = {
    "firmware": ("firmware_budget.py", "measure_firmware_budget",
                 "flash, RAM, stack and CPU load per task on an emulated Cortex-M3"),
    "sim": ("sim_speed.py", "measure_sim_speed", "physics-only simulator speed (target >= 100x)"),
    "stack": ("stack_speed.py", "measure_stack_speed",
              "whole stack: native firmware + daemon + simulator (target >= 10x)"),
    "host": ("host_cycle.py", "measure_host_cycle",
             "per-cycle correction compute p99 of each method (<= 1 ms)"),
    "daemon": ("daemon_latency.py", "measure_daemon_latency",
               "daemon cycle compute p99 (<= 1 ms) and telemetry-to-correction p99 (<= 2 ms)"),
    "identify": ("identify_speed.py", "measure_identify_speed",
                 "uavarm identify on one 60 s flight log: CPU seconds (target <= 5 s)"),
    "loopback": ("loopback_rtt.py", "measure_loopback_rtt",
                 "uavarm loopback --sil RTT p99: clean (<= 1 ms), --garbage 0.001 (<= 5 ms)"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``bench`` options."""
    parser.add_argument("--only", action="append", choices=sorted(BENCHMARKS),
                        help="run only this benchmark (repeatable)")
    add_json(parser)


def _load(file_name: str) -> ModuleType:
    path = require_checkout("uavarm bench") / "bench" / file_name
    if not path.is_file():
        raise FileNotFoundError(f"benchmark file missing: {path}")
    spec = importlib.util.spec_from_file_location(f"uavarm_bench_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being built
    spec.loader.exec_module(module)
    return module


def _as_dict(result: object) -> dict[str, Any]:
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        return dataclasses.asdict(result)
    if isinstance(result, dict):
        return result
    return {"value": result}


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmarks and report their figures."""
    names = args.only or list(BENCHMARKS)
    results: dict[str, Any] = {}
    failed = False
    console = Console(stderr=args.json)
    for name in names:
        file_name, func_name, about = BENCHMARKS[name]
        if not verbosity(args).quiet:
            console.print(f"[bold]{name}[/bold]: {about}")
        try:
            fn: Callable[[], object] = getattr(_load(file_name), func_name)
            results[name] = _as_dict(fn())
        except Exception as exc:  # report and go on: one broken benchmark must not hide the rest
            results[name] = {"error": f"{type(exc).__name__}: {exc}"}
            failed = True
    if args.json:
        json.dump(results, sys.stdout, indent=2, default=str)
        sys.stdout.write("\n")
    else:
        for name, figures in results.items():
            table = Table(title=name, show_header=True)
            table.add_column("figure")
            table.add_column("value", justify="right")
            for key, value in figures.items():
                if isinstance(value, float):
                    table.add_row(key, f"{value:.4g}")
                elif isinstance(value, (int, str, bool)) or value is None:
                    table.add_row(key, str(value))
            console.print(table)
            for key, value in figures.items():
                if isinstance(value, (list, tuple)) and value and isinstance(value[0], dict):
                    sub = Table(title=f"{name}: {key}")
                    for col in value[0]:
                        sub.add_column(col, justify="right")
                    for row in value:
                        sub.add_row(*(f"{v:.4g}" if isinstance(v, float) else str(v)
                                      for v in row.values()))
                    console.print(sub)
    return 1 if failed else 0
