"""The arm's yaw reaction to the UAV's roll and pitch accelerations, and its prediction."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.host.arm.dynamics import arm_inertia_b, combine_with_uav
from uavarm.host.correct import CorrectionConfig, make_corrector
from uavarm.host.correct.attitude_loop import AttitudeLoop, attitude_loop_from_config
from uavarm.host.correct.base import Corrector
from uavarm.host.correct.coupling import AttitudeResponse, yaw_torque_of_base_acceleration
from uavarm.host.cycle import (
    AttitudeSetpoint,
    Correction,
    Snapshot,
    UavStateEstimate,
    VehicleInertia,
    WrenchPreview,
    WrenchSample,
)
from uavarm.sim.control.attitude import AttitudeController
from uavarm.sim.control.types import AttitudeCommand
from uavarm.sim.physics.armdyn import ArmModel, arm_masses
from uavarm.sim.physics.rotation import rot_zyx
from uavarm.sim.scenario.config import load_scenario
from uavarm.sim.scenario.params import ControllerParams, UavParams
from uavarm.sim.wholestack.compensation import correction_options

REPO = Path(__file__).resolve().parents[2]
UAV = UavParams()
ARM = ArmParams(m3_kg=0.5)


def stepped(corr: Corrector, snap: Snapshot, state: UavStateEstimate) -> Correction:
    """Step ``corr`` on ``snap`` with the flight stack's ``state`` in it."""
    return corr.step(replace(snap, state=state))


def loop_of(inertia: tuple[float, float, float]) -> AttitudeLoop:
    """The attitude loop as the whole-stack simulation configures the daemon with it."""
    px4 = load_scenario(REPO / "configs" / "thesis_x_swing.toml")
    scenario = replace(px4, controller=replace(px4.controller, profile="stiff"))
    options = {**correction_options(scenario), "uav_jxx_kgm2": inertia[0],
               "uav_jyy_kgm2": inertia[1], "uav_jzz_kgm2": inertia[2]}  # fmt: skip
    loop = attitude_loop_from_config(CorrectionConfig(**options))
    assert loop is not None
    return loop


def test_the_yaw_reaction_of_a_rolling_uav_matches_the_multibody_arm() -> None:
    # The simulator's own multibody arm (sim/armdyn), joints held, on a UAV turning about the
    # combined centre of mass (B accelerates by -alpha x r_c), gravity off: the rotors' yaw
    # torque that keeps yaw still is n_z. The whole vehicle's tensor about r_c gives it; the
    # arm's tensor about B (what one might take) is off by about 20 %.
    sim_arm = ArmModel(arm_masses(ARM))
    for theta1, theta2 in ((0.3, math.radians(140.0)), (-2.0, math.radians(215.0))):
        combined = combine_with_uav(ARM, theta1, theta2, UAV.mass_kg, np.diag(UAV.inertia_kgm2))
        r_c = combined.com_b_m
        for alpha in ((1.0, 0.0, 0.0), (0.0, -2.0, 0.0), (0.7, 0.4, 0.0)):
            a = np.array(alpha)
            acc_b = tuple(float(v) for v in -np.cross(a, r_c))
            loads = sim_arm.loads(
                rot_zyx(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (theta1, theta2, 0.0, 0.0),
                acc_b, alpha, 0.0, 0.0, 0.0,
            )  # fmt: skip
            disturbance = -loads.n_b[2]
            got = yaw_torque_of_base_acceleration(combined.inertia_c_kgm2, a[:2])
            assert abs(disturbance) > 1e-3
            assert got == pytest.approx(disturbance, rel=0.01)
            arm_only = yaw_torque_of_base_acceleration(arm_inertia_b(ARM, theta1, theta2), a[:2])
            assert abs(arm_only - disturbance) > 0.1 * abs(disturbance)
    # Hanging straight down the arm has no products of inertia with z: nothing to cancel.
    down = combine_with_uav(ARM, 0.0, math.pi, UAV.mass_kg, np.diag(UAV.inertia_kgm2))
    assert yaw_torque_of_base_acceleration(down.inertia_c_kgm2, np.array([3.0, -2.0])) == (
        pytest.approx(0.0, abs=1e-12)
    )


def fly_axis(commands: np.ndarray, j_true: float, motor_s: float) -> np.ndarray:
    """The simulator's attitude controller on one rigid axis: alpha every 10 ms.

    Roll only; physics at 500 Hz, the controller at 250 Hz holding its torque, the rotors'
    first-order lag at the physics rate (as sim/physics applies it).
    """
    p = ControllerParams()
    ctrl = AttitudeController(p, UAV.inertia_kgm2, (5.0, 5.0, 5.0))
    dt = 0.002
    alpha_m = 1.0 - math.exp(-dt / motor_s)
    angle = rate = torque = 0.0
    commanded = (0.0, 0.0, 0.0)
    out = []
    step = 0
    for roll in commands:
        cmd = AttitudeCommand(float(roll), 0.0, 0.0, 30.0)
        for _ in range(5):  # 10 ms per command sample
            if step % 2 == 0:  # every 4 ms, across command samples
                commanded = ctrl.update(0.004, cmd, (angle, 0.0, 0.0), (rate, 0.0, 0.0))
            step += 1
            torque += alpha_m * (commanded[0] - torque)
            acc = torque / j_true
            rate += acc * dt
            angle += rate * dt
        out.append(acc)
    return np.array(out)


def test_the_attitude_response_follows_the_flight_controller() -> None:
    # The model of the configured loop against the simulator's controller on a rigid axis
    # that carries the arm too (its inertia above the nominal one the board is tuned for).
    loop = loop_of(UAV.inertia_kgm2)
    j_true = UAV.inertia_kgm2[0] + 0.03
    t = np.arange(200) * 0.01
    commands = np.where(t >= 0.3, 0.02, 0.0) + 0.01 * np.sin(2.0 * math.pi * 1.5 * t)
    commands[t < 0.3] = 0.0
    truth = fly_axis(commands, j_true, UAV.motor_time_constant_s)
    model = AttitudeResponse(loop, UAV.motor_time_constant_s)
    predicted = []
    for k, roll in enumerate(commands):
        model.advance(k * 10_000, (float(roll), 0.0), (j_true, j_true))
        predicted.append(model.acceleration_ahead(0.01, (j_true, j_true))[0])
    err = np.array(predicted) - truth
    assert np.sqrt(np.mean(truth**2)) > 0.2  # the command really moves the UAV
    assert np.sqrt(np.mean(err**2)) < 0.15 * np.sqrt(np.mean(truth**2))
    assert np.corrcoef(predicted, truth)[0, 1] > 0.98
    # Without the rotors' lag in the model the prediction is clearly worse.
    fast = AttitudeResponse(loop, 0.0)
    no_lag = []
    for k, roll in enumerate(commands):
        fast.advance(k * 10_000, (float(roll), 0.0), (j_true, j_true))
        no_lag.append(fast.acceleration_ahead(0.01, (j_true, j_true))[0])
    assert np.sqrt(np.mean((np.array(no_lag) - truth) ** 2)) > 2.0 * np.sqrt(np.mean(err**2))


def test_a_held_command_predicts_no_acceleration_and_bad_input_is_refused() -> None:
    loop = loop_of(UAV.inertia_kgm2)
    model = AttitudeResponse(loop, 0.03)
    assert np.all(model.acceleration_ahead(0.03, (0.1, 0.1)) == 0.0)  # nothing yet
    for k in range(50):  # a tilted hover: at rest from the start
        model.advance(k * 10_000, (0.05, -0.02), (0.1, 0.1))
        assert np.allclose(model.acceleration_ahead(0.03, (0.1, 0.1)), 0.0, atol=1e-12)
    model.advance(500_000, (0.07, -0.02), (0.1, 0.1))
    ahead = model.acceleration_ahead(0.03, (0.1, 0.1))
    assert ahead[0] > 0.1 and abs(ahead[1]) < 1e-12  # the roll step is coming
    # A gap longer than the model integrates over restarts it at rest at the new command.
    model.advance(5_000_000, (0.2, 0.1), (0.1, 0.1))
    assert np.allclose(model.acceleration_ahead(0.0, (0.1, 0.1)), 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        model.advance(5_010_000, (math.nan, 0.0), (0.1, 0.1))
    with pytest.raises(ValueError):
        model.advance(5_010_000, (0.0, 0.0), (0.1, 0.0))
    with pytest.raises(ValueError):
        AttitudeResponse(loop, -0.01)
    assert VehicleInertia.from_six([1.0] * 5 + [math.nan]) is None
    with pytest.raises(ValueError):
        VehicleInertia.from_six([1.0] * 5)


def test_feedforward_cancels_the_yaw_reaction_of_a_commanded_roll() -> None:
    # A tilted arm (its tensor from the firmware's telemetry) and the position controller
    # stepping its roll command: the yaw offset changes only with the coupling on, in the
    # sense that meets the arm's reaction, and not at all without inertia telemetry.
    j = (0.03, 0.03, 0.055)
    cfg = CorrectionConfig(
        uav_mass_kg=2.0, residual_switch=False, mass_source="config", uav_jxx_kgm2=j[0],
        uav_jyy_kgm2=j[1], uav_jzz_kgm2=j[2], motor_time_constant_s=0.03,
        yaw_rate_rad_s=100.0, max_yaw_rad=1.0,
    )  # fmt: skip
    combined = combine_with_uav(ARM, 0.0, math.radians(140.0), 2.0, np.diag(j))
    jc = combined.inertia_c_kgm2
    six = [jc[0, 0], jc[1, 1], jc[2, 2], jc[0, 1], jc[0, 2], jc[1, 2]]
    inertia = VehicleInertia.from_six(six)
    assert inertia is not None and abs(jc[2, 0]) > 5e-3

    def yaw_offsets(config: CorrectionConfig, with_inertia: bool) -> np.ndarray:
        corr = make_corrector("feedforward", config)
        out = []
        for k in range(60):
            t = k * 10_000
            roll = 0.03 if k >= 20 else 0.0
            w = np.tile([0.0, 0.0, -6.0, 0.0, 0.0, 0.0], (33, 1))
            snap = Snapshot(
                t, WrenchSample(t, (0.0, 0.0, -6.0), (0.0, 0.0, 0.0)),
                WrenchPreview(t, 10_000, w, t), setpoint=AttitudeSetpoint(t, roll, 0.0, 0.0, 20.0),
                inertia=inertia if with_inertia else None,
            )  # fmt: skip
            out.append(stepped(corr, snap, UavStateEstimate(t)).yaw_rad)
        return np.array(out)

    on = yaw_offsets(cfg, True)
    off = yaw_offsets(replace(cfg, inertial_coupling=False), True)
    blind = yaw_offsets(cfg, False)
    assert np.array_equal(off, blind)
    assert np.allclose(on[:20], off[:20], atol=1e-12)  # held command: nothing to cancel
    diff = on - off
    peak = int(np.argmax(np.abs(diff)))
    assert abs(diff[peak]) > 1e-5 and 20 <= peak < 35
    # The roll step accelerates +x first: the arm's reaction is -J_zx alpha_x, and the yaw
    # offset that meets it has the opposite sign of that torque.
    reaction = -jc[2, 0] * 1.0
    assert np.sign(diff[peak]) == -np.sign(reaction)


def test_the_snapshot_carries_the_wrench_telemetrys_vehicle_inertia() -> None:
    # From the WRENCH message to the corrector's snapshot (the store builds it): the measured
    # combined tensor, in the schema's (xx yy zz xy xz yz) order; NaN telemetry gives no
    # inertia, not a bad one.
    from uavarm.host.daemon.telemetry import TelemetryStore
    from uavarm.host.flightstack import FlightStackInput
    from uavarm.host.link.session import Received
    from uavarm.protocol.messages import Wrench, WrenchState

    six = (0.07, 0.08, 0.06, 0.001, 0.016, -0.004)
    store = TelemetryStore()
    store.add(Received(1_000, 1, Wrench(measured=WrenchState(combined_inertia_kgm2=six)), 0, 900.0))
    got = store.snapshot(2_000, True, FlightStackInput()).inertia
    assert got is not None
    j = got.combined_c_kgm2
    assert j[0, 2] == pytest.approx(0.016) and j[2, 0] == pytest.approx(0.016)
    assert j[1, 2] == pytest.approx(-0.004) and j[2, 2] == pytest.approx(0.06)
    bad = TelemetryStore()
    nan6 = WrenchState(combined_inertia_kgm2=(math.nan,) * 6)
    bad.add(Received(1_000, 1, Wrench(measured=nan6), 0, 900.0))
    assert bad.snapshot(2_000, True, FlightStackInput()).inertia is None
