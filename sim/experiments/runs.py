"""One experiment run: what to fly (:class:`RunSpec`), flying it, and what came out.

:func:`execute` is the worker a process pool calls: it flies the run (whole stack, or
physics-only for the fast test path), computes the metrics from the recorder's ground truth
and returns a picklable :class:`RunOutcome`. Failures (the stack did not come up, the physics
diverged, a method that cannot be built, a maneuver the firmware or the goal driver refused)
come back as outcomes with ``error`` set, so one bad run never stops a sweep. A flight with a
refused maneuver did not fly what its scenario says: it is a failed run (no metrics), its
refusals named in ``error`` and ``refused``.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.sim.experiments.cache import run_key
from uavarm.sim.experiments.methods import MethodSpec, MethodUnavailable, step_factory
from uavarm.sim.experiments.metrics import RunMetrics, run_metrics, traces
from uavarm.sim.experiments.window import AFTER_MANEUVER_S, flight_duration_s, maneuver_timing
from uavarm.sim.scenario.config import Scenario

# whole-stack-mavlink: the same whole stack with the daemon and the vehicle on MAVLink UDP
# (proxy mode: the simulated offboard application's setpoints, corrected by the daemon).
MODES = ("whole-stack", "physics-only", "whole-stack-mavlink")


@dataclass(frozen=True)
class RunSpec:
    """One flight of an experiment.

    ``group`` and ``point`` say where the run belongs (a scenario of ``compare``, a sweep and
    its value in ``limits``); they are labels, not part of the cache key.
    """

    scenario: Scenario
    method: MethodSpec
    seed: int
    model_path: Path | None = None
    model_sha256: str = ""
    mode: str = "whole-stack"
    duration_s: float | None = None  # None: stretched past the last maneuver (window.py)
    group: str = ""
    point: Any = None
    log_dir: Path | None = None  # keep the daemon's flight log here

    @property
    def flight_s(self) -> float:
        """How long this run flies."""
        return self.duration_s if self.duration_s is not None else flight_duration_s(self.scenario)

    def key(self, code_version: str) -> str:
        """Cache key (see :mod:`uavarm.sim.experiments.cache`)."""
        return run_key(
            {
                "scenario": repr(self.scenario),
                "method": self.method.key(),
                "seed": self.seed,
                "model": self.model_sha256,
                "mode": self.mode,
                "duration_s": self.flight_s,
                "code": code_version,
            }
        )


@dataclass(frozen=True)
class RunOutcome:
    """What a run produced: metrics and traces, or an error."""

    spec: RunSpec
    key: str
    metrics: RunMetrics | None
    traces: dict[str, np.ndarray] = field(default_factory=dict)
    wall_s: float = 0.0
    error: str = ""
    cached: bool = False
    rejected_moves: int = 0
    refused: tuple[str, ...] = ()  # one line per maneuver refused in flight

    @property
    def ok(self) -> bool:
        """True when the run produced metrics."""
        return self.metrics is not None

    def summary(self) -> dict[str, Any]:
        """JSON form stored in the cache."""
        s = self.spec
        return {
            "scenario": s.scenario.name,
            "method": s.method.name,
            "seed": s.seed,
            "mode": s.mode,
            "flight_s": s.flight_s,
            "wall_s": self.wall_s,
            "rejected_moves": self.rejected_moves,
            "refused": list(self.refused),
            "metrics": None if self.metrics is None else self.metrics.to_dict(),
        }


@dataclass(frozen=True)
class FlownSeries:
    """What a flight recorded and which of its maneuvers were refused in flight."""

    series: dict[str, np.ndarray]
    rejected_moves: int
    refused: tuple[str, ...] = ()


def refusal_error(rejected_moves: int, refused: Sequence[str]) -> str:
    """Return the failed run's message for ``rejected_moves`` maneuvers refused in flight."""
    which = "; ".join(refused) if refused else "not named"
    return f"{rejected_moves} maneuver(s) refused in flight, the run does not count: {which}"


def fly_series(spec: RunSpec) -> FlownSeries:
    """Fly ``spec`` and return the recorder's series and the refused moves."""
    duration = spec.flight_s
    if spec.mode == "physics-only":
        from uavarm.sim.flight.physics_only import run_physics_only

        r = run_physics_only(spec.scenario, duration, spec.seed, spec.method.method)
        return FlownSeries(r.series, r.rejected_moves, tuple(r.rejected))
    if spec.mode not in ("whole-stack", "whole-stack-mavlink"):
        raise ValueError(f"unknown mode {spec.mode!r}; modes: {', '.join(MODES)}")
    from uavarm.sim.wholestack.flight import fly

    factory = step_factory(spec.method, spec.model_path)
    stack = "mavlink" if spec.mode == "whole-stack-mavlink" else "sim"
    r = fly(
        spec.scenario, duration_s=duration, seed=spec.seed, compensation=spec.method.name,
        step_factory=factory, log_dir=spec.log_dir, flight_stack=stack,
    )  # fmt: skip
    return FlownSeries(r.series, r.rejected_moves, tuple(r.rejected))


def execute(spec: RunSpec, key: str) -> RunOutcome:
    """Fly one run and measure it (the pool's worker; never raises for a failed flight).

    A flight in which a maneuver was refused comes back failed (no metrics, the refusals in
    ``error`` and ``refused``): its evaluation window would assume moves that never happened.
    """
    t0 = time.perf_counter()
    try:
        timing = maneuver_timing(spec.scenario)
        flown = fly_series(spec)
        if flown.rejected_moves:
            return RunOutcome(
                spec, key, None, wall_s=time.perf_counter() - t0,
                error=refusal_error(flown.rejected_moves, flown.refused),
                rejected_moves=flown.rejected_moves, refused=flown.refused,
            )  # fmt: skip
        metrics = run_metrics(
            flown.series, spec.scenario.arm, timing.start_s, timing.end_s, AFTER_MANEUVER_S
        )
        tr = traces(flown.series, spec.scenario.arm)
    except MethodUnavailable as exc:
        return RunOutcome(spec, key, None, wall_s=time.perf_counter() - t0, error=str(exc))
    except Exception as exc:  # a failed flight is reported with its run, never fatal
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return RunOutcome(spec, key, None, wall_s=time.perf_counter() - t0, error=tb)
    return RunOutcome(spec, key, metrics, tr, wall_s=time.perf_counter() - t0)


@dataclass(frozen=True)
class FailureGroup:
    """Failed runs that share one error message."""

    error: str
    runs: tuple[str, ...]  # "group scenario method seed N", in order

    def describe(self, examples: int = 3) -> str:
        """One paragraph: how many, the error, the first few runs."""
        shown = "; ".join(self.runs[:examples])
        more = f" and {len(self.runs) - examples} more" if len(self.runs) > examples else ""
        return f"{len(self.runs)} run(s) failed with: {self.error} ({shown}{more})"


def group_failures(outcomes: Sequence[RunOutcome]) -> list[FailureGroup]:
    """Failed runs grouped by error message, the most frequent first."""
    by: dict[str, list[str]] = {}
    for o in outcomes:
        if o.ok:
            continue
        s = o.spec
        label = " ".join(x for x in (s.group, s.scenario.name, s.method.name) if x)
        by.setdefault(o.error, []).append(f"{label} seed {s.seed}")
    groups = [FailureGroup(e, tuple(r)) for e, r in by.items()]
    return sorted(groups, key=lambda g: -len(g.runs))
