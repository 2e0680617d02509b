"""The onboard attitude estimator: lag, noise and bias; the real PX4 log read in our frames."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.sim.control.estimator import AttitudeEstimator
from uavarm.sim.experiments.px4log import (
    angle_law_check,
    flying_mask,
    ned_frd_quat_to_enu_flu_euler,
    read_px4_log,
    tracking,
)
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario

LOG = Path(__file__).resolve().parents[3] / "shared" / "px4-logs" / "px4-quad-sample.ulg"


def test_the_estimate_follows_a_rotation_without_lag() -> None:
    # The gyro drives the estimate: a 0.5 Hz roll oscillation is tracked in phase.
    est = AttitudeEstimator(0.2, 0.1, 0.1, 0.05)
    dt = 0.004
    truth, out = [], []
    for k in range(2500):
        t = k * dt
        rate = 0.2 * 2.0 * math.pi * 0.5 * math.cos(2.0 * math.pi * 0.5 * t)
        roll = 0.2 * math.sin(2.0 * math.pi * 0.5 * (t + dt))
        f = (0.0, 9.81 * math.sin(roll), 9.81 * math.cos(roll))
        out.append(est.update(dt, (rate, 0.0, 0.0), f, 0.0)[0])
        truth.append(roll)
    tr = tracking(np.array(truth), np.array(out), dt)
    # One sample (4 ms) of lag would leave 0.2 rad * 2 pi 0.5 Hz * 4 ms / sqrt(2) RMS.
    assert tr.rms_error_rad < 0.2 * math.pi * dt / math.sqrt(2.0)


def test_the_gyro_bias_estimate_converges() -> None:
    # Started without knowing a 0.01 rad/s bias, the filter learns it from the accelerometer
    # and the heading aid (PI gains ATT_W_ACC 0.2, ATT_W_GYRO_BIAS 0.1: tens of seconds).
    est = AttitudeEstimator(0.2, 0.1, 0.1, 0.05)
    bias = (0.01, -0.008, 0.006)
    for _ in range(int(120.0 / 0.004)):
        est.update(0.004, bias, (0.0, 0.0, 9.81), 0.0)
    assert est.bias_rad_s == pytest.approx((-0.01, 0.008, -0.006), abs=5e-4)
    assert max(abs(a) for a in est.attitude_rad) < math.radians(0.05)


def test_in_flight_the_estimate_has_little_noise_and_the_sensors_bias() -> None:
    w = World(Scenario(arm=ArmParams(m3_kg=0.0)), seed=5)
    err = []
    for k in range(500):
        w.advance_to(1.0 + k * 0.01)
        s = w.true_state()
        e = w.estimated_attitude_rad
        err.append((e[0] - s.roll_rad, e[1] - s.pitch_rad, e[2] - s.yaw_rad))
    a = np.degrees(np.array(err))
    assert np.all(np.std(a, axis=0) < 0.05)  # deg: gyro noise integrated, corrections slow
    # The heading follows the aid's bias (sigma 0.1 deg), tilt stays within a few hundredths.
    assert abs(np.mean(a[:, 2]) - math.degrees(w.sensors.heading_bias_rad)) < 0.05
    assert np.all(np.abs(np.mean(a[:, :2], axis=0)) < 0.1)


def test_quaternions_convert_from_ned_frd_to_enu_flu() -> None:
    half = math.radians(30.0) / 2.0
    # NED yaw 0 (north) is ENU yaw 90 deg; NED pitch up is FLU pitch negative (nose up).
    north = np.array([[1.0, 0.0, 0.0, 0.0]])
    assert ned_frd_quat_to_enu_flu_euler(north)[0] == pytest.approx((0.0, 0.0, math.pi / 2))
    pitch_up = np.array([[math.cos(half), 0.0, math.sin(half), 0.0]])
    assert ned_frd_quat_to_enu_flu_euler(pitch_up)[0] == pytest.approx(
        (0.0, -math.radians(30.0), math.pi / 2)
    )
    roll_right = np.array([[math.cos(half), math.sin(half), 0.0, 0.0]])
    assert ned_frd_quat_to_enu_flu_euler(roll_right)[0][0] == pytest.approx(math.radians(30.0))


@pytest.mark.skipif(not LOG.is_file(), reason="../shared/px4-logs not here")
def test_the_real_log_reads_as_px4_wrote_it() -> None:
    log = read_px4_log(LOG)
    assert log.params["MC_ROLL_P"] == 6.5 and log.params["MC_YAWRATE_P"] == pytest.approx(0.2)
    assert log.t_att_s.size > 6000 and log.t_sp_s.size > 3000
    assert log.attitude_rad.shape[1] == 3
    # A bench log: never armed, the thrust setpoint zero, the motors at their disarmed output.
    assert log.armed_fraction == 0.0 and float(np.max(log.thrust)) == 0.0
    grid = np.arange(log.t_att_s[0], log.t_att_s[-1], 0.01)
    assert not np.any(flying_mask(log, grid))
    # Its attitude controller still ran: the logged rate setpoint is the angle P of the
    # logged error, the px4 profile's law with the log's gains.
    check = angle_law_check(log)
    assert check.slope[0] == pytest.approx(6.5, rel=0.05)
    assert check.slope[1] == pytest.approx(6.0, rel=0.05)
    assert check.rms_model_error_rad_s[0] < 0.1 * check.rms_logged_rad_s[0]
    assert check.rms_model_error_rad_s[1] < 0.1 * check.rms_logged_rad_s[1]
