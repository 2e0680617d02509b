"""The yaw target against the gyro noise (sim/experiments/gyro.py and its report section)."""

import dataclasses
import math

import pytest
from test_experiments_compare import synthetic

from uavarm.sim.experiments.compare import collect
from uavarm.sim.experiments.gyro import (
    PX4_GAZEBO_GYRO_DENSITY,
    GyroPoint,
    collect_gyro,
    gyro_noise_density,
    gyro_specs,
    make_gyro_set,
)
from uavarm.sim.experiments.methods import MethodSpec
from uavarm.sim.experiments.variants import with_gyro_noise_factor
from uavarm.sim.scenario.config import scenario_from_table


def test_only_the_gyro_noise_is_scaled() -> None:
    base = scenario_from_table({"name": "s"})
    s = base.sensors
    # White noise drawn once per attitude-loop sample (250 Hz): density = sigma / sqrt(125 Hz).
    assert gyro_noise_density(base) == pytest.approx(s.gyro_noise_rad_s / math.sqrt(125.0))
    half = with_gyro_noise_factor(base, 0.5)
    assert half.name == "s@gyro=0.5x"
    assert half.sensors.gyro_noise_rad_s == pytest.approx(0.5 * s.gyro_noise_rad_s)
    for name in ("position_noise_m", "velocity_noise_mps", "attitude_noise_rad", "delay_max_s"):
        assert getattr(half.sensors, name) == getattr(s, name)
    assert with_gyro_noise_factor(base, 1.0) is base  # the cache finds the base runs again
    assert with_gyro_noise_factor(base, 0.0).sensors.gyro_noise_rad_s == 0.0


def test_the_study_adds_the_px4_gazebo_level_and_flies_no_factor_one() -> None:
    a, b = scenario_from_table({"name": "a"}), scenario_from_table({"name": "b"})
    full = make_gyro_set("defaults", "compare", (a, b), quick=False)
    px4 = round(PX4_GAZEBO_GYRO_DENSITY / gyro_noise_density(a), 3)
    assert full.factors == (0.0, 0.5, px4, 1.0) and 0.5 < px4 < 1.0
    assert full.density(px4) == pytest.approx(PX4_GAZEBO_GYRO_DENSITY, rel=1e-3)
    assert [s.name for s in full.scenarios[1]] == ["a@gyro=0.5x", "b@gyro=0.5x"]
    assert make_gyro_set("defaults", "compare", (a,), quick=True).factors == (0.0, 1.0)

    methods = tuple(MethodSpec(m) for m in ("none", "thesis", "feedforward", "oracle"))
    methods += (MethodSpec("none", {"mass_update": False}, label="no mass update"),)
    specs = gyro_specs((full,), methods, (1, 2), None)
    # 3 factors other than 1 x 2 scenarios x 2 seeds x (none, feedforward)
    assert len(specs) == 3 * 2 * 2 * 2
    assert {s.method.name for s in specs} == {"none", "feedforward"}
    assert {s.group for s in specs} == {"gyro:defaults:0", "gyro:defaults:0.5",
                                        f"gyro:defaults:{px4:g}"}  # fmt: skip
    assert all(s.scenario.name.endswith("x") for s in specs)


def test_report_says_up_to_which_gyro_noise_the_target_holds() -> None:
    from uavarm.sim.experiments.findings import target_finding
    from uavarm.sim.experiments.limits import PickupResult
    from uavarm.sim.experiments.report import ReportInputs, render
    from uavarm.sim.experiments.report_limits import gyro_section

    base = scenario_from_table({"name": "s"})
    gs = make_gyro_set("variants", "variants", (base,), quick=True)
    good = {"none": 1.0, "feedforward": 0.08, "thesis": 0.5}  # issue 17: 90 % x, y; 75 % yaw
    bad = {"none": 1.0, "feedforward": 0.3}
    outcomes = synthetic(good, "gyro:variants:0", scenario_name="s@gyro=0x") + synthetic(
        bad, "variants"
    )
    methods = tuple(MethodSpec(m) for m in ("none", "thesis", "feedforward"))
    points = collect_gyro((gs,), outcomes, methods, (1, 2))
    assert [(p.set_name, p.factor) for p in points] == [("variants", 0.0), ("variants", 1.0)]
    assert set(points[0].result.methods) == {"none", "feedforward"}  # thesis is not studied
    assert points[0].density == 0.0
    assert points[1].density == pytest.approx(gyro_noise_density(base))
    check0, check1 = (target_finding(p.result.methods) for p in points)
    assert check0 is not None and check0.met and check1 is not None and not check1.met

    inputs = ReportInputs(
        command="c", date_utc="d", commit="e", compare=points[1].result, variants=None,
        variant_scenarios=(), sweeps=(), pickup=PickupResult({}), pickup_final_mass_kg={},
        model=None, figures={}, flights=1, cached=0, gyro=points,
    )  # fmt: skip
    text = gyro_section(inputs.gyro)
    assert "the target holds up to 0x the default gyro noise and not from 1x on." in text
    assert "| variants | 0x | 0.00e+00 | 0.0573 | 0.0046 | -92 % | -92 % | -92 % | met |" in text
    assert "| variants | 1x |" in text and "| -70 % | -70 % | -70 % | not met |" in text
    assert f"{PX4_GAZEBO_GYRO_DENSITY:.2e}" in text
    assert 'Section 4 ("Yaw and the gyro noise")' in render(inputs)
    assert "Yaw and the gyro noise" not in render(dataclasses.replace(inputs, gyro=()))
    # Per scenario: the 0x runs (named s@gyro=0x) line up with the 1x runs of scenario s.
    assert "| variants | s | 0.0573 | 0.0046 | -92 % | 0.0573 | 0.0172 | -70 % | - |" in text
    assert "feedforward yaw deg, 0x" in text
    alone = gyro_section(points[1:])
    assert "Per scenario" not in alone  # one level only: nothing to set side by side
    px4 = GyroPoint("defaults", 0.758, PX4_GAZEBO_GYRO_DENSITY, collect([], methods, (1, 2)))
    text = gyro_section((px4,))
    assert "| defaults | 0.758x (PX4 Gazebo) | 3.39e-04 | not run | not run |" in text
