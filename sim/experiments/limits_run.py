"""``uavarm limits``' shell: fly everything in one pool, write the figures and docs/results.md.

Order: the model (identification flights, or the given file), then one pool for all of the
comparison on the default scenarios, the variant scenarios, the sweeps and the pick-up, so
every core stays busy; then figures into ``<doc dir>/figures/`` and the document.
"""

from __future__ import annotations

import datetime as dt
import math
import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console

from uavarm.paths import work_dir
from uavarm.sim.experiments.cache import RunCache
from uavarm.sim.experiments.compare import (
    CompareResult,
    collect,
    compare_specs,
    failed_entry,
)
from uavarm.sim.experiments.figures import altitude_figure, shrink_png, sweep_figure
from uavarm.sim.experiments.gyro import GyroPoint, collect_gyro, gyro_specs
from uavarm.sim.experiments.identification import ModelInfo
from uavarm.sim.experiments.limits import (
    LimitsPlan,
    PickupResult,
    SweepResult,
    collect_pickup,
    collect_sweep,
    pickup_specs,
    sweep_specs,
)
from uavarm.sim.experiments.methods import MODEL_FREE, MethodSpec, availability
from uavarm.sim.experiments.outputs import write_compare_figures
from uavarm.sim.experiments.pool import PoolOptions, run_all
from uavarm.sim.experiments.report import ReportInputs, render
from uavarm.sim.experiments.runs import RunOutcome, group_failures

FIGURE_PREFIXES = ("compare_", "pickup_", "limits_", "ident_")


@dataclass(frozen=True)
class ProfileResult:
    """The comparison blocks of one more profile (default and variant scenarios)."""

    profile: str
    compare: CompareResult
    variants: CompareResult
    model: ModelInfo | None = None


@dataclass(frozen=True)
class LimitsOutput:
    """What ``uavarm limits`` produced."""

    document: Path
    figures: tuple[Path, ...]
    compare: CompareResult
    variants: CompareResult
    sweeps: tuple[SweepResult, ...]
    pickup: PickupResult
    outcomes: tuple[RunOutcome, ...]
    unavailable: dict[str, str]
    written: bool = True  # False: runs failed and the document was left as it was
    gyro: tuple[GyroPoint, ...] = ()
    profile: str = ""
    others: tuple[ProfileResult, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """JSON summary (``--json``)."""
        return {
            "document": str(self.document),
            "figures": [str(f) for f in self.figures],
            "profile": self.profile,
            "compare": self.compare.to_json(),
            "variants": self.variants.to_json(),
            "profiles": {
                o.profile: {"compare": o.compare.to_json(), "variants": o.variants.to_json()}
                for o in self.others
            },
            "sweeps": {
                s.sweep.name: {
                    "values": list(s.sweep.values),
                    "joint_speed_peak_rad_s": [list(v) for v in s.joint_speed_rad_s],
                    "methods": {
                        m: {
                            f: [_finite(v) for v in s.series(f)[m]]
                            for f in ("ee_rms_m", "ee_total_rms_m", "rms_pos_m")
                        }
                        for m in s.series("ee_rms_m")
                    },
                }
                for s in self.sweeps
            },
            "pickup": {
                label: [r.to_dict() for r in runs] for label, runs in self.pickup.by_label.items()
            },
            "gyro": [
                {
                    "set": p.set_name,
                    "factor": p.factor,
                    "density_rad_s_sqrt_hz": _finite(p.density),
                    "methods": {m: s.to_dict() for m, s in p.result.methods.items()},
                }
                for p in self.gyro
            ],
            "unavailable": self.unavailable,
            "flights": len(self.outcomes),
            "cached": sum(o.cached for o in self.outcomes),
            "failed": sum(not o.ok for o in self.outcomes),
            "failed_runs": [failed_entry(o) for o in self.outcomes if not o.ok],
        }


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def git_commit(root: Path | None = None) -> str:
    """Short commit id, with a note when tracked files have uncommitted changes.

    When the code runs from a frozen copy of the tree (while others edit the checkout),
    ``UAVARM_COMMIT`` names the commit the copy was taken from; otherwise the checkout is the
    working directory's.
    """
    given = os.environ.get("UAVARM_COMMIT", "").strip()
    if given:
        return f"{given} (frozen copy)"
    root = root if root is not None else work_dir()
    if not (root / ".git").exists():
        root = Path.cwd()
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
            check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return f"{sha} + uncommitted changes" if dirty else sha


def doc_paths(out: Path) -> tuple[Path, Path]:
    """(document, figure directory) for ``--out`` (a .md file or a directory)."""
    doc = out if out.suffix == ".md" else out / "results.md"
    return doc, doc.parent / "figures"


def _clear_figures(fig_dir: Path) -> None:
    if not fig_dir.is_dir():
        return
    for p in fig_dir.glob("*.png"):
        if p.name.startswith(FIGURE_PREFIXES):
            p.unlink()


def _pickup_outputs(
    pickup: PickupResult, cache: RunCache, fig_dir: Path
) -> tuple[list[Path], dict[str, float]]:
    ok = [o for o in pickup.outcomes if o.ok]
    if not ok:
        return [], {}
    seed = min(o.spec.seed for o in ok)
    traces = {}
    for o in ok:
        if o.spec.seed == seed:
            tr = cache.traces(o.key)
            if tr is not None:
                traces[o.spec.method.name] = tr
    final = {k: float(v["mass_parameter_kg"][-1]) for k, v in traces.items()}
    if not traces:
        return [], final
    m = ok[0].metrics
    event = m.motion_end_s if m is not None else 0.0
    f = altitude_figure(
        f"{ok[0].spec.scenario.name}, seed {seed}: altitude after the pick-up",
        traces, event, fig_dir / "pickup_altitude.png",
    )  # fmt: skip
    return [f], final


def _sweep_figures(sweeps: Sequence[SweepResult], fig_dir: Path) -> list[Path]:
    files = []
    for s in sweeps:
        if s.sweep.name == "speed":
            x = [sp[1] for sp in s.joint_speed_rad_s]
            xlabel = "measured peak joint-2 speed [rad/s]"
        else:
            x = list(s.sweep.values)
            xlabel = f"{s.sweep.title} [{s.sweep.unit}]"
        files.append(
            sweep_figure(
                f"Accuracy limit: {s.sweep.title}", xlabel, x, s.series("ee_rms_m"),
                s.series("rms_pos_m"), fig_dir / f"limits_{s.sweep.name}.png",
            )
        )  # fmt: skip
    return files


def _copy_ident_figures(model: ModelInfo | None, fig_dir: Path) -> list[Path]:
    files = []
    for f in model.figures if model is not None else ():
        dest = fig_dir / f.name
        shutil.copyfile(f, dest)
        files.append(shrink_png(dest))
    return files


def run_limits(
    plan: LimitsPlan,
    model: ModelInfo | None,
    cache: RunCache,
    code_version: str,
    pool: PoolOptions,
    out: Path,
    command: str,
    console: Console,
    write_on_failure: bool = False,
    other_models: Mapping[str, ModelInfo | None] | None = None,
) -> LimitsOutput:
    """Fly the plan, write the figures and the document, return what was made.

    ``other_models``: the model identified on each of the plan's other profiles (its own
    flights); a profile without one flies ``none`` only. When a run failed the document and
    figures are left as they were (a half-empty document never replaces a complete one)
    unless ``write_on_failure``.
    """
    commit = git_commit()  # at the start: the code the flights ran, not what is there later
    methods = plan.methods
    model_path = None if model is None else model.path
    unavailable = availability(methods, model_path)
    unavailable.update(availability(plan.pickup_methods, None))
    if model is None:
        for m in methods:
            if m.method not in MODEL_FREE:
                unavailable.setdefault(m.name, "no model (identification failed or skipped)")
    runnable = tuple(m for m in methods if m.name not in unavailable)
    specs = compare_specs(plan.defaults, runnable, plan.seeds, model, group="compare")
    specs += compare_specs(plan.variants, runnable, plan.seeds, model, group="variants")
    specs += sweep_specs(plan, model, set(unavailable))
    specs += pickup_specs(plan, set(unavailable))
    specs += gyro_specs(plan.gyro, runnable, plan.seeds, model)
    other_runnable: dict[str, tuple[MethodSpec, ...]] = {}
    other_unavailable: dict[str, dict[str, str]] = {}
    for block in plan.others:
        m_other = (other_models or {}).get(block.profile)
        un = availability(methods, None if m_other is None else m_other.path)
        if m_other is None:
            for m in methods:
                if m.method not in MODEL_FREE:
                    un.setdefault(m.name, f"no model identified on {block.profile}")
        run_here = tuple(m for m in methods if m.name not in un)
        other_runnable[block.profile] = run_here
        other_unavailable[block.profile] = un
        specs += compare_specs(
            block.defaults, run_here, plan.seeds, m_other, group=block.group("compare")
        )
        specs += compare_specs(
            block.variants, run_here, plan.seeds, m_other, group=block.group("variants")
        )
    outcomes = tuple(run_all(specs, cache, code_version, pool, console))

    def group(g: str) -> list[RunOutcome]:
        return [o for o in outcomes if o.spec.group == g]

    comp = collect(group("compare"), runnable, plan.seeds, model, unavailable)
    var = collect(group("variants"), runnable, plan.seeds, model, unavailable)
    names = [m.name for m in runnable]
    sweeps = tuple(collect_sweep(s, outcomes, names) for s in plan.sweeps)
    pickup = collect_pickup(outcomes)
    gyro = collect_gyro(plan.gyro, outcomes, runnable, plan.seeds, model, unavailable)
    others = tuple(
        ProfileResult(
            b.profile,
            collect(group(b.group("compare")), other_runnable[b.profile], plan.seeds,
                    (other_models or {}).get(b.profile), other_unavailable[b.profile]),
            collect(group(b.group("variants")), other_runnable[b.profile], plan.seeds,
                    (other_models or {}).get(b.profile), other_unavailable[b.profile]),
            (other_models or {}).get(b.profile),
        )
        for b in plan.others
    )  # fmt: skip

    doc, fig_dir = doc_paths(out)
    if any(not o.ok for o in outcomes) and not write_on_failure:
        return LimitsOutput(
            doc, (), comp, var, sweeps, pickup, outcomes, unavailable, False, gyro,
            plan.profile, others,
        )  # fmt: skip
    fig_dir.mkdir(parents=True, exist_ok=True)
    _clear_figures(fig_dir)
    figures = write_compare_figures(comp, cache, fig_dir)
    pick_figs, final_mass = _pickup_outputs(pickup, cache, fig_dir)
    figures += pick_figs
    figures += _sweep_figures(sweeps, fig_dir)
    figures += _copy_ident_figures(model, fig_dir)
    rel = {f.stem: f.relative_to(doc.parent).as_posix() for f in figures}
    inputs = ReportInputs(
        command=command,
        date_utc=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        commit=commit,
        compare=comp,
        variants=var,
        variant_scenarios=plan.variants,
        sweeps=sweeps,
        pickup=pickup,
        pickup_final_mass_kg=final_mass,
        gyro=gyro,
        model=model,
        figures=rel,
        flights=len(outcomes),
        cached=sum(o.cached for o in outcomes),
        unavailable=unavailable,
        failed=[g.describe() for g in group_failures(outcomes)],
        profile=plan.profile,
        others=others,
    )  # fmt: skip
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(render(inputs))
    return LimitsOutput(
        doc, tuple(figures), comp, var, sweeps, pickup, outcomes, unavailable, gyro=gyro,
        profile=plan.profile, others=others,
    )  # fmt: skip
