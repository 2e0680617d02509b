"""The results document's findings (sim/experiments/findings.py): every verdict branch.

The summaries and sweeps are built by hand, so each number a finding holds can be checked
against the arithmetic that defines it.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from report_cases import metrics, pickup

from uavarm.sim.experiments.aggregate import MethodSummary
from uavarm.sim.experiments.compare import collect
from uavarm.sim.experiments.findings import (
    ATTITUDE_LIMIT_GROWTH,
    CORRECTING_TILT_RAD,
    NOT_UPDATED_LABEL,
    UPDATED_LABEL,
    AttitudeFinding,
    NoiseFinding,
    PayloadFinding,
    SpeedFinding,
    attitude_finding,
    floor_finding,
    gyro_scenario_pairs,
    gyro_verdict,
    is_px4_gazebo_level,
    limit_contributions,
    model_gap_finding,
    noise_finding,
    payload_finding,
    pickup_finding,
    speed_finding,
    sweep_finding,
    target_finding,
)
from uavarm.sim.experiments.gyro import PX4_GAZEBO_GYRO_DENSITY, GyroPoint
from uavarm.sim.experiments.limits import PickupResult, Sweep, SweepResult
from uavarm.sim.experiments.methods import MethodSpec
from uavarm.sim.experiments.runs import RunOutcome, RunSpec
from uavarm.sim.scenario.config import scenario_from_table

BASE = scenario_from_table({"name": "b"})


def ms(method: str, ee: float = 0.1, settle: float = 2.0, **kw: float) -> MethodSummary:
    """A summary whose RMS fields are ``ee`` unless given; ratios and floors from ``kw``."""
    rms = {f: ee for f in ("rms_x_m", "rms_y_m", "rms_z_m", "rms_yaw_rad", "rms_pos_m",
                           "ee_rms_m", "ee_total_rms_m")}  # fmt: skip
    rms.update({k: v for k, v in kw.items() if k in rms})
    ratios: dict[str, float | None] = {
        k[len("ratio_") :]: v for k, v in kw.items() if k.startswith("ratio_")
    }
    floor = {k: v for k, v in kw.items() if k.startswith("quiet_")}
    unsettled = int(kw.get("unsettled", 0))
    return MethodSummary(method, 2, rms, {}, settle, settle, 0.0, 0.0, unsettled, ratios, floor)


def sweep(
    name: str,
    values: tuple[float, ...],
    ee: dict[str, list[float]],
    default: int = 0,
    **kw: object,
) -> SweepResult:
    """A sweep of ``ee`` (method -> end-effector RMS per value); ``kw``: more SweepResult."""
    scenarios = tuple(
        BASE if i == default else dataclasses.replace(BASE, name=f"b@{name}={v:g}")
        for i, v in enumerate(values)
    )
    by_value = tuple(
        {m: ms(m, ys[i]) for m, ys in ee.items() if not math.isnan(ys[i])}
        for i in range(len(values))
    )
    fields: dict[str, object] = {
        "joint_speed_rad_s": tuple((0.5, 1.0 + i) for i in range(len(values))),
        "joint_lag_rad": tuple((0.01, 0.02 * (i + 1)) for i in range(len(values))),
        "stretch_s": tuple(0.1 * i for i in range(len(values))),
    }
    fields.update(kw)
    return SweepResult(Sweep(name, name, "x", values, scenarios), by_value, **fields)  # type: ignore[arg-type]


# --- issue 17's target -------------------------------------------------------------------


def _target(ff_ratio: float, **ff: float) -> MethodSummary:
    return ms("feedforward", ratio_rms_x_m=ff_ratio, ratio_rms_y_m=ff_ratio,
              ratio_rms_yaw_rad=ff_ratio, **ff)  # fmt: skip


def test_target_met_needs_every_quantity_settling_and_unsettled_runs() -> None:
    none = ms("none")
    assert target_finding({"none": none}) is None
    met = target_finding({"none": none, "feedforward": _target(0.08, settle=1.0)})
    assert met is not None and met.met and met.settle_not_longer
    assert [(q.quantity, q.ratio_to_none, q.met) for q in met.quantities] == [
        ("x", 0.08, True), ("y", 0.08, True), ("yaw", 0.08, True)]  # fmt: skip
    yaw_only = target_finding({"none": none, "feedforward": _target(0.2)})
    assert yaw_only is not None and not yaw_only.met
    assert [q.met for q in yaw_only.quantities] == [False, False, True]
    slower = target_finding({"none": none, "feedforward": _target(0.08, settle=2.5)})
    assert slower is not None and not slower.met and not slower.settle_not_longer
    more_unsettled = target_finding({"none": none, "feedforward": _target(0.08, unsettled=1)})
    assert more_unsettled is not None and not more_unsettled.met
    missing = ms("feedforward")  # no ratio (no baseline): not met
    check = target_finding({"none": none, "feedforward": missing})
    assert check is not None and not check.met and check.quantities[0].ratio_to_none is None


# --- the floor and the model gap ---------------------------------------------------------


def test_floor_pools_the_methods_and_names_the_best() -> None:
    assert floor_finding({"none": ms("none")}) is None  # nothing measured before the motion
    f = floor_finding({
        "none": ms("none", 0.2, quiet_rms_pos_m=0.003, quiet_rms_yaw_rad=0.001),
        "oracle": ms("oracle", 0.05, quiet_rms_pos_m=0.004),
    })  # fmt: skip
    assert f is not None
    assert f.uav_floor_rms_m == pytest.approx(math.sqrt((0.003**2 + 0.004**2) / 2))
    assert f.ee_floor_rms_m is None
    assert (f.best_method, f.best_rms_pos_m) == ("oracle", 0.05)
    assert f.yaw is not None and f.yaw.floor_rms_rad == pytest.approx(0.001)
    assert f.yaw.best_method == "oracle"


def test_model_gap_counts_above_two_percent_of_none() -> None:
    assert model_gap_finding({"none": ms("none"), "oracle": ms("oracle")}) is None
    big = model_gap_finding(
        {"none": ms("none", 1.0), "oracle": ms("oracle", 0.1), "feedforward": ms("ff", 0.28)}
    )
    assert big is not None and big.gap_m == pytest.approx(0.18)
    assert big.share_of_removed_pct == pytest.approx(20.0)  # 0.18 of the 0.9 removed
    small = model_gap_finding(
        {"none": ms("none", 1.0), "oracle": ms("oracle", 0.1), "feedforward": ms("ff", 0.11)}
    )
    assert small is not None and small.share_of_removed_pct is None


# --- the pick-up -------------------------------------------------------------------------


def test_pickup_rows_and_the_mass_update_verdicts() -> None:
    p = pickup({NOT_UPDATED_LABEL: 10.0, UPDATED_LABEL: None})
    f = pickup_finding(p, {NOT_UPDATED_LABEL: 2.8, UPDATED_LABEL: 3.1})
    assert (f.scenario_name, f.payload_kg, f.pickup_t_s) == ("exp_pickup", 0.3, 4.0)
    off, on = f.rows
    assert (off.runs, off.unsettled_runs, off.settle_z_s) == (2, 0, pytest.approx(15.0))
    assert on.unsettled_runs == 2 and math.isnan(on.settle_z_s)
    assert on.time_left_s == pytest.approx(13.0 - 7.2)  # the shorter of the two runs
    assert on.final_mass_kg == 3.1
    v = f.verdict
    assert v is not None and v.changed and v.true_mass_kg == pytest.approx(3.1)
    assert v.not_updated_settle_z_s == pytest.approx(15.0)
    not_told = pickup_finding(p, {NOT_UPDATED_LABEL: 2.8, UPDATED_LABEL: 2.805})
    assert not_told.verdict is not None and not not_told.verdict.changed
    assert pickup_finding(p, {NOT_UPDATED_LABEL: 2.8}).verdict is None
    empty = pickup_finding(PickupResult({}), {})
    assert empty.rows == () and empty.verdict is None and empty.scenario_name is None


# --- the sweeps (what limit_explanation used to decide) ----------------------------------


def test_trends_and_a_sweep_without_a_detail() -> None:
    sw = sweep("other", (1.0, 2.0), {"none": [0.1, 0.3], "oracle": [0.0, 0.1],
                                     "thesis": [math.nan, 0.2]})  # fmt: skip
    f = sweep_finding(sw)
    assert (f.first_value, f.last_value, f.detail) == (1.0, 2.0, None)
    none, oracle, thesis = f.trends
    assert none.ran and none.growth == pytest.approx(3.0)
    assert oracle.ran and math.isnan(oracle.growth)  # from zero: no growth factor
    assert not thesis.ran and math.isnan(thesis.growth)


def test_payload_oracle_share_and_arm_tracking() -> None:
    sw = sweep("payload", (0.0, 0.5), {"none": [0.1, 0.2], "oracle": [0.01, 0.05]}, default=1)
    f = sweep_finding(sw).detail
    assert isinstance(f, PayloadFinding)
    assert f.oracle_left_pct == pytest.approx(25.0)
    t = f.tracking
    assert t is not None and t.best_method == "oracle"
    assert (t.uav_first_rms_m, t.uav_last_rms_m) == (0.01, 0.05)
    assert (t.joint2_lag_first_rad, t.joint2_lag_last_rad) == (0.02, 0.04)
    alone = payload_finding(sweep("payload", (0.0, 0.5), {"feedforward": [0.1, math.nan]}))
    assert alone == PayloadFinding(None, None)  # no oracle and none; nothing flown at the end


def test_speed_growth_branches() -> None:
    hurts = speed_finding(
        sweep("speed", (2.0, 0.5), {"none": [0.1, 0.2], "feedforward": [0.01, 0.05],
                                    "oracle": [0.01, 0.015]}, stretch_s=(0.0, math.nan))
    )  # fmt: skip
    assert isinstance(hurts, SpeedFinding)
    assert hurts.joint2_peak_speed_rad_s == ((2.0, 1.0), (0.5, 2.0))
    assert hurts.max_stretch_s == 0.0  # the NaN left out
    g = hurts.growth
    assert g is not None and g.none_growth == pytest.approx(2.0)
    assert g.others == (("feedforward", pytest.approx(5.0)), ("oracle", pytest.approx(1.5)))
    assert g.faster_hurts == ("feedforward",)
    fine = speed_finding(sweep("speed", (2.0, 0.5), {"none": [0.1, 0.2], "oracle": [0.1, 0.1]}))
    assert fine.growth is not None and fine.growth.faster_hurts == ()
    assert speed_finding(sweep("speed", (2.0, 0.5), {"none": [0.1, 0.2]})).growth is None
    assert speed_finding(sweep("speed", (2.0, 0.5), {"oracle": [0.1, 0.2]})).growth is None


def test_noise_shares_and_who_switched_off() -> None:
    tilts = (
        {"none": 0.1, "feedforward": 0.05, "oracle": 0.05, "thesis": CORRECTING_TILT_RAD},
        {},
        {"feedforward": 0.001, "oracle": 0.04, "thesis": 0.0},
    )
    sw = sweep("noise", (0.0, 1.0, 10.0), {
        "none": [0.1, 0.125, 0.2], "feedforward": [0.01, 0.02, 0.1],
        "oracle": [math.nan, 0.02, 0.05], "thesis": [0.1, 0.0, 0.1],
    }, correction_peak_rad=tilts)  # fmt: skip
    f = noise_finding(sw)
    assert isinstance(sweep_finding(sw).detail, NoiseFinding)
    assert f.second_value == 1.0
    # Only methods flown without noise and with a positive error at 1x have a share.
    assert [s.method for s in f.shares] == ["none", "feedforward"]
    assert f.shares[0].noise_share_pct == pytest.approx(20.0)
    assert f.shares[1].change_at_last_pct == pytest.approx(900.0)
    # none never counts; thesis did not correct above the threshold at the first value.
    assert [(t.method, t.switched_off) for t in f.tilts] == [
        ("feedforward", True), ("oracle", False)]  # fmt: skip
    assert noise_finding(dataclasses.replace(sw, correction_peak_rad=())).tilts == ()


def test_attitude_branches() -> None:
    def att(oracle: list[float]) -> AttitudeFinding | None:
        return attitude_finding(sweep("attitude", (0.05, 0.1), {"none": [1, 1], "oracle": oracle}))

    limits = att([0.01, 0.01 * (ATTITUDE_LIMIT_GROWTH + 0.5)])
    assert limits is not None and limits.bandwidth_limits
    assert limits.oracle_growth == pytest.approx(2.0)
    flat = att([0.01, 0.012])
    assert flat is not None and not flat.bandwidth_limits
    assert attitude_finding(sweep("attitude", (0.05, 0.1), {"none": [1.0, 1.0]})) is None
    assert sweep_finding(sweep("attitude", (0.05, 0.1), {"none": [1.0, 1.0]})).detail is None


# --- where the limits come from ----------------------------------------------------------


def test_contributions_are_differences_sorted_largest_first() -> None:
    summaries = {
        "none": ms("none", 1.0),
        "feedforward": ms("feedforward", 0.2, quiet_ee_rms_m=0.003),
        "oracle": ms("oracle", 0.15),
    }
    ee = {"feedforward": [0.1, 0.2, 0.4], "oracle": [0.1, 0.12, 0.2]}
    sweeps = (
        sweep("attitude", (0.05, 0.09, 0.13), ee, default=1),
        sweep("noise", (0.0, 1.0, 10.0), ee, default=1),
        sweep("speed", (2.0, 1.0, 0.5), ee, default=1),
    )
    got = limit_contributions(summaries, sweeps)
    ff = [c for c in got if c.method == "feedforward"]
    by = {c.source: c for c in ff}
    assert by["attitude"].values == (0.09, 0.05)
    assert by["attitude"].added_ee_rms_m == pytest.approx(0.1)
    assert by["noise"].added_ee_rms_m == pytest.approx(0.1)
    assert by["speed"].values == (0.5, 1.0) and by["speed"].added_ee_rms_m == pytest.approx(0.2)
    assert math.isnan(by["tracking"].added_ee_rms_m)  # no payload sweep
    assert by["model"].added_ee_rms_m == pytest.approx(0.05)
    assert by["floor"].added_ee_rms_m == 0.003
    finite = [c.added_ee_rms_m for c in ff if math.isfinite(c.added_ee_rms_m)]
    assert finite == sorted(finite, reverse=True)
    assert "model" not in {c.source for c in got if c.method == "oracle"}
    assert limit_contributions({"none": ms("none")}, sweeps) == ()


# --- the gyro-noise study ----------------------------------------------------------------


def _point(set_name: str, factor: float, ff_scale: float) -> GyroPoint:
    name = "s" if factor == 1.0 else f"s@gyro={factor:g}x"
    sc = dataclasses.replace(BASE, name=name)
    outs = [
        RunOutcome(RunSpec(sc, MethodSpec(m), seed), f"{m}{seed}", metrics(k, seed))
        for m, k in (("none", 1.0), ("feedforward", ff_scale))
        for seed in (1, 2)
    ]
    result = collect(outs, (MethodSpec("none"), MethodSpec("feedforward")), (1, 2))
    return GyroPoint(set_name, factor, 1e-4 * factor, result)


@pytest.mark.parametrize(
    ("scales", "holds", "met"),
    [
        ({0.0: 0.05, 1.0: 0.05}, "everywhere", (0.0, 1.0)),
        ({0.0: 0.5, 1.0: 0.5}, "nowhere", ()),
        ({0.0: 0.05, 0.5: 0.05, 1.0: 0.5}, "up_to", (0.0, 0.5)),
        ({0.0: 0.05, 0.5: 0.5, 1.0: 0.05}, "mixed", (0.0, 1.0)),
    ],
)
def test_gyro_verdicts(scales: dict[float, float], holds: str, met: tuple[float, ...]) -> None:
    v = gyro_verdict([_point("defaults", f, k) for f, k in scales.items()])
    assert v is not None and v.set_name == "defaults"
    assert v.holds == holds and v.met_factors == met


def test_gyro_without_a_judgement_levels_and_pairs() -> None:
    empty = collect([], (MethodSpec("none"),), (1,))
    assert gyro_verdict([GyroPoint("x", 0.0, 0.0, empty)]) is None
    assert is_px4_gazebo_level(PX4_GAZEBO_GYRO_DENSITY * 1.001)
    assert not is_px4_gazebo_level(PX4_GAZEBO_GYRO_DENSITY * 1.01)
    points = [_point("defaults", 0.0, 0.05), _point("defaults", 1.0, 0.2), _point("v", 1.0, 0.1)]
    pairs = gyro_scenario_pairs(points)
    assert [(p.set_name, p.scenario) for p in pairs] == [("defaults", "s")]  # v has no 0x
    assert pairs[0].without_noise is not None and "feedforward" in pairs[0].without_noise
    assert pairs[0].floor_yaw_rms_rad == pytest.approx(0.0004)
