"""Experiment metrics on synthetic series: settling time, end-effector error, window, pooling."""

import math

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.sim.experiments.aggregate import summarize, summarize_method, with_ratios
from uavarm.sim.experiments.metrics import (
    RunMetrics,
    ee_error_m,
    ee_total_error_m,
    motion_end_s,
    run_metrics,
    settling_time_s,
)
from uavarm.sim.experiments.window import flight_duration_s, maneuver_timing
from uavarm.sim.flight.recorder import COLUMNS
from uavarm.sim.physics.step import joint_to_horn_rad
from uavarm.sim.scenario.config import scenario_from_table
from uavarm.sim.servos.xl320 import TICK_RAD

ARM = ArmParams()


def hover_series(n: int = 1000, dt: float = 0.01) -> dict[str, np.ndarray]:
    """UAV exactly at its reference (level, yaw 0), arm hanging straight down, goals = pose."""
    s = {c: np.zeros(n) for c in COLUMNS}
    s["t_s"] = np.arange(n) * dt
    for k in ("z_m", "ref_z_m"):
        s[k] = np.full(n, 2.0)
    s["theta2_rad"] = np.full(n, math.pi)
    s["ee_z_w_m"] = np.full(n, 2.0 - ARM.l1_m - ARM.l2_m)
    for col, joint, angle in (
        ("servo1_goal_tick", ARM.joint1, 0.0),
        ("servo2_goal_tick", ARM.joint2, math.pi),
    ):
        s[col] = np.full(n, joint_to_horn_rad(joint, angle) / TICK_RAD)
    return s


def test_settling_time_of_an_exponential_decay() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    tau = 2.0
    err = np.where(t < 5.0, 0.1, 0.1 * np.exp(-(t - 5.0) / tau))
    s = settling_time_s(t, err, 5.0, 0.01)
    assert s == pytest.approx(tau * math.log(10.0), abs=0.011)


def test_settling_counts_the_last_excursion_and_reports_unsettled() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    err = np.zeros_like(t)
    err[(t > 6.0) & (t < 6.5)] = 0.05  # leaves the band again after a first entry
    assert settling_time_s(t, err, 2.0, 0.02) == pytest.approx(4.5, abs=0.011)
    assert settling_time_s(t, np.zeros_like(t), 2.0, 0.02) == 0.0
    assert settling_time_s(t, np.full_like(t, 0.05), 2.0, 0.02) is None
    assert settling_time_s(t, np.zeros_like(t), 50.0, 0.02) is None  # no data after from_s


def test_ee_error_is_zero_at_reference_and_follows_a_displacement() -> None:
    s = hover_series()
    assert np.max(ee_error_m(s)) == pytest.approx(0.0, abs=1e-12)
    assert np.max(ee_total_error_m(s, ARM)) < 1e-3  # tick quantisation only
    s["x_m"] = s["x_m"] + 0.1
    s["ee_x_w_m"] = s["ee_x_w_m"] + 0.1
    assert ee_error_m(s) == pytest.approx(np.full(1000, 0.1))


def test_ee_error_of_a_tilt_about_the_reference_position() -> None:
    s = hover_series()
    pitch = math.radians(5.0)
    hang = ARM.l1_m + ARM.l2_m
    s["pitch_rad"] = np.full(1000, pitch)
    # R (0, 0, -hang): pitching about y moves a point below B toward -x.
    s["ee_x_w_m"] = np.full(1000, -hang * math.sin(pitch))
    s["ee_z_w_m"] = np.full(1000, 2.0 - hang * math.cos(pitch))
    expected = 2.0 * hang * math.sin(pitch / 2.0)
    assert ee_error_m(s) == pytest.approx(np.full(1000, expected), rel=1e-9)


def test_ee_error_uses_the_reference_yaw() -> None:
    s = hover_series()
    s["theta2_rad"] = np.full(1000, math.pi / 2)  # link horizontal toward +x_M
    s["ee_x_w_m"] = np.full(1000, ARM.l2_m)
    s["ee_z_w_m"] = np.full(1000, 2.0 - ARM.l1_m)
    assert np.max(ee_error_m(s)) == pytest.approx(0.0, abs=1e-12)
    s["ref_yaw_rad"] = np.full(1000, 0.1)  # the UAV is 0.1 rad off its yaw reference
    assert ee_error_m(s) == pytest.approx(np.full(1000, 2 * ARM.l2_m * math.sin(0.05)))


def test_motion_end_follows_the_last_goal_change() -> None:
    s = hover_series()
    s["servo2_goal_tick"][400:] += 5.0
    assert motion_end_s(s, 1.0) == pytest.approx(4.0)
    assert motion_end_s(s, 6.0) == 6.0


def test_run_metrics_window_rms_and_peak() -> None:
    s = hover_series()
    s["err_x_m"][300:350] = 0.1  # inside the window [2, 4 + 3]
    s["err_x_m"][900:] = 0.5  # after it: not in the RMS, but the flight does not settle
    m = run_metrics(s, ARM, 2.0, 4.0, 3.0)
    assert m.window_start_s == 2.0 and m.window_end_s == pytest.approx(7.0)
    assert m.samples == 501
    assert m.rms_x_m == pytest.approx(0.1 * math.sqrt(50 / 501))
    assert m.peak_x_m == pytest.approx(0.1)
    assert m.settle_s is None
    assert max(m.joint_lag_peak_rad) < 2e-3  # goals equal the pose up to one tick
    assert RunMetrics.from_dict(m.to_dict()) == m
    s["theta2_rad"][500:510] += 0.1  # the servo lags its goal for 0.1 s
    assert run_metrics(s, ARM, 2.0, 4.0, 3.0).joint_lag_peak_rad[1] == pytest.approx(0.1, abs=2e-3)
    with pytest.raises(ValueError, match="no samples"):
        run_metrics(s, ARM, 50.0, 60.0, 3.0)


def test_maneuver_timing_and_flight_duration() -> None:
    moves = [
        {"kind": "joint", "t": 1.0, "theta2_deg": 150.0, "duration": 1.0},
        {"kind": "joint", "t": 2.5, "theta2_deg": 180.0},  # the [sim] limits decide
    ]
    sc = scenario_from_table({"sim": {"duration_s": 5.0}, "maneuver": moves})
    timing = maneuver_timing(sc)
    # Trapezoid at 1.5 rad/s and 6 rad/s^2 over 30 deg: 0.5236 / 1.5 + 1.5 / 6 s.
    assert timing.start_s == 1.0
    assert timing.end_s == pytest.approx(2.5 + math.radians(30.0) / 1.5 + 0.25)
    assert flight_duration_s(sc) == pytest.approx(timing.end_s + 6.0)
    with_pickup = scenario_from_table(
        {"maneuver": [*moves, {"kind": "payload", "t": 4.0, "mass_kg": 0.2}]}
    )
    assert maneuver_timing(with_pickup).end_s == 4.0  # instantaneous, but the last
    with pytest.raises(ValueError, match="no maneuver"):
        maneuver_timing(scenario_from_table({}))


def metrics(rms_x: float, samples: int, settle: float | None, peak_x: float = 0.1) -> RunMetrics:
    return RunMetrics(
        rms_x_m=rms_x, rms_y_m=0.01, rms_z_m=0.001, rms_yaw_rad=0.001,
        peak_x_m=peak_x, peak_y_m=0.02, peak_z_m=0.002, peak_yaw_rad=0.002,
        rms_pos_m=rms_x, ee_rms_m=rms_x, ee_peak_m=peak_x, ee_total_rms_m=rms_x,
        ee_total_peak_m=peak_x, settle_s=settle, settle_yaw_s=0.0, settle_z_s=0.0,
        window_start_s=1.0, window_end_s=10.0, motion_end_s=7.0, planned_end_s=7.0,
        flight_end_s=13.0, samples=samples, joint_speed_peak_rad_s=(0.1, 1.0),
        joint_lag_peak_rad=(0.01, 0.02), correction_tilt_peak_rad=0.0,
        correction_yaw_peak_rad=0.0,
    )  # fmt: skip


def test_pooling_weights_by_samples_and_counts_unsettled_runs() -> None:
    s = summarize_method("none", [metrics(0.1, 100, 2.0), metrics(0.2, 300, None, 0.3)])
    assert s.rms["rms_x_m"] == pytest.approx(math.sqrt((100 * 0.01 + 300 * 0.04) / 400))
    assert s.peak["peak_x_m"] == 0.3
    assert s.unsettled_runs == 1
    assert s.settle_s == pytest.approx((2.0 + 6.0) / 2)  # unsettled: the 6 s it had left
    assert s.settle_max_s == 6.0


def test_ratios_to_none() -> None:
    out = summarize({"none": [metrics(0.1, 100, 2.0)], "feedforward": [metrics(0.02, 100, 1.0)]})
    assert out["feedforward"].ratio_to_none["rms_x_m"] == pytest.approx(0.2)
    assert out["feedforward"].ratio_to_none["settle_s"] == pytest.approx(0.5)
    assert out["none"].ratio_to_none["rms_x_m"] == pytest.approx(1.0)
    no_base = with_ratios({"oracle": out["feedforward"]})
    assert no_base["oracle"].ratio_to_none["rms_x_m"] is None
    zero = summarize({"none": [metrics(0.1, 100, 0.0)], "oracle": [metrics(0.01, 100, 0.0)]})
    assert zero["oracle"].ratio_to_none["settle_s"] is None  # 0 / 0 is undefined
    assert "thesis" not in summarize({"none": [metrics(0.1, 10, 0.0)], "thesis": []})
