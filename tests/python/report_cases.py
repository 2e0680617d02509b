"""Synthetic inputs of the results document, one per group of branches it has (tests only).

:func:`cases` builds ``ReportInputs`` that between them reach every branch of the document's
sections: each sweep's explanation with and without the methods it names, each verdict of
the pick-up, the issue-17 target, the gyro-noise study and the model gap, the optional
sections present and absent. ``tests/python/report_golden.md`` is :func:`render_cases`'s
output; ``python tests/python/report_cases.py`` writes it again (only when a change of the
document is meant).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from uavarm.sim.experiments.aggregate import MethodSummary
from uavarm.sim.experiments.compare import CompareResult, collect
from uavarm.sim.experiments.gyro import PX4_GAZEBO_GYRO_DENSITY, GyroPoint
from uavarm.sim.experiments.identification import ModelInfo
from uavarm.sim.experiments.limits import (
    PickupResult,
    Sweep,
    SweepResult,
    collect_pickup,
    collect_sweep,
)
from uavarm.sim.experiments.limits_run import ProfileResult
from uavarm.sim.experiments.methods import MethodSpec
from uavarm.sim.experiments.metrics import RunMetrics
from uavarm.sim.experiments.report import ReportInputs, render
from uavarm.sim.experiments.runs import RunOutcome, RunSpec
from uavarm.sim.scenario.config import Scenario, scenario_from_table

GOLDEN = Path(__file__).with_name("report_golden.md")
ALL = ("none", "thesis", "mirrored", "feedforward", "oracle")
OFF, ON = "mass parameter not updated", "mass update"


def metrics(scale: float, seed: int = 1, **over: object) -> RunMetrics:
    """One run's metrics: every error ``scale`` times a base, a little more on seed 2."""
    k = scale * (1.0 + 0.1 * (seed - 1))
    base: dict[str, object] = dict(
        rms_x_m=0.05 * k, rms_y_m=0.04 * k, rms_z_m=0.002 * k, rms_yaw_rad=0.01 * k,
        peak_x_m=0.1 * k, peak_y_m=0.08 * k, peak_z_m=0.005 + 0.01 * k, peak_yaw_rad=0.03 * k,
        rms_pos_m=0.06 * k, ee_rms_m=0.07 * k, ee_peak_m=0.15 * k, ee_total_rms_m=0.08 * k + 0.01,
        ee_total_peak_m=0.16 * k, settle_s=2.0 * k, settle_yaw_s=1.0, settle_z_s=4.0 * k,
        window_start_s=1.0, window_end_s=10.0, motion_end_s=7.0 + 0.1 * seed,
        planned_end_s=7.0, flight_end_s=13.0, samples=900, joint_speed_peak_rad_s=(0.5, 1.0 * k),
        joint_lag_peak_rad=(0.01 * k, 0.02 * k), correction_tilt_peak_rad=0.05 * k,
        correction_yaw_peak_rad=0.0, quiet_rms_pos_m=0.002, quiet_rms_yaw_rad=0.0004,
        quiet_ee_rms_m=0.0025,
    )  # fmt: skip
    base.update(over)
    return RunMetrics(**base)  # type: ignore[arg-type]


def runs(
    scenario: Scenario,
    scales: Mapping[str, float],
    group: str = "compare",
    point: float | None = None,
    seeds: Sequence[int] = (1, 2),
    **over: object,
) -> list[RunOutcome]:
    """One outcome per method and seed (``over``: metrics fields set on every run)."""
    return [
        RunOutcome(
            RunSpec(scenario, MethodSpec(m), seed, group=group, point=point),
            f"{scenario.name}-{m}-{seed}",
            metrics(s, seed, **over),
        )
        for m, s in scales.items()
        for seed in seeds
    ]


def named(name: str, **arm: float) -> Scenario:
    """A plain scenario called ``name`` (arm fields as given)."""
    return scenario_from_table({"name": name, "arm": dict(arm)} if arm else {"name": name})


def compare(
    scales_by_scenario: Mapping[str, Mapping[str, float]],
    methods: Sequence[str] = ALL,
    **over: object,
) -> CompareResult:
    """A comparison of ``methods`` on one scenario per key."""
    outs: list[RunOutcome] = []
    for name, scales in scales_by_scenario.items():
        outs += runs(named(name), scales, **over)
    return collect(outs, tuple(MethodSpec(m) for m in methods), (1, 2))


def sweep(
    name: str,
    unit: str,
    values: Sequence[float],
    default: float,
    scales: Sequence[Mapping[str, float]],
    per_value: Sequence[Mapping[str, object]] = (),
) -> SweepResult:
    """A sweep over ``values`` (``default``: the base scenario's value), scales per value."""
    base = named("exp_combined", m3_kg=0.5)
    scenarios = tuple(
        base if v == default else dataclasses.replace(base, name=f"exp_combined@{name}={v:g}")
        for v in values
    )
    sw = Sweep(name, f"{name} sweep", unit, tuple(values), scenarios)
    outs: list[RunOutcome] = []
    for i, (v, sc) in enumerate(zip(values, scenarios, strict=True)):
        over = dict(per_value[i]) if i < len(per_value) else {}
        outs += runs(sc, scales[i], f"sweep:{name}", v, **over)
    methods = list(dict.fromkeys(m for s in scales for m in s))
    return collect_sweep(sw, outs, methods)


def with_tilt(sw: SweepResult, i: int, method: str, tilt_rad: float) -> SweepResult:
    """Set a method's largest tilt correction at value ``i``."""
    peaks = list(sw.correction_peak_rad)
    peaks[i] = {**peaks[i], method: tilt_rad}
    return dataclasses.replace(sw, correction_peak_rad=tuple(peaks))


def pickup(settle: Mapping[str, float | None], seeds: Sequence[int] = (1, 2)) -> PickupResult:
    """Pick-up runs per label (settle None: that label's runs do not settle)."""
    sc = scenario_from_table(
        {"name": "exp_pickup", "maneuver": [{"kind": "payload", "t": 4.0, "mass_kg": 0.3}]}
    )
    outs: list[RunOutcome] = []
    for label, s in settle.items():
        for seed in seeds:
            m = metrics(1.0, seed, settle_z_s=None if s is None else s * seed)
            spec = RunSpec(sc, MethodSpec("none", label=label), seed, group="pickup")
            outs.append(RunOutcome(spec, f"pickup-{label}-{seed}", m))
    return collect_pickup(outs)


def model() -> ModelInfo:
    """An identified model with three axes fitted and z skipped."""
    axis = {
        "structure": "na2 nb3 nk1", "free_run_fit_pct": 81.234, "one_step_fit_pct": 97.5,
        "thesis_free_run_fit_pct": 40.04, "thesis_one_step_fit_pct": math.nan,
    }  # fmt: skip
    fits = {
        "x": axis,
        "y": {**axis, "free_run_fit_pct": 77.0},
        "yaw": {"structure": "na1 nb2 nk0 +bias", "free_run_fit_pct": 64.96},
        "skipped": {"z": "too little excitation"},
        "savgol": {"window": 31, "order": 3, "chosen_by": "smallest derivative residual"},
        "split": {"samples": {"fit": 6000, "select": 2000, "test": 2000}},
        "q_rad_per_mps2": 0.1501,
    }
    logs = (Path("ident-logs/0123456789abcdef0123"), Path("ident-logs/fedcba9876543210fedc"))
    return ModelInfo(
        Path("build/experiments/models/k/model.json"), "0" * 64, "identified", fits, (), logs
    )


def gyro_points(
    set_name: str, ff_by_factor: Mapping[float, float], yaw_only: bool = False
) -> tuple[GyroPoint, ...]:
    """One point per factor: none 1, feedforward the given scale (1x: scenario s, else s@)."""
    out = []
    for f, ff in ff_by_factor.items():
        name = "s" if f == 1.0 else f"s@gyro={f:g}x"
        outs = runs(named(name), {"none": 1.0, "feedforward": ff})
        if yaw_only:  # x and y cut by 95 %, yaw as given
            outs = [
                dataclasses.replace(o, metrics=dataclasses.replace(
                    o.metrics, rms_x_m=0.0025, rms_y_m=0.002,
                )) if o.metrics is not None and o.spec.method.name == "feedforward" else o
                for o in outs
            ]  # fmt: skip
        density = PX4_GAZEBO_GYRO_DENSITY if f == 0.758 else 4.5e-4 * f
        out.append(
            GyroPoint(set_name, f, density, collect(outs, (MethodSpec("none"),
                      MethodSpec("feedforward")), (1, 2)))
        )  # fmt: skip
    return tuple(out)


def variant_scenarios() -> tuple[Scenario, ...]:
    """Two variants: joint and Cartesian moves with durations, and one limit-driven move."""
    a = scenario_from_table({
        "name": "exp_x_swing_variant", "arm": {"m3_kg": 0.3, "l2_m": 0.25},
        "maneuver": [
            {"kind": "joint", "t": 1.0, "theta2_deg": 140.0, "duration": 1.2},
            {"kind": "cartesian", "t": 3.5, "target_m": [0.15, 0.0, -0.2], "duration": 0.8},
        ],
    })  # fmt: skip
    b = scenario_from_table({
        "name": "exp_yaw_variant", "arm": {"m3_kg": 0.1, "l2_m": 0.3},
        "maneuver": [{"kind": "joint", "t": 2.0, "theta1_deg": 90.0}],
    })  # fmt: skip
    return (a, b)


def _full() -> ReportInputs:
    default = {"none": 1.0, "thesis": 0.6, "mirrored": 1.02, "feedforward": 0.15, "oracle": 0.05}
    comp = compare({"thesis_x_swing": default, "thesis_yaw_sweep": {**default, "thesis": 0.7}})
    var = compare({"exp_x_swing_variant": {**default, "feedforward": 0.08}})
    payload = sweep(
        "payload", "kg", (0.0, 0.25, 0.5), 0.5,
        [{"none": 1.0, "feedforward": 0.1, "oracle": 0.05},
         {"none": 1.5, "feedforward": 0.12, "oracle": 0.06},
         {"none": 2.0, "feedforward": 0.2, "oracle": 0.09}],
    )  # fmt: skip
    speed = sweep(
        "speed", "x", (2.0, 1.0, 0.5), 1.0,
        [{"none": 1.0, "feedforward": 0.1, "oracle": 0.05},
         {"none": 1.2, "feedforward": 0.2, "oracle": 0.06},
         {"none": 1.5, "feedforward": 0.6, "oracle": 0.07}],
        [{"planned_end_s": 7.0}, {"planned_end_s": 6.9}, {"planned_end_s": 6.5}],
    )  # fmt: skip
    noise = sweep(
        "noise", "x", (0.0, 1.0, 10.0), 1.0,
        [{"none": 1.0, "feedforward": 0.1, "oracle": 0.05},
         {"none": 1.0, "feedforward": 0.2, "oracle": 0.08},
         {"none": 1.3, "feedforward": 1.25, "oracle": 0.3}],
    )  # fmt: skip
    noise = with_tilt(noise, 2, "feedforward", 0.0)
    noise = with_tilt(with_tilt(noise, 0, "oracle", 0.02), 2, "oracle", 0.015)
    attitude = sweep(
        "attitude", "s", (0.045, 0.09, 0.135), 0.09,
        [{"none": 1.0, "feedforward": 0.1, "oracle": 0.04},
         {"none": 1.1, "feedforward": 0.15, "oracle": 0.08},
         {"none": 1.2, "feedforward": 0.2, "oracle": 0.12}],
    )  # fmt: skip
    others = (
        ProfileResult("ardupilot", compare({"thesis_yaw_sweep": {**default, "feedforward": 0.05}}),
                      compare({"exp_x_swing_variant": default}), model()),
        ProfileResult("stiff", compare({"thesis_x_swing": {"none": 1.0}}, ("none",)),
                      compare({"exp_x_swing_variant": {"none": 1.0}}, ("none",))),
    )  # fmt: skip
    gyro = gyro_points("defaults", {0.0: 0.05, 0.5: 0.08, 0.758: 0.2, 1.0: 0.3})
    gyro += gyro_points("variants", {0.0: 0.05, 1.0: 0.08})
    figures = {
        "compare_thesis_x_swing": "figures/compare_thesis_x_swing.png",
        "pickup_altitude": "figures/pickup_altitude.png",
        "limits_payload": "figures/limits_payload.png",
        "ident_x": "figures/ident_x.png",
        "ident_yaw": "figures/ident_yaw.png",
    }
    return ReportInputs(
        command="uavarm limits --out docs/results.md", date_utc="2030-01-01 00:00 UTC",
        commit="abc1234", compare=comp, variants=var, variant_scenarios=variant_scenarios(),
        sweeps=(payload, speed, noise, attitude),
        pickup=pickup({OFF: 12.0, ON: None}),
        pickup_final_mass_kg={OFF: 2.785, ON: 3.07}, model=model(), figures=figures,
        flights=426, cached=400, unavailable={"mirrored@ardupilot": "no model"},
        failed=["exp_combined feedforward seed 2: timeout"], gyro=gyro, profile="px4",
        others=others,
    )  # fmt: skip


def _sparse() -> ReportInputs:
    comp = compare({"thesis_x_swing": {"none": 1.0, "thesis": 0.7}}, ("none", "thesis"),
                   quiet_rms_pos_m=None, quiet_rms_yaw_rad=None, quiet_ee_rms_m=None)  # fmt: skip
    payload = sweep(
        "payload", "kg", (0.0, 0.5), 0.5,
        [{"none": 1.0, "feedforward": 0.1}, {"none": 2.0}],
    )  # fmt: skip
    speed = sweep(
        "speed", "x", (2.0, 1.0), 1.0,
        [{"none": 1.0, "feedforward": 0.5}, {"none": 2.0, "feedforward": 0.6}],
    )  # fmt: skip
    noise = sweep(
        "noise", "x", (0.0, 1.0, 3.0), 1.0,
        [{"none": 1.0}, {"none": 1.1, "feedforward": 0.2}, {"none": 1.3, "feedforward": 0.25}],
    )  # fmt: skip
    attitude = sweep(
        "attitude", "s", (0.045, 0.09), 0.09,
        [{"none": 1.0, "oracle": 0.1}, {"none": 1.1, "oracle": 0.12}],
    )  # fmt: skip
    comp = dataclasses.replace(comp, profile="")
    return ReportInputs(
        command="uavarm limits --quick --out out", date_utc="d", commit="e", compare=comp,
        variants=None, variant_scenarios=(), sweeps=(payload, speed, noise, attitude),
        pickup=PickupResult({}), pickup_final_mass_kg={}, model=None, figures={}, flights=3,
        cached=0, unavailable={OFF: "no pick-up scenario", "feedforward": "no model"},
    )  # fmt: skip


def _not_told() -> ReportInputs:
    same = {"none": 1.0, "thesis": 0.9, "feedforward": 0.5, "oracle": 0.499}
    comp = compare({"exp_combined": same}, ("none", "thesis", "feedforward", "oracle"))
    speed = sweep(
        "speed", "x", (2.0, 1.0, 0.4), 1.0,
        [{"none": 1.0, "feedforward": 0.5}, {"none": 1.5, "feedforward": 0.6},
         {"none": 3.0, "feedforward": 0.9}],
    )  # fmt: skip
    attitude = sweep(
        "attitude", "s", (0.045, 0.09), 0.09,
        [{"none": 1.0, "feedforward": 0.1}, {"none": 1.1, "feedforward": 0.12}],
    )  # fmt: skip
    gyro = gyro_points("defaults", {0.0: 0.05, 0.5: 0.3, 1.0: 0.07}, yaw_only=True)
    gyro += gyro_points("variants", {0.0: 0.5, 1.0: 0.6})
    gyro += gyro_points("others", {0.5: 0.05, 2.0: 0.06})
    return ReportInputs(
        command="c", date_utc="d", commit="e", compare=comp, variants=comp,
        variant_scenarios=(), sweeps=(speed, attitude), pickup=pickup({OFF: 12.0, ON: 11.0}),
        pickup_final_mass_kg={OFF: 2.785, ON: 2.79}, model=None, figures={}, flights=1,
        cached=1, gyro=gyro, profile="ardupilot",
    )  # fmt: skip


def _methods_missing() -> ReportInputs:
    comp = compare({"s": {"none": 1.0, "feedforward": 0.1}}, ("none", "feedforward"))
    lonely = dataclasses.replace(comp, methods={"oracle": _only(comp.methods["none"], "oracle")})
    alone = [{"none": 1.0}, {"none": 1.4}]
    sweeps = (
        sweep("payload", "kg", (0.0, 0.5), 0.5, alone),
        sweep("speed", "x", (2.0, 1.0), 1.0, alone),
        sweep("noise", "x", (0.0, 1.0), 1.0, alone),
    )
    return ReportInputs(
        command="c", date_utc="d", commit="e", compare=lonely, variants=None,
        variant_scenarios=(), sweeps=sweeps, pickup=pickup({OFF: 3.0}),
        pickup_final_mass_kg={OFF: 2.785}, model=None, figures={}, flights=1, cached=0,
        profile="stiff",
    )  # fmt: skip


def _only(s: MethodSummary, name: str) -> MethodSummary:
    return dataclasses.replace(s, method=name)


def cases() -> dict[str, ReportInputs]:
    """Name -> the inputs of one document."""
    return {
        "full": _full(),
        "sparse": _sparse(),
        "mass not told": _not_told(),
        "methods missing": _methods_missing(),
    }


def render_cases() -> str:
    """Every case's document, each after a ``<!-- case: name -->`` line."""
    return "".join(f"<!-- case: {name} -->\n{render(i)}" for name, i in cases().items())


if __name__ == "__main__":
    GOLDEN.write_text(render_cases())
    print(f"wrote {GOLDEN}", file=sys.stderr)
