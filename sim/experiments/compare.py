"""``uavarm compare``'s core: the same maneuvers, methods and seeds, and what came out (pure).

:func:`compare_specs` lays out the runs (every scenario x method x seed, the same seeds for
every method); :func:`collect` turns the outcomes into per-method summaries, over all
scenarios and per scenario, with the ratios to ``none`` (see :mod:`.aggregate` for the
pooling and :mod:`.metrics` for the definitions).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavarm.paths import configs_dir
from uavarm.sim.experiments import metrics as mdef
from uavarm.sim.experiments.aggregate import MethodSummary, summarize
from uavarm.sim.experiments.identification import ModelInfo
from uavarm.sim.experiments.methods import MODEL_FREE, MethodSpec
from uavarm.sim.experiments.runs import RunOutcome, RunSpec
from uavarm.sim.experiments.window import AFTER_MANEUVER_S, SETTLE_HORIZON_S
from uavarm.sim.scenario.config import Scenario, load_scenario

# The default maneuver set: the thesis's x swing (0.5 kg joint-2 swings), its joint-1 sweep
# for yaw and y, and a combined move of both joints with a Cartesian reach.
DEFAULT_SCENARIOS = (
    configs_dir() / "thesis_x_swing.toml",
    configs_dir() / "thesis_yaw_sweep.toml",
    configs_dir() / "exp_combined.toml",
)
DEFAULT_SEEDS = 2


def eval_seeds(count: int, first: int = 1) -> tuple[int, ...]:
    """Return the evaluation seeds ``first .. first + count - 1`` (identification: 100000 up)."""
    if count < 1:
        raise ValueError("need at least one seed")
    return tuple(range(first, first + count))


def load_scenarios(paths: Sequence[Path]) -> tuple[Scenario, ...]:
    """Read scenario files (ConfigError for a bad one); names must be unique."""
    scenarios = tuple(load_scenario(p) for p in paths)
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario names must be unique, got {', '.join(names)}")
    return scenarios


def compare_specs(
    scenarios: Sequence[Scenario],
    methods: Sequence[MethodSpec],
    seeds: Sequence[int],
    model: ModelInfo | None,
    mode: str = "whole-stack",
    group: str = "compare",
) -> list[RunSpec]:
    """Every scenario x method x seed; ``none`` and ``mass_only`` fly without the model.

    ``group`` labels the runs (``uavarm limits`` flies several comparisons in one pool).
    """
    specs = []
    for sc in scenarios:
        for seed in seeds:
            for m in methods:
                use_model = model is not None and m.method not in MODEL_FREE
                specs.append(
                    RunSpec(
                        sc, m, seed,
                        model_path=model.path if use_model and model else None,
                        model_sha256=model.sha256 if use_model and model else "",
                        mode=mode, group=group,
                    )
                )  # fmt: skip
    return specs


@dataclass(frozen=True)
class CompareResult:
    """Summaries over all scenarios and per scenario, and what could not be run."""

    methods: dict[str, MethodSummary]
    scenarios: dict[str, dict[str, MethodSummary]]
    outcomes: tuple[RunOutcome, ...]
    seeds: tuple[int, ...]
    model: ModelInfo | None = None
    unavailable: dict[str, str] = field(default_factory=dict)
    mode: str = "whole-stack"
    profile: str = ""  # the flight-controller profile the scenarios flew

    @property
    def failed(self) -> tuple[RunOutcome, ...]:
        """Runs that produced no metrics."""
        return tuple(o for o in self.outcomes if not o.ok)

    def to_json(self) -> dict[str, Any]:
        """Return the ``--json`` object: ``{"methods": {...}, "scenarios": {...}, ...}``."""
        return {
            "methods": {m: s.to_dict() for m, s in self.methods.items()},
            "scenarios": {
                name: {"methods": {m: s.to_dict() for m, s in per.items()}}
                for name, per in self.scenarios.items()
            },
            "seeds": list(self.seeds),
            "mode": self.mode,
            "profile": self.profile,
            "model": None if self.model is None else self.model.to_dict(),
            "unavailable": self.unavailable,
            "failed": [failed_entry(o) for o in self.failed],
            "definitions": definitions(),
        }  # fmt: skip


def failed_entry(outcome: RunOutcome) -> dict[str, Any]:
    """Return one failed run for ``--json``: where, why, and the maneuvers refused in flight."""
    s = outcome.spec
    entry: dict[str, Any] = {
        "scenario": s.scenario.name, "method": s.method.name, "seed": s.seed,
        "error": outcome.error, "rejected_moves": outcome.rejected_moves,
        "refused": list(outcome.refused),
    }  # fmt: skip
    if s.group:
        entry["group"] = s.group
    return entry


def definitions() -> dict[str, str]:
    """Say what the numbers mean (also printed under the table)."""
    return {
        "window": (
            f"RMS and peak over [first maneuver start, motion end + {AFTER_MANEUVER_S:g} s]; "
            "motion end = later of the last planned maneuver end and the last servo goal change"
        ),
        "settle_s": (
            f"time after the motion end until |p - p_ref| (3-D) stays below "
            f"{mdef.SETTLE_POS_M * 100:g} cm to the end of the flight (flights last at least "
            f"{SETTLE_HORIZON_S:g} s past the motion end); mean over runs, an unsettled run "
            "counting with its remaining time"
        ),
        "ee_rms_m": (
            "RMS of |e_w - e_ref|: the end-effector's true world position against where it "
            "would be with the UAV at its reference position and yaw, level, same joint angles"
        ),
        "ee_total_rms_m": "the same against the commanded joint angles (adds arm tracking error)",
        "ratio_to_none": "method value / value of 'none' on the same scenarios and seeds",
        "errors": "ground truth from the simulator's recorder; nothing but 'oracle' sees it",
    }


def profile_of(scenarios: Sequence[Scenario]) -> str:
    """Return the flight-controller profile the scenarios fly (profiles joined by '+' if mixed)."""
    return "+".join(dict.fromkeys(s.controller.profile for s in scenarios))


def collect(
    outcomes: Sequence[RunOutcome],
    methods: Sequence[MethodSpec],
    seeds: Sequence[int],
    model: ModelInfo | None = None,
    unavailable: dict[str, str] | None = None,
    mode: str = "whole-stack",
) -> CompareResult:
    """Summaries per method (all scenarios pooled) and per scenario (and their profile)."""
    names = [m.name for m in methods]
    ok = [o for o in outcomes if o.metrics is not None]
    overall = summarize(
        {
            n: [o.metrics for o in ok if o.spec.method.name == n and o.metrics is not None]
            for n in names
        }
    )
    per: dict[str, dict[str, MethodSummary]] = {}
    for sc in dict.fromkeys(o.spec.scenario.name for o in outcomes):
        per[sc] = summarize(
            {
                n: [
                    o.metrics
                    for o in ok
                    if o.spec.method.name == n
                    and o.spec.scenario.name == sc
                    and o.metrics is not None
                ]
                for n in names
            }
        )
    profile = profile_of(list({o.spec.scenario.name: o.spec.scenario for o in outcomes}.values()))
    return CompareResult(
        overall, per, tuple(outcomes), tuple(seeds), model, dict(unavailable or {}), mode, profile
    )
