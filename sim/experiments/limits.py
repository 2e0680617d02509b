"""``uavarm limits``' core: the accuracy-limit sweeps and the pick-up experiment (pure).

Sweeps (one quantity at a time, on the combined maneuver ``configs/exp_combined.toml``,
every method, the same seeds):

- payload 0-0.5 kg (arm wrench grows with it; the servo torque limit comes closer);
- joint speed: every move's duration scaled, the firmware's joint limits opened up to the
  XL-320's no-load speed, so the servo and the firmware's jerk limit bound the motion;
- sensor noise: position, velocity, attitude and gyro noise times 0-10;
- attitude response time constant (the attitude loop's bandwidth).

The gyro-noise study (sim/experiments/gyro.py) flies the default and the variant scenarios at
several gyro-noise levels: the yaw target's dependence on it.

The pick-up experiment (thesis fig. 22 analogue) flies ``configs/exp_pickup.toml`` with the
mass parameter left at the take-off mass and with the daemon's mass update.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from uavarm.paths import configs_dir
from uavarm.sim.experiments.aggregate import MethodSummary, summarize
from uavarm.sim.experiments.compare import DEFAULT_SCENARIOS, load_scenarios
from uavarm.sim.experiments.gyro import GyroSet, make_gyro_set
from uavarm.sim.experiments.identification import ModelInfo
from uavarm.sim.experiments.methods import DEFAULT_METHODS, MODEL_FREE, MethodSpec
from uavarm.sim.experiments.metrics import RunMetrics
from uavarm.sim.experiments.runs import RunOutcome, RunSpec
from uavarm.sim.experiments.variants import (
    attitude_time_constant_s,
    with_attitude_time_constant,
    with_move_time_scale,
    with_noise_factor,
    with_payload,
)
from uavarm.sim.scenario.config import Scenario, load_scenario, with_profile
from uavarm.sim.scenario.params import DEFAULT_PROFILE, PROFILES

SWEEP_BASE = configs_dir() / "exp_combined.toml"
PICKUP_SCENARIO = configs_dir() / "exp_pickup.toml"
# Scenarios unlike the defaults (other payloads, arm lengths, timings): does it generalise?
VARIANT_SCENARIOS = (
    configs_dir() / "exp_x_swing_variant.toml",
    configs_dir() / "exp_yaw_sweep_variant.toml",
    configs_dir() / "exp_combined_variant.toml",
)
# The altitude-settling variants: none (the parameter stays at the take-off mass: the
# thesis's wrong constant) and mass_only (config payload and the static-force estimate).
PICKUP_METHODS = (
    MethodSpec("none", label="mass parameter not updated"),
    MethodSpec("mass_only", label="mass update"),
)


@dataclass(frozen=True)
class Sweep:
    """One swept quantity: its values and the scenario each value flies."""

    name: str
    title: str
    unit: str
    values: tuple[float, ...]
    scenarios: tuple[Scenario, ...]


@dataclass(frozen=True)
class ProfileBlock:
    """The comparison on the default and the variant scenarios, flown on one more profile."""

    profile: str
    defaults: tuple[Scenario, ...]
    variants: tuple[Scenario, ...]

    def group(self, what: str) -> str:
        """Return the run group of ``what`` ("compare" or "variants") on this profile."""
        return f"{what}@{self.profile}"


@dataclass(frozen=True)
class LimitsPlan:
    """Everything ``uavarm limits`` flies (on ``profile``; ``others``: comparison blocks)."""

    sweeps: tuple[Sweep, ...]
    methods: tuple[MethodSpec, ...]
    seeds: tuple[int, ...]
    pickup: Scenario
    pickup_methods: tuple[MethodSpec, ...] = PICKUP_METHODS
    variants: tuple[Scenario, ...] = ()
    gyro: tuple[GyroSet, ...] = ()
    defaults: tuple[Scenario, ...] = ()  # the comparison's scenarios (group "compare")
    profile: str = DEFAULT_PROFILE
    others: tuple[ProfileBlock, ...] = ()


FULL_VALUES: Mapping[str, tuple[float, ...]] = {
    "payload": (0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
    "speed": (2.0, 1.0, 0.6, 0.4),
    "noise": (0.0, 1.0, 3.0, 10.0),
    "attitude": (0.5, 1.0, 1.5),  # times the profile's own angle-loop time constant
}
QUICK_VALUES: Mapping[str, tuple[float, ...]] = {
    "payload": (0.0, 0.25, 0.5),
    "speed": (2.0, 1.0, 0.5),
    "noise": (0.0, 1.0, 10.0),
    "attitude": (0.5, 1.5),
}
_SWEEPS: Mapping[str, tuple[str, str, Callable[[Scenario, float], Scenario]]] = {
    "payload": ("payload", "kg", with_payload),
    "speed": ("move duration scale (smaller = faster joints)", "x", with_move_time_scale),
    "noise": ("sensor noise (times the defaults)", "x", with_noise_factor),
    "attitude": ("attitude response time constant", "s", with_attitude_time_constant),
}


def make_sweep(name: str, base: Scenario, values: Sequence[float]) -> Sweep:
    """Make the sweep ``name`` (payload, speed, noise, attitude) over ``values`` from ``base``.

    The attitude sweep's values are factors of the base profile's own angle-loop time
    constant; the sweep holds the time constants themselves (the factor 1 exactly the base's).
    """
    if name not in _SWEEPS:
        raise ValueError(f"unknown sweep {name!r}; sweeps: {', '.join(_SWEEPS)}")
    title, unit, vary = _SWEEPS[name]
    if name == "attitude":
        tau = attitude_time_constant_s(base)
        values = tuple(tau if f == 1.0 else round(tau * f, 4) for f in values)
    return Sweep(name, title, unit, tuple(values), tuple(vary(base, v) for v in values))


def limits_plan(
    quick: bool,
    seeds: Sequence[int],
    methods: Sequence[MethodSpec] | None = None,
    base: Scenario | None = None,
    profile: str = DEFAULT_PROFILE,
    other_profiles: Sequence[str] = PROFILES,
) -> LimitsPlan:
    """Lay out the full or ``quick`` plan (quick: fewer points; the caller picks fewer seeds).

    Everything flies on ``profile``; the default and variant comparisons fly again on each of
    ``other_profiles`` (but ``profile``) as comparison blocks.
    """
    b = with_profile(base or load_scenario(SWEEP_BASE), profile)
    values = QUICK_VALUES if quick else FULL_VALUES
    sweeps = tuple(make_sweep(n, b, values[n]) for n in _SWEEPS)
    raw_variants = tuple(load_scenario(p) for p in VARIANT_SCENARIOS)
    raw_defaults = load_scenarios(list(DEFAULT_SCENARIOS))
    variants = tuple(with_profile(s, profile) for s in raw_variants)
    defaults = tuple(with_profile(s, profile) for s in raw_defaults)
    others = tuple(
        ProfileBlock(
            p,
            tuple(with_profile(s, p) for s in raw_defaults),
            tuple(with_profile(s, p) for s in raw_variants),
        )
        for p in other_profiles
        if p != profile
    )
    gyro = (
        make_gyro_set("defaults", "compare", defaults, quick),
        make_gyro_set("variants", "variants", variants, quick),
    )
    return LimitsPlan(
        sweeps,
        tuple(methods or (MethodSpec(m) for m in DEFAULT_METHODS)),
        tuple(seeds),
        with_profile(load_scenario(PICKUP_SCENARIO), profile),
        variants=variants,
        gyro=gyro,
        defaults=defaults,
        profile=profile,
        others=others,
    )


def sweep_specs(plan: LimitsPlan, model: ModelInfo | None, unavailable: set[str]) -> list[RunSpec]:
    """Every sweep point x method x seed (methods that cannot fly left out)."""
    specs = []
    for sw in plan.sweeps:
        for value, sc in zip(sw.values, sw.scenarios, strict=True):
            for seed in plan.seeds:
                for m in plan.methods:
                    if m.name in unavailable:
                        continue
                    use = model is not None and m.method not in MODEL_FREE
                    specs.append(
                        RunSpec(
                            sc, m, seed,
                            model_path=model.path if use and model else None,
                            model_sha256=model.sha256 if use and model else "",
                            group=f"sweep:{sw.name}", point=value,
                        )
                    )  # fmt: skip
    return specs


def pickup_specs(plan: LimitsPlan, unavailable: set[str]) -> list[RunSpec]:
    """Lay out the pick-up scenario with and without the mass update, every seed."""
    return [
        RunSpec(plan.pickup, m, seed, group="pickup")
        for seed in plan.seeds
        for m in plan.pickup_methods
        if m.name not in unavailable
    ]


@dataclass(frozen=True)
class SweepResult:
    """Per value, per method summaries, and the measured peak joint speeds per value."""

    sweep: Sweep
    by_value: tuple[dict[str, MethodSummary], ...]
    joint_speed_rad_s: tuple[tuple[float, float], ...]  # mean over runs of the peak
    joint_lag_rad: tuple[tuple[float, float], ...] = ()  # largest over runs
    stretch_s: tuple[float, ...] = ()  # largest motion end - planned end over runs
    # Per value, method -> the largest tilt correction over its runs (rad): 0 = it did nothing.
    correction_peak_rad: tuple[dict[str, float], ...] = ()

    def series(self, field_name: str) -> dict[str, list[float]]:
        """Map method -> the pooled RMS ``field_name`` at each value (NaN where missing)."""
        methods = list(dict.fromkeys(m for per in self.by_value for m in per))
        return {
            m: [per[m].rms[field_name] if m in per else math.nan for per in self.by_value]
            for m in methods
        }


def _mean_speeds(runs: Sequence[RunMetrics]) -> tuple[float, float]:
    if not runs:
        return (math.nan, math.nan)
    return (
        sum(r.joint_speed_peak_rad_s[0] for r in runs) / len(runs),
        sum(r.joint_speed_peak_rad_s[1] for r in runs) / len(runs),
    )


def _max_lag(runs: Sequence[RunMetrics]) -> tuple[float, float]:
    if not runs:
        return (math.nan, math.nan)
    return (
        max(r.joint_lag_peak_rad[0] for r in runs),
        max(r.joint_lag_peak_rad[1] for r in runs),
    )


def collect_sweep(
    sweep: Sweep, outcomes: Sequence[RunOutcome], methods: Sequence[str]
) -> SweepResult:
    """Summarise one sweep from the outcomes (matched by group and value)."""
    mine = [o for o in outcomes if o.spec.group == f"sweep:{sweep.name}" and o.metrics is not None]
    by_value = []
    speeds = []
    lags = []
    stretch = []
    corrections = []
    for v in sweep.values:
        at = [o for o in mine if o.spec.point == v]
        runs = {
            m: [o.metrics for o in at if o.spec.method.name == m and o.metrics] for m in methods
        }
        by_value.append(summarize(runs))
        flown = [o.metrics for o in at if o.metrics is not None]
        speeds.append(_mean_speeds(flown))
        lags.append(_max_lag(flown))
        stretch.append(max((r.motion_end_s - r.planned_end_s for r in flown), default=math.nan))
        corrections.append(
            {m: max(r.correction_tilt_peak_rad for r in rs) for m, rs in runs.items() if rs}
        )
    return SweepResult(
        sweep, tuple(by_value), tuple(speeds), tuple(lags), tuple(stretch), tuple(corrections)
    )


@dataclass(frozen=True)
class PickupResult:
    """The pick-up runs per variant: altitude sag, settling and the mass parameter."""

    by_label: dict[str, list[RunMetrics]]
    outcomes: tuple[RunOutcome, ...] = field(default_factory=tuple)


def collect_pickup(outcomes: Sequence[RunOutcome]) -> PickupResult:
    """Group the pick-up runs by variant label."""
    mine = tuple(o for o in outcomes if o.spec.group == "pickup")
    by: dict[str, list[RunMetrics]] = {}
    for o in mine:
        if o.metrics is not None:
            by.setdefault(o.spec.method.name, []).append(o.metrics)
    return PickupResult(by, mine)
