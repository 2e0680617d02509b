"""The MRS-style pipeline: tracker, SE(3) position controller, adder, attitude controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.sim.control.adder import Adder
from uavarm.sim.control.attitude import AttitudeController
from uavarm.sim.control.position import PositionController
from uavarm.sim.control.tracker import Tracker
from uavarm.sim.control.types import AttitudeCommand, Reference
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.params import ControllerParams, SensorParams, UavParams

QUIET = SensorParams(
    position_noise_m=0.0,
    velocity_noise_mps=0.0,
    attitude_noise_rad=0.0,
    position_bias_m=0.0,
    attitude_bias_rad=0.0,
    gyro_noise_rad_s=0.0,
)


STIFF = ControllerParams(profile="stiff")


def _step_response_time(arm: ArmParams, axis: int) -> float:
    """63 % rise time of the true attitude after a 2 degree step through the adder."""
    w = World(Scenario(arm=arm, sensors=QUIET, controller=STIFF), seed=0)
    w.advance_to(1.0)
    step = math.radians(2.0)
    corr = [0.0, 0.0, 0.0]
    corr[axis] = step
    start = (w.true_state().roll_rad, w.true_state().pitch_rad, w.true_state().yaw_rad)[axis]
    w.set_correction(*corr)
    t0 = w.t_s
    while w.t_s < t0 + 0.5:
        w.step()
        s = w.true_state()
        now = (s.roll_rad, s.pitch_rad, s.yaw_rad)[axis]
        if (now - start) / step >= 1.0 - math.exp(-1.0):
            return w.t_s - t0
    raise AssertionError("no response")


@pytest.mark.parametrize("payload_kg", [0.0, 0.5])
def test_attitude_response_time_constant_is_realistic(payload_kg: float) -> None:
    # Stated: about 0.11 s for roll and pitch (63 % of a step, rotor lag included; stiff).
    arm = ArmParams(m3_kg=payload_kg)
    for axis in (0, 1):
        tau = _step_response_time(arm, axis)
        assert 0.05 <= tau <= 0.15, (axis, tau)


def test_tracker_smooths_goals_and_adds_the_mirrored_offset() -> None:
    tr = Tracker((0.0, 0.0, 2.0), 0.0, 0.8, 2.0, 2.0)
    tr.set_goal((1.0, 0.0, 2.0))
    speeds = []
    for _ in range(1000):
        ref = tr.update(0.01)
        speeds.append(abs(ref.vel_w_mps[0]))
        assert abs(ref.acc_w_mps2[0]) <= 2.0 + 1e-9
    assert ref.pos_w_m[0] == pytest.approx(1.0, abs=1e-3)
    assert max(speeds) <= 2.0
    tr.set_offset((0.0, -0.1, 0.0))
    for _ in range(1000):
        ref = tr.update(0.01)
    assert ref.pos_w_m[1] == pytest.approx(-0.1, abs=1e-3)


def test_position_controller_hover_and_directions() -> None:
    pc = PositionController(ControllerParams(), 3.2)
    hold = Reference((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.3)
    cmd = pc.update(0.01, hold, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.3))
    assert cmd.thrust_n == pytest.approx(3.2 * 9.81)
    assert (cmd.roll_rad, cmd.pitch_rad) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert cmd.yaw_rad == pytest.approx(0.3)
    pc = PositionController(ControllerParams(), 3.2)
    # Behind in +x: pitch forward (positive pitch accelerates +x); behind in +y: roll < 0.
    fwd = Reference((0.5, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    assert pc.update(0.01, fwd, (0.0, 0.0, 2.0), (0, 0, 0), (0, 0, 0)).pitch_rad > 0.0
    left = Reference((0.0, 0.5, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    assert pc.update(0.01, left, (0.0, 0.0, 2.0), (0, 0, 0), (0, 0, 0)).roll_rad < 0.0
    far = Reference((50.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    tilt = pc.update(0.01, far, (0.0, 0.0, 2.0), (0, 0, 0), (0, 0, 0)).pitch_rad
    assert tilt == pytest.approx(math.radians(30.0), abs=1e-6)  # the tilt limit
    with pytest.raises(ValueError):
        pc.set_mass(float("nan"))


def test_adder_adds_corrections_and_refuses_nonsense() -> None:
    add = Adder()
    desired = AttitudeCommand(0.01, -0.02, 3.1, 30.0)
    assert add.apply(desired) == desired
    add.set_correction(0.005, 0.01, 0.1)
    out = add.apply(desired)
    assert (out.roll_rad, out.pitch_rad) == pytest.approx((0.015, -0.01))
    assert out.yaw_rad == pytest.approx(3.2 - 2.0 * math.pi)  # wrapped
    assert out.thrust_n == 30.0
    with pytest.raises(ValueError):
        add.set_correction(float("nan"), 0.0, 0.0)


def test_attitude_torques_stay_within_the_rotor_limits() -> None:
    limits = (1.0, 1.0, 0.3)
    ac = AttitudeController(ControllerParams(), UavParams().inertia_kgm2, limits)
    big = AttitudeCommand(0.5, -0.5, 1.0, 30.0)
    for _ in range(50):
        tq = ac.update(0.004, big, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        assert all(abs(tq[i]) <= limits[i] for i in range(3))
    assert abs(tq[0]) == pytest.approx(1.0)


def test_wrong_mass_parameter_slows_the_altitude_settling() -> None:
    # Thesis 8.4: the altitude error lasts much longer when the mass parameter is wrong (the
    # stiff profile: PX4 and ArduPilot learn their hover thrust).
    def z_error_rms(mass_factor: float) -> float:
        w = World(Scenario(sensors=QUIET, controller=STIFF), seed=0)
        w.set_mass_parameter(w.physics.total_mass_kg * mass_factor)
        z = []
        for k in range(600):
            w.advance_to((k + 1) * 0.01)
            z.append(w.true_state().pos_w_m[2] - 2.0)
        return float(np.sqrt(np.mean(np.square(z))))

    right, wrong = z_error_rms(1.0), z_error_rms(0.85)
    assert right < 0.002
    assert wrong > 10.0 * right


def test_rotation_helpers_round_trip() -> None:
    from uavarm.sim.physics.rotation import euler_rates, euler_zyx, mul_mtv, mul_mv, rot_zyx

    r = rot_zyx(0.1, -0.2, 2.5)
    assert euler_zyx(r) == pytest.approx((0.1, -0.2, 2.5))
    v = (0.3, -1.0, 2.0)
    assert mul_mtv(r, mul_mv(r, v)) == pytest.approx(v)
    # Body z is the thrust axis: positive pitch tilts it toward +x, positive roll toward -y.
    assert rot_zyx(0.0, 0.1, 0.0)[2] > 0.0 and rot_zyx(0.1, 0.0, 0.0)[5] < 0.0
    # Pure yaw rate about body z at level attitude is a pure yaw-angle rate.
    assert euler_rates(0.0, 0.0, (0.0, 0.0, 0.7)) == pytest.approx((0.0, 0.0, 0.7))
