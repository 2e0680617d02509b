"""The yaw target against the gyro noise: where the yaw limit comes from (pure).

The flight controller answers its own gyro noise with real body motion: through its yaw loop
directly, and, with the link tilted out, through the whole vehicle's products of inertia from
every roll and pitch it makes. The gyro reads about zero rate while the loop is what moves the
body, so no correction through the attitude reference can see that motion
(host/correct/coupling.py cancels only what the position controller's commands cause). This
study flies the default and the variant scenarios again with only the gyro noise scaled
(position, velocity and attitude noise, biases and delays stay as they are), ``none`` and
``feedforward`` on the same seeds, and checks the target at each level.

The reference level is the gyro noise density of the PX4 / RotorS Gazebo IMU model, the kind of
simulator the thesis flew: 3.39e-4 rad/s/sqrt(Hz) (an ADIS16448's figure doubled).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from uavarm.sim.experiments.compare import CompareResult, collect, compare_specs
from uavarm.sim.experiments.identification import ModelInfo
from uavarm.sim.experiments.methods import MethodSpec
from uavarm.sim.experiments.runs import RunOutcome, RunSpec
from uavarm.sim.experiments.variants import with_gyro_noise_factor
from uavarm.sim.scenario.config import Scenario

# rad/s/sqrt(Hz): gazebo_imu_plugin's default gyroscope noise density (PX4 SITL, RotorS).
PX4_GAZEBO_GYRO_DENSITY = 0.000339198
GYRO_METHODS = ("none", "feedforward")
# Scales of the scenarios' own gyro noise; the PX4 Gazebo level is added between them.
FULL_FACTORS = (0.0, 0.5, 1.0)
QUICK_FACTORS = (0.0, 1.0)


def gyro_noise_density(scenario: Scenario) -> float:
    """Return the gyro's white-noise density (rad/s/sqrt(Hz)).

    The simulator draws one independent value per attitude-loop sample, so its noise is white
    up to half that rate: density = sigma / sqrt(rate / 2).
    """
    rate_hz = scenario.controller.attitude_rate_hz
    return scenario.sensors.gyro_noise_rad_s / math.sqrt(rate_hz / 2.0)


@dataclass(frozen=True)
class GyroSet:
    """One scenario set flown at several gyro-noise factors.

    ``base_group`` names the runs at factor 1 (the unscaled scenarios, flown anyway by the
    comparison of that set); the other factors fly as group ``gyro:<name>:<factor>``.
    """

    name: str
    base_group: str
    factors: tuple[float, ...]
    scenarios: tuple[tuple[Scenario, ...], ...]  # per factor

    def group(self, factor: float) -> str:
        """Return the run group of ``factor``."""
        return self.base_group if factor == 1.0 else f"gyro:{self.name}:{factor:g}"

    def density(self, factor: float) -> float:
        """Return the gyro noise density at ``factor`` (NaN when the set's scenarios differ)."""
        ds = {gyro_noise_density(s) for s in self.scenarios[self.factors.index(factor)]}
        return ds.pop() if len(ds) == 1 else math.nan


def make_gyro_set(
    name: str, base_group: str, scenarios: Sequence[Scenario], quick: bool
) -> GyroSet:
    """Lay out the factors (with the PX4 Gazebo level) and the scaled scenarios of one set."""
    factors = list(QUICK_FACTORS if quick else FULL_FACTORS)
    densities = {gyro_noise_density(s) for s in scenarios}
    if not quick and len(densities) == 1:
        d = densities.pop()
        if d > 0.0:
            factors.append(round(PX4_GAZEBO_GYRO_DENSITY / d, 3))
    ordered = tuple(sorted(set(factors)))
    scaled = tuple(tuple(with_gyro_noise_factor(s, f) for s in scenarios) for f in ordered)
    return GyroSet(name, base_group, ordered, scaled)


def gyro_methods(methods: Sequence[MethodSpec]) -> tuple[MethodSpec, ...]:
    """Return the plain ``none`` and ``feedforward`` of ``methods`` (the study needs no more)."""
    return tuple(m for m in methods if m.name in GYRO_METHODS and m.name == m.method)


def gyro_specs(
    sets: Sequence[GyroSet],
    methods: Sequence[MethodSpec],
    seeds: Sequence[int],
    model: ModelInfo | None,
) -> list[RunSpec]:
    """Every scaled scenario x method x seed; factor 1 is left to the set's own comparison."""
    specs: list[RunSpec] = []
    use = gyro_methods(methods)
    for gs in sets:
        for factor, scenarios in zip(gs.factors, gs.scenarios, strict=True):
            if factor != 1.0:
                specs += compare_specs(scenarios, use, seeds, model, group=gs.group(factor))
    return specs


@dataclass(frozen=True)
class GyroPoint:
    """One set at one gyro-noise factor: the pooled summaries of its scenarios."""

    set_name: str
    factor: float
    density: float  # rad/s/sqrt(Hz)
    result: CompareResult


def collect_gyro(
    sets: Sequence[GyroSet],
    outcomes: Sequence[RunOutcome],
    methods: Sequence[MethodSpec],
    seeds: Sequence[int],
    model: ModelInfo | None = None,
    unavailable: Mapping[str, str] | None = None,
) -> tuple[GyroPoint, ...]:
    """Summarise every set at every factor (the runs matched by group)."""
    use = gyro_methods(methods)
    names = {m.name for m in use}
    points = []
    for gs in sets:
        for factor in gs.factors:
            mine = [
                o for o in outcomes
                if o.spec.group == gs.group(factor) and o.spec.method.name in names
            ]  # fmt: skip
            result = collect(mine, use, seeds, model, dict(unavailable or {}))
            points.append(GyroPoint(gs.name, factor, gs.density(factor), result))
    return tuple(points)
