"""Whole-stack check of the compensation methods on the default scenarios and on variants.

Issue 8 item 3: ``feedforward`` must cut the RMS UAV error in x, y and yaw by >= 75 % each
against ``none`` without settling longer, also on scenarios it was not tuned on. The variants
are built here from the default scenarios with
:func:`uavarm.sim.scenario.config.scenario_from_table` (other payloads, link lengths and move
timings), next to the ``configs/exp_*_variant.toml``
files of the experiments. Metrics are those of ``uavarm compare`` (sim/experiments/metrics.py:
window from the first move to 3 s after the motion end, settling into a 2 cm band).

    .venv/bin/python scripts/feedforward_check.py [--methods none,feedforward,oracle]
        [--model model.json] [--only NAME,...] [--seed S] [--jobs 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import tomllib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DEFAULTS = ("thesis_x_swing", "thesis_y_swing", "thesis_yaw_sweep", "combined_moves")
EXPERIMENT_VARIANTS = ("exp_x_swing_variant", "exp_yaw_sweep_variant", "exp_combined_variant")


def _table(name: str) -> dict[str, Any]:
    with (REPO / "configs" / f"{name}.toml").open("rb") as fh:
        return tomllib.load(fh)


def _arm(payload_kg: float | None = None, l2_m: float | None = None) -> Callable[[dict], None]:
    def edit(t: dict[str, Any]) -> None:
        arm = t.setdefault("arm", {})
        if payload_kg is not None:
            arm["m3_kg"] = payload_kg
        if l2_m is not None:
            arm["l2_m"] = l2_m

    return edit


def _timing(scale: float) -> Callable[[dict], None]:
    """Every move's duration times ``scale`` (start times kept)."""

    def edit(t: dict[str, Any]) -> None:
        for m in t.get("maneuver", []):
            if "duration" in m:
                m["duration"] = m["duration"] * scale

    return edit


# (name, base scenario, edits): other payloads, link lengths and timings than the defaults.
VARIANTS: tuple[tuple[str, str, tuple[Callable[[dict], None], ...]], ...] = (
    ("x_swing@0.2kg", "thesis_x_swing", (_arm(payload_kg=0.2),)),
    ("x_swing@0.35kg+l2=0.3", "thesis_x_swing", (_arm(payload_kg=0.35, l2_m=0.3),)),
    ("x_swing@l2=0.2+fast", "thesis_x_swing", (_arm(l2_m=0.2), _timing(0.6))),
    ("x_swing@slow", "thesis_x_swing", (_timing(1.6),)),
    ("y_swing@0.35kg+l2=0.2", "thesis_y_swing", (_arm(payload_kg=0.35, l2_m=0.2),)),
    ("y_swing@0.2kg+fast", "thesis_y_swing", (_arm(payload_kg=0.2), _timing(0.6))),
    ("yaw_sweep@0.2kg+l2=0.3", "thesis_yaw_sweep", (_arm(payload_kg=0.2, l2_m=0.3),)),
    ("yaw_sweep@0.35kg+fast", "thesis_yaw_sweep", (_arm(payload_kg=0.35), _timing(0.6))),
    ("yaw_sweep@slow", "thesis_yaw_sweep", (_timing(1.6),)),
    ("combined@0.5kg+l2=0.3+slow", "combined_moves", (_arm(0.5, 0.3), _timing(1.4))),
    ("combined@0.2kg+l2=0.2+fast", "combined_moves", (_arm(0.2, 0.2), _timing(0.7))),
)


def scenarios(only: set[str] | None = None) -> list[Any]:
    """Every scenario of the check (defaults, the experiments' variants, ours)."""
    from uavarm.sim.scenario.config import load_scenario, scenario_from_table

    out = []
    for name in (*DEFAULTS, *EXPERIMENT_VARIANTS):
        if only is None or name in only:
            out.append(load_scenario(REPO / "configs" / f"{name}.toml"))
    for name, base, edits in VARIANTS:
        if only is not None and name not in only:
            continue
        t = copy.deepcopy(_table(base))
        t["name"] = name
        for edit in edits:
            edit(t)
        out.append(scenario_from_table(t, name))
    return out


def _one(job: tuple[Any, str, Path | None, int]) -> dict[str, Any]:
    from uavarm.sim.experiments.methods import parse_methods
    from uavarm.sim.experiments.runs import RunSpec, execute

    scenario, method, model, seed = job
    spec = RunSpec(scenario, parse_methods(method)[0], seed, model_path=model)
    out = execute(spec, "")
    row: dict[str, Any] = {"scenario": scenario.name, "method": method}
    if out.error:
        row["error"] = out.error.strip().splitlines()[-1]
        return row
    assert out.metrics is not None
    row.update(out.metrics.to_dict())
    return row


def _fmt(v: float | None, scale: float, digits: int = 2) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v * scale:.{digits}f}"


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: rms/peak x, y (cm), yaw (deg), settling (s), % of none per axis."""
    base = {r["scenario"]: r for r in rows if r["method"] == "none" and "error" not in r}
    head = (
        "| scenario | method | rms x | peak x | rms y | peak y | rms yaw | peak yaw | settle |"
        " x/none | y/none | yaw/none |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['scenario']} | {r['method']} | error: {r['error']} |")
            continue
        b = base.get(r["scenario"])

        def ratio(key: str, r: dict[str, Any] = r, b: dict[str, Any] | None = b) -> str:
            if b is None or not b[key] > 0.0:
                return "-"
            return f"{100.0 * r[key] / b[key]:.0f} %"

        settle = r["settle_s"]
        lines.append(
            f"| {r['scenario']} | {r['method']} | {_fmt(r['rms_x_m'], 100)} | "
            f"{_fmt(r['peak_x_m'], 100)} | {_fmt(r['rms_y_m'], 100)} | "
            f"{_fmt(r['peak_y_m'], 100)} | {_fmt(r['rms_yaw_rad'], 180 / math.pi, 3)} | "
            f"{_fmt(r['peak_yaw_rad'], 180 / math.pi, 3)} | "
            f"{'not settled' if settle is None else f'{settle:.2f}'} | "
            f"{ratio('rms_x_m')} | {ratio('rms_y_m')} | {ratio('rms_yaw_rad')} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the check and print the table (cm, deg, s)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--methods", default="none,feedforward,oracle")
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--only", default=None, help="comma-separated scenario names")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)
    only = set(args.only.split(",")) if args.only else None
    methods = args.methods.split(",")
    jobs = [(s, m, args.model, args.seed) for s in scenarios(only) for m in methods]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(_one, jobs))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
