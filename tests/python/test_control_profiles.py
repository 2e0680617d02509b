"""The flight-controller profiles: units, allocation, loops against their closed forms."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from uavarm.config import ArmParams
from uavarm.host.correct.attitude_loop import attitude_loop_from_config
from uavarm.host.correct.config import correction_config_from_table
from uavarm.host.correct.coupling import modelled_response_time_s
from uavarm.sim.control.allocation import (
    ArduPilotMixer,
    Px4Allocation,
    airframe,
    ardupilot_torque_units,
    px4_torque_units,
)
from uavarm.sim.control.ardupilot import ArduPilotFlightController, sqrt_controller
from uavarm.sim.control.px4 import Px4FlightController
from uavarm.sim.control.types import AttitudeCommand, Reference
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.params import (
    ArduPilotParams,
    ControllerParams,
    Px4Params,
    SensorParams,
    UavParams,
)
from uavarm.sim.wholestack.compensation import correction_options

UAV = UavParams()
QUIET = SensorParams(
    position_noise_m=0.0, velocity_noise_mps=0.0, attitude_noise_rad=0.0, position_bias_m=0.0,
    attitude_bias_rad=0.0, gyro_noise_rad_s=0.0, gyro_bias_rad_s=0.0, accel_noise_mps2=0.0,
    heading_noise_rad=0.0, heading_bias_rad=0.0,
)  # fmt: skip


def test_px4_units_of_this_airframe_are_the_reviews() -> None:
    # 6 rotors, 10 N each, 0.275 m, 0.016 m yaw drag arm: PX4's normalization gives one roll or
    # pitch unit of sqrt(6) F r = 6.74 N m (the pitch column's scale: 4 rotors off its axis),
    # one yaw unit of 6 F km = 0.96 N m and one thrust unit of 60 N.
    roll, pitch, yaw, thrust = px4_torque_units(UAV)
    assert roll == pytest.approx(math.sqrt(6.0) * 10.0 * 0.275) == pytest.approx(6.74, abs=0.01)
    assert pitch == pytest.approx(roll)
    assert yaw == pytest.approx(0.96)
    assert thrust == pytest.approx(60.0)
    # ArduPilot scales each axis's factors to +-0.5: roll 1.5 F r, pitch 0.5 F sum x^2 / max x.
    a_roll, a_pitch, a_yaw, _ = ardupilot_torque_units(UAV)
    assert a_roll == pytest.approx(1.5 * 10.0 * 0.275)
    assert a_pitch == pytest.approx(0.5 * 10.0 * 3 * 0.275 / math.cos(math.radians(30.0)))
    assert a_yaw == pytest.approx(0.48)


def test_px4_allocation_gives_yaw_up_first_and_never_raises_thrust() -> None:
    alloc = Px4Allocation(airframe(UAV))
    hover = 0.54
    # Within the limits: exactly what was asked, in N m.
    a = alloc.allocate(0.05, -0.03, 0.1, hover)
    assert a.torque_b_nm == pytest.approx((0.05 * 6.736, -0.03 * 6.736, 0.096), rel=1e-3)
    assert a.thrust_n == pytest.approx(hover * 60.0) and a.saturated == (0, 0, 0)
    # Roll and yaw both too large: yaw is what gives (roll loses only what the 15 % yaw
    # margin above full thrust costs at the output clip).
    b = alloc.allocate(0.3, 0.0, 0.8, hover)
    roll_kept = b.torque_b_nm[0] / (0.3 * 6.736)
    yaw_kept = b.torque_b_nm[2] / (0.8 * 0.96)
    assert roll_kept > 0.85 and yaw_kept < 0.5 and b.saturated[2] == 1
    # Near full thrust a roll command cuts the thrust rather than the roll (airmode off: the
    # thrust is only ever reduced).
    c = alloc.allocate(0.3, 0.0, 0.0, 0.95)
    assert c.thrust_n < 0.95 * 60.0
    assert c.torque_b_nm[0] == pytest.approx(0.3 * 6.736, rel=1e-3)
    assert all(0.0 <= u <= 1.0 for u in c.u)


def test_ardupilot_mixer_keeps_roll_and_pitch_before_yaw() -> None:
    mixer = ArduPilotMixer(airframe(UAV), 0.2)
    a = mixer.allocate(0.9, 0.0, 1.0, 0.5)
    assert a.torque_b_nm[0] == pytest.approx(0.9 * mixer.units[0], rel=1e-6)
    assert 0.0 < a.torque_b_nm[2] < mixer.units[2] and a.saturated[2] == 1


def _rate_step(kp: float, ki: float, inertia: float) -> tuple[np.ndarray, np.ndarray]:
    """PX4's roll rate loop on a rigid axis (filters off) after a 0.2 rad/s setpoint step."""
    p = replace(
        Px4Params(), mc_rollrate_p=kp, mc_rollrate_i=ki, mc_rollrate_d=0.0,
        imu_gyro_cutoff=0.0, imu_dgyro_cutoff=0.0,
    )  # fmt: skip
    dt = 0.0005
    fc = Px4FlightController(p, UAV, 2.785, 0.01, dt)
    fc.thrust_norm = 0.5
    fc.rate_cmd_b = (0.2, 0.0, 0.0)
    w = 0.0
    t, out = [], []
    for k in range(int(0.6 / dt)):
        _, torque = fc.rate_update(dt, (w, 0.0, 0.0))
        w += torque[0] / inertia * dt
        t.append((k + 1) * dt)
        out.append(w)
    return np.array(t), np.array(out)


def test_px4_rate_loop_follows_its_closed_form_pi_response() -> None:
    # J w' = K u (P e + I int e) with u the N m per normalized unit: the step response of
    # (P s + I) u / (J s^2 + P u s + I u), from scipy.signal.
    j = UAV.inertia_kgm2[0]
    unit = px4_torque_units(UAV)[0]
    kp, ki = 0.15, 0.2
    t, w = _rate_step(kp, ki, j)
    sys = signal.lti([kp * unit, ki * unit], [j, kp * unit, ki * unit])
    _, expected = signal.step(sys, T=np.concatenate([[0.0], t]))
    expected = expected[1:]
    assert np.max(np.abs(w - 0.2 * expected)) < 0.01 * 0.2


def test_px4_angle_loop_is_p_on_the_quaternion_error_with_the_yaw_weight() -> None:
    fc = Px4FlightController(Px4Params(), UAV, 2.785, 0.01, 0.002)
    small = math.radians(1.0)
    for axis, gain in ((0, 6.5), (1, 6.5), (2, 2.8)):
        target = [0.0, 0.0, 0.0]
        target[axis] = small
        fc.attitude_update(0.004, AttitudeCommand(*target, 30.0), (0.0, 0.0, 0.0))
        # 2 imag(q_e) is 2 sin(e / 2); for yaw the weight rescales error and gain alike.
        assert fc.rate_cmd_b[axis] == pytest.approx(gain * 2.0 * math.sin(small / 2.0), rel=1e-4)
        others = [fc.rate_cmd_b[i] for i in range(3) if i != axis]
        assert others == pytest.approx([0.0, 0.0], abs=1e-12)
    # Large errors are limited by MC_*RATE_MAX.
    fc.attitude_update(0.004, AttitudeCommand(1.0, 0.0, 0.0, 30.0), (0.0, 0.0, 0.0))
    assert fc.rate_cmd_b[0] == pytest.approx(math.radians(220.0))


def test_px4_position_stage_is_its_velocity_pid_in_accelerations() -> None:
    p = Px4Params()
    fc = Px4FlightController(replace(p, mpc_use_hte=False), UAV, 3.0, 0.01, 0.002)
    hold = Reference((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    cmd = fc.position_update(0.01, hold, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert cmd.thrust_n == pytest.approx(3.0 * 9.81)  # the hover thrust from the mass
    assert (cmd.roll_rad, cmd.pitch_rad) == pytest.approx((0.0, 0.0), abs=1e-12)
    fc = Px4FlightController(replace(p, mpc_use_hte=False), UAV, 3.0, 0.01, 0.002)
    # 10 cm behind in x: velocity setpoint 0.095 m/s, acceleration 1.8 * 0.095: pitch forward.
    behind = Reference((0.1, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    cmd = fc.position_update(0.01, behind, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert math.tan(cmd.pitch_rad) == pytest.approx(1.8 * 0.95 * 0.1 / 9.81, rel=1e-3)
    far = Reference((500.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    cmd = fc.position_update(0.01, far, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert cmd.pitch_rad <= math.radians(45.0) + 1e-9  # MPC_TILTMAX_AIR


def test_px4_hover_thrust_estimator_learns_a_wrong_mass() -> None:
    # Told 2.6 kg but carrying 3.1 kg: the hover-thrust EKF finds the difference in flight.
    sc = Scenario(arm=ArmParams(m3_kg=0.0), sensors=QUIET)
    w = World(sc, seed=0)
    true_h = w.physics.total_mass_kg * 9.81 / 60.0
    w.set_mass_parameter(w.physics.total_mass_kg * 0.85)
    w.advance_to(20.0)
    fc = w.flight_controller
    assert isinstance(fc, Px4FlightController)
    assert fc.hover_thrust == pytest.approx(true_h, rel=0.03)
    assert abs(w.true_state().pos_w_m[2] - 2.0) < 0.02


def test_ardupilot_sqrt_controller_is_linear_then_square_root() -> None:
    p, lim = 4.5, 9.6
    assert sqrt_controller(0.01, p, lim, 0.0) == pytest.approx(0.045)
    big = 2.0
    linear = lim / p**2
    assert sqrt_controller(big, p, lim, 0.0) == pytest.approx(
        math.sqrt(2.0 * lim * (big - linear / 2.0))
    )
    assert sqrt_controller(-big, p, lim, 0.0) == pytest.approx(-sqrt_controller(big, p, lim, 0.0))
    assert sqrt_controller(0.01, p, lim, 0.001) == pytest.approx(0.045)  # not capped here


def test_ardupilot_input_shaping_is_a_first_order_lag_of_input_tc() -> None:
    # Small steps: the shaped target follows with ATC_INPUT_TC (0.15 s) and its rate is fed
    # forward; the rate setpoint starts at step / tc.
    fc = ArduPilotFlightController(ArduPilotParams(), UAV, 2.785, 0.01, 0.002)
    step = math.radians(0.5)
    cmd = AttitudeCommand(step, 0.0, 0.0, 30.0)
    fc.attitude_update(0.002, AttitudeCommand(0.0, 0.0, 0.0, 30.0), (0.0, 0.0, 0.0))
    fc.attitude_update(0.002, cmd, (0.0, 0.0, 0.0))
    tgt = []
    for _ in range(75):  # 0.15 s
        fc.attitude_update(0.002, cmd, (0.0, 0.0, 0.0))
        assert fc._target is not None
        tgt.append(fc._target[0])
    assert tgt[-1] / step == pytest.approx(1.0 - math.exp(-1.0), abs=0.03)


@pytest.mark.parametrize("profile", ["px4", "ardupilot"])
def test_the_profiles_attitude_response_matches_the_feedforwards_loop_model(profile: str) -> None:
    # The daemon's loop model (from the published parameters) and the simulated autopilot on
    # the bare UAV: the 63 % time of a small roll step agrees within 15 %.
    ctrl = ControllerParams(profile=profile)
    sc = Scenario(arm=ArmParams(m3_kg=0.0), sensors=QUIET, controller=ctrl)
    options = correction_options(sc)
    loop = attitude_loop_from_config(correction_config_from_table(options))
    assert loop is not None
    modelled = modelled_response_time_s(loop, UAV.motor_time_constant_s)
    w = World(sc, seed=0)
    w.advance_to(1.0)
    w.set_correction(math.radians(1.0), 0.0, 0.0)
    t0 = w.t_s
    while w.true_state().roll_rad < (1.0 - math.exp(-1.0)) * math.radians(1.0):
        w.step()
        assert w.t_s - t0 < 1.0
    assert w.t_s - t0 == pytest.approx(modelled, rel=0.15)
