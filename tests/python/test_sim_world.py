"""The World API: lockstep time, the servo bus, corrections, payload events, sensors, truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavarm.sim.flight.physics_only import attach_goal_driver, run_physics_only
from uavarm.sim.flight.world import SimulationDiverged, World
from uavarm.sim.scenario.config import Scenario, scenario_from_table
from uavarm.sim.scenario.params import ControllerParams, SensorParams
from uavarm.sim.servos import protocol2 as p2


def test_advance_runs_whole_steps_and_control_at_100_hz() -> None:
    w = World(Scenario(), seed=0)
    w.advance_to(0.1011)
    assert w.physics.steps == 50
    assert w.t_s == pytest.approx(0.1)
    assert w.t_us == 100_000
    est = w.pop_estimates()
    assert len(est) == 10  # cycles at 0, 10, ..., 90 ms
    assert w.pop_estimates() == []
    p = w.scenario.sensors
    for e in est:
        assert e.t_s - p.delay_max_s - 1e-9 <= e.stamp_s <= e.t_s


def test_hover_holds_position() -> None:
    w = World(Scenario(), seed=3)
    w.advance_to(5.0)
    s = w.true_state()
    assert abs(s.pos_w_m[2] - 2.0) < 0.01
    assert math.hypot(s.pos_w_m[0], s.pos_w_m[1]) < 0.02
    assert w.end_effector_w_m()[2] == pytest.approx(s.pos_w_m[2] - 0.05 - 0.25, abs=0.005)


def test_bus_answers_firmware_bytes() -> None:
    w = World(Scenario(), seed=0)
    assert w.bus.servo(1) is w.servos[0] and w.bus.servo(2) is w.servos[1]
    ping = p2.build_packet(2, p2.INST_PING, b"")
    w.advance_to(0.01)
    w.bus.write(ping, w.t_us)
    w.advance_to(0.02)
    reply = w.bus.read_until(w.t_us)
    assert reply[:4] == p2.HEADER and reply[4] == 2
    assert int.from_bytes(reply[9:11], "little") == 350  # XL-320 model number


def test_correction_goes_through_the_adder() -> None:
    base = World(Scenario(), seed=1)
    tilted = World(Scenario(), seed=1)
    tilted.set_correction(0.0, math.radians(3.0), 0.0)
    for w in (base, tilted):
        w.advance_to(1.0)
    assert tilted.latest_corrected.pitch_rad - tilted.latest_command.pitch_rad == pytest.approx(
        math.radians(3.0)
    )
    # Pitching forward accelerates +x (the position loop then pulls back).
    assert tilted.true_state().pos_w_m[0] - base.true_state().pos_w_m[0] > 0.05


def test_position_offset_moves_the_tracker_not_the_nominal_reference() -> None:
    w = World(Scenario(), seed=1)
    w.advance_to(0.5)
    w.set_position_offset((0.2, 0.0, 0.0))
    w.advance_to(5.0)
    assert w.latest_reference.pos_w_m[0] == pytest.approx(0.2, abs=0.01)
    assert w.reference().pos_w_m[0] == pytest.approx(0.0, abs=1e-9)
    assert w.true_state().pos_w_m[0] == pytest.approx(0.2, abs=0.03)
    with pytest.raises(ValueError):
        w.set_position_offset((math.nan, 0.0, 0.0))


def _pick_up_flight(update_mass: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    sc = scenario_from_table(
        {
            "arm": {"m3_kg": 0.0},
            "controller": {"profile": "stiff"},
            "sensors": {"position_noise_m": 0.0, "position_bias_m": 0.0},
            "maneuver": [
                {"kind": "payload", "t": 2.0, "mass_kg": 0.4},
                {"kind": "payload", "t": 8.0, "mass_kg": 0.0},
            ],
        }
    )
    w = World(sc, seed=2)
    w.advance_to(1.99)
    empty_mass = w.mass_parameter_kg
    fz_empty = w.true_wrench().force_b_n[2]
    rows = []
    while w.t_s < 10.0:
        w.advance_to(w.t_s + 0.01)
        if update_mass:  # thesis 8.4: tell the controllers the new mass
            w.set_mass_parameter(empty_mass + w.true_state().payload_kg)
        s = w.true_state()
        rows.append((w.t_s, s.pos_w_m[2] - 2.0, s.payload_kg))
        if abs(w.t_s - 5.0) < 0.005:
            fz_held = w.true_wrench().force_b_n[2]
    t, dz, mass = (np.array(c) for c in zip(*rows, strict=True))
    return t, dz, mass, fz_empty, fz_held


def test_payload_pick_up_and_release() -> None:
    t, dz, mass, fz_empty, fz_held = _pick_up_flight(update_mass=False)
    assert np.all(mass[(t > 2.05) & (t < 7.95)] == pytest.approx(0.4))
    assert np.all(mass[t > 8.05] == 0.0)
    assert fz_held - fz_empty == pytest.approx(-0.4 * 9.81, abs=0.05)  # its weight on the UAV
    dip = dz[(t > 2.0) & (t < 8.0)]
    assert dip.min() < -0.05  # the pick-up pulls it down ...
    assert abs(dip[-1]) < 0.7 * abs(dip.min())  # ... and the integrator slowly recovers
    assert dz[(t > 8.0) & (t < 10.0)].max() > 0.02  # the release lets it jump up
    # With the mass parameter updated (thesis 8.4) the altitude hardly moves.
    t2, dz2, _, _, _ = _pick_up_flight(update_mass=True)
    assert np.abs(dz2[(t2 > 2.0) & (t2 < 8.0)]).max() < 0.3 * abs(dip.min())


def test_divergence_is_reported() -> None:
    w = World(Scenario(), seed=0)
    w.advance_to(0.1)
    w.physics.planar.uav.angular_velocity = 50.0  # an absurd kick
    with pytest.raises(SimulationDiverged):
        w.advance_to(2.0)


def test_sensor_noise_matches_its_settings() -> None:
    # The stiff profile: its 100 Hz attitude is the truth plus the stated noise (the other
    # profiles publish their estimator's attitude, tests/python/test_control_estimator.py).
    sensors = SensorParams(delay_min_s=0.0, delay_max_s=0.0)
    w = World(Scenario(sensors=sensors, controller=ControllerParams(profile="stiff")), seed=4)
    errs = []
    for k in range(300):
        w.advance_to((k + 1) * 0.01)
        est = w.latest_estimate
        truth = w.physics.snapshot
        errs.append((est.pos_w_m[0] - truth[0], est.roll_rad - truth[6]))
    e = np.asarray(errs)
    p = w.scenario.sensors
    # The sample is taken before the last step: allow its motion in the spread.
    assert np.std(e[:, 0]) == pytest.approx(p.position_noise_m, rel=0.25)
    assert np.std(e[:, 1]) == pytest.approx(p.attitude_noise_rad, rel=0.25)


def test_physics_only_oracle_beats_no_compensation() -> None:
    sc = scenario_from_table(
        {
            "arm": {"m3_kg": 0.5},
            "maneuver": [{"kind": "joint", "t": 1.0, "theta2_deg": 140.0, "duration": 1.0}],
        }
    )
    none = run_physics_only(sc, duration_s=5.0, seed=1)
    oracle = run_physics_only(sc, duration_s=5.0, seed=1, compensation="oracle")
    assert oracle.summary.x_m.peak < 0.5 * none.summary.x_m.peak
    with pytest.raises(ValueError):
        run_physics_only(sc, duration_s=1.0, compensation="thesis")


def test_goal_driver_moves_the_joint_through_the_registers() -> None:
    sc = scenario_from_table(
        {
            "arm": {"m3_kg": 0.2},
            "maneuver": [
                {
                    "kind": "joint",
                    "t": 0.6,
                    "theta1_deg": 30.0,
                    "theta2_deg": 160.0,
                    "duration": 0.8,
                },
            ],
        }
    )
    w = World(sc, seed=0)
    driver = attach_goal_driver(w, 0)
    w.advance_to(3.0)
    assert driver.write_errors == 0
    s = w.true_state()
    assert s.theta1_rad == pytest.approx(math.radians(30.0), abs=math.radians(1.5))
    assert s.theta2_rad == pytest.approx(math.radians(160.0), abs=math.radians(2.0))
