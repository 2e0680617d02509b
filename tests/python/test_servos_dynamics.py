"""XL-320 shaft dynamics: torque-speed line, stall, Moving Speed, settling, load, faults."""

from __future__ import annotations

import math

import pytest

from uavarm.sim.servos.xl320 import (
    NO_LOAD_SPEED_RAD_S,
    SPEED_UNIT_RAD_S,
    STALL_TORQUE_NM,
    XL320Dynamics,
    XL320Params,
    rad_to_tick,
    tick_to_rad,
)


def _enabled(goal_tick: int, **kw: int) -> XL320Dynamics:
    d = XL320Dynamics(XL320Params(coulomb_friction_nm=0.0))
    d.command.torque_enabled = True
    d.command.goal_tick = goal_tick
    for k, v in kw.items():
        setattr(d.command, k, v)
    return d


def _run(d: XL320Dynamics, seconds: float, torque_nm: float = 0.0, dt: float = 0.001) -> None:
    for _ in range(round(seconds / dt)):
        d.step(dt, torque_nm)


@pytest.mark.parametrize("load_fraction", [0.0, 0.2, 0.5, 0.8])
def test_full_duty_speed_falls_linearly_with_load(load_fraction: float) -> None:
    d = _enabled(1023)
    _run(d, 0.08, -load_fraction * STALL_TORQUE_NM)  # load opposes the CCW motion
    expected = NO_LOAD_SPEED_RAD_S * (1.0 - load_fraction)
    assert d.rate_rad_s == pytest.approx(expected, rel=0.03, abs=0.05)


def test_stall_at_stall_torque_and_back_driven_above() -> None:
    d = _enabled(1023)
    _run(d, 0.2, -STALL_TORQUE_NM)
    assert abs(d.rate_rad_s) < 0.05
    assert d.motor_torque_nm == pytest.approx(STALL_TORQUE_NM, rel=0.02)
    d = _enabled(1023)
    _run(d, 0.2, -1.5 * STALL_TORQUE_NM)
    assert d.rate_rad_s < -0.5 * NO_LOAD_SPEED_RAD_S * 0.9


def test_no_load_speed_is_114_rpm_and_scales_with_voltage() -> None:
    d = _enabled(1023)
    _run(d, 0.1)
    assert d.rate_rad_s * 60.0 / (2.0 * math.pi) == pytest.approx(114.0, rel=0.02)
    low = XL320Dynamics(XL320Params(supply_voltage_v=6.0, coulomb_friction_nm=0.0))
    low.command.torque_enabled = True
    low.command.goal_tick = 1023
    _run(low, 0.1)
    assert low.rate_rad_s == pytest.approx(d.rate_rad_s * 6.0 / 7.4, rel=0.02)


def test_moving_speed_register_limits_the_speed() -> None:
    d = _enabled(1000, moving_speed=300)  # about 33.3 rpm
    _run(d, 0.2)
    assert d.rate_rad_s == pytest.approx(300 * SPEED_UNIT_RAD_S, rel=0.05)
    raw = d.present_speed_raw
    assert raw & 1024 == 0 and abs((raw & 1023) - 300) <= 10
    assert d.moving


def test_reaches_the_goal_and_stops_moving() -> None:
    d = _enabled(800)
    _run(d, 0.6)
    assert abs(d.present_tick - 800) <= 1
    assert not d.moving
    assert d.present_speed_raw & 1023 == 0


def test_static_load_makes_a_droop_proportional_to_torque_and_a_load_reading() -> None:
    d = _enabled(512)
    _run(d, 1.0, -0.1)
    droop = 512 - rad_to_tick(d.angle_rad)
    assert droop > 1.0
    # Present Load reports the motor torque: CCW (holding against a CW load), ~26 % of stall.
    assert d.present_load_raw & 1024 == 0
    assert (d.present_load_raw & 1023) == pytest.approx(0.1 / STALL_TORQUE_NM * 1023, rel=0.05)
    d2 = _enabled(512)
    _run(d2, 1.0, -0.2)
    assert 512 - rad_to_tick(d2.angle_rad) > droop
    d3 = _enabled(512)
    _run(d3, 1.0, +0.1)
    assert d3.present_load_raw & 1024  # CW motor torque sets bit 10


def test_torque_off_leaves_the_shaft_free() -> None:
    d = XL320Dynamics()
    start = d.angle_rad
    _run(d, 0.2, 0.05)
    assert d.angle_rad > start + 0.1
    assert d.motor_torque_nm == 0.0


def test_friction_holds_a_small_torque_with_torque_off() -> None:
    d = XL320Dynamics(XL320Params(coulomb_friction_nm=0.01))
    start = d.angle_rad
    _run(d, 0.2, 0.005)
    assert d.angle_rad == start


def test_torque_limit_caps_the_output() -> None:
    d = _enabled(1023, torque_limit=512)
    _run(d, 0.3, -0.5 * STALL_TORQUE_NM)
    assert abs(d.rate_rad_s) < 0.1
    assert d.motor_torque_nm == pytest.approx(0.5 * STALL_TORQUE_NM, rel=0.03)


def test_overload_after_sustained_stall_and_not_before() -> None:
    d = _enabled(1023)
    _run(d, 1.0, -STALL_TORQUE_NM)
    assert not d.overload
    _run(d, 1.0, -STALL_TORQUE_NM)
    assert d.overload
    d.clear_faults()
    assert not d.overload


def test_temperature_rises_under_stall() -> None:
    d = _enabled(1023)
    _run(d, 20.0, -STALL_TORQUE_NM, dt=0.01)
    assert d.temperature_c > 35.0


def test_step_driven_torque_matches_the_torque_speed_line() -> None:
    d = XL320Dynamics(XL320Params(coulomb_friction_nm=0.0))
    d.command.torque_enabled = True
    d.command.goal_tick = 1023
    torque = d.step_driven(0.001, tick_to_rad(512), 0.5 * NO_LOAD_SPEED_RAD_S)
    assert torque == pytest.approx(0.5 * STALL_TORQUE_NM, rel=0.02)


def test_load_inertia_sets_the_mechanical_time_constant() -> None:
    params = XL320Params(coulomb_friction_nm=0.0)
    d = XL320Dynamics(params, angle_rad=0.0)
    d.command.torque_enabled = True
    d.command.goal_tick = 1023
    load = 0.01
    for _ in range(300):
        d.step(0.001, 0.0, load)
    tau_s = (params.rotor_inertia_kgm2 + load) / params.back_emf_damping_nm_s
    expected = NO_LOAD_SPEED_RAD_S * (1.0 - math.exp(-0.3 / tau_s))
    assert d.rate_rad_s == pytest.approx(expected, rel=0.03)


def test_backlash_lets_the_horn_move_inside_the_gap() -> None:
    # Torque off and gear friction above the load: only the backlash gap moves the horn.
    params = XL320Params(backlash_rad=math.radians(2.0), coulomb_friction_nm=0.1)
    d = XL320Dynamics(params)
    d.step(0.01, 0.05)
    up = d.angle_rad
    d.step(0.01, -0.05)
    down = d.angle_rad
    assert up - down == pytest.approx(math.radians(2.0), rel=0.01)
    rigid = XL320Dynamics(XL320Params(coulomb_friction_nm=0.1))
    rigid.step(0.01, 0.05)
    assert rigid.angle_rad == tick_to_rad(512)


def test_driven_friction_never_reverses_a_slow_horn() -> None:
    # A horn creeping at 1e-4 rad/s inside the deadband: the friction may stop it within the
    # step (rotor inertia * rate / dt) but not push it back at the full Coulomb torque, which
    # made the driven joint chatter at +-F_c every physics step.
    params = XL320Params(coulomb_friction_nm=0.008)
    d = XL320Dynamics(params)
    d.command.torque_enabled = True
    d.command.goal_tick = 512
    dt = 0.002
    rate = 1e-4
    torque = d.step_driven(dt, tick_to_rad(512), rate)
    back_emf = params.back_emf_damping_nm_s * rate
    friction = -(torque + back_emf)
    assert friction == pytest.approx(params.rotor_inertia_kgm2 * rate / dt)
    assert friction < params.coulomb_friction_nm / 10.0
    # A moving horn gets the whole Coulomb torque.
    fast = d.step_driven(dt, tick_to_rad(512), 1.0)
    assert -(fast + params.back_emf_damping_nm_s * 1.0) == pytest.approx(0.008, abs=1e-9)
