"""Scenario variants for sweeps: payload, joint speed, sensor noise, attitude response (pure).

Each function returns a new :class:`Scenario` (validated) with one thing changed and a name
that says what. A value equal to the base's gives back an equal scenario, so the run cache
finds the base runs again.
"""

from __future__ import annotations

from dataclasses import replace

from uavarm.sim.scenario.config import Scenario, validate_scenario
from uavarm.sim.scenario.maneuvers import CartesianMove, JointMove, Maneuver

# Firmware joint limits for the speed sweep: the XL-320's no-load speed at joint 2
# (11.9 rad/s through the 8:3 stage = 4.5 rad/s) and a generous acceleration, so that the
# servo and the firmware's fixed jerk limit bound the motion, not the configured limits.
FAST_JOINT_SPEED_RAD_S = 4.5
FAST_JOINT_ACCEL_RAD_S2 = 30.0


def _checked(s: Scenario) -> Scenario:
    validate_scenario(s)
    return s


def with_payload(base: Scenario, payload_kg: float) -> Scenario:
    """Return the base with another payload at the end-effector (the firmware is told the same)."""
    if payload_kg == base.arm.m3_kg:
        return base
    arm = replace(base.arm, m3_kg=payload_kg)
    return _checked(replace(base, arm=arm, name=f"{base.name}@payload={payload_kg:g}kg"))


def with_move_time_scale(base: Scenario, scale: float) -> Scenario:
    """Return the base with every move's duration times ``scale`` (fast firmware limits).

    Start times stay; a move without a duration keeps none (the limits decide).
    """
    moves: list[Maneuver] = []
    for m in base.maneuvers:
        if isinstance(m, JointMove | CartesianMove) and m.duration_s is not None:
            moves.append(replace(m, duration_s=m.duration_s * scale))
        else:
            moves.append(m)
    sim = replace(
        base.sim,
        joint_max_speed_rad_s=FAST_JOINT_SPEED_RAD_S,
        joint_max_accel_rad_s2=FAST_JOINT_ACCEL_RAD_S2,
    )
    return _checked(
        replace(base, maneuvers=tuple(moves), sim=sim, name=f"{base.name}@time_scale={scale:g}")
    )


def with_noise_factor(base: Scenario, factor: float) -> Scenario:
    """Return the base with every sensor noise scaled.

    ``factor`` multiplies each noise: position, velocity, attitude, gyro, and the onboard
    estimator's accelerometer and heading aid; biases and delays stay as they are.
    """
    if factor == 1.0:
        return base
    s = base.sensors
    sensors = replace(
        s,
        position_noise_m=s.position_noise_m * factor,
        velocity_noise_mps=s.velocity_noise_mps * factor,
        attitude_noise_rad=s.attitude_noise_rad * factor,
        gyro_noise_rad_s=s.gyro_noise_rad_s * factor,
        accel_noise_mps2=s.accel_noise_mps2 * factor,
        heading_noise_rad=s.heading_noise_rad * factor,
    )
    return _checked(replace(base, sensors=sensors, name=f"{base.name}@noise={factor:g}x"))


def with_gyro_noise_factor(base: Scenario, factor: float) -> Scenario:
    """Return the base with only the attitude loop's gyro noise scaled (``factor`` >= 0)."""
    if factor == 1.0:
        return base
    sensors = replace(base.sensors, gyro_noise_rad_s=base.sensors.gyro_noise_rad_s * factor)
    return _checked(replace(base, sensors=sensors, name=f"{base.name}@gyro={factor:g}x"))


def attitude_time_constant_s(base: Scenario) -> float:
    """Return the profile's roll/pitch angle-loop time constant (1 / angle P; s)."""
    c = base.controller
    if c.profile == "px4":
        return 1.0 / c.px4.mc_roll_p
    if c.profile == "ardupilot":
        return 1.0 / c.ardupilot.atc_ang_rll_p
    return c.attitude_time_constant_s


def with_attitude_time_constant(base: Scenario, tau_s: float) -> Scenario:
    """Return the base with another roll/pitch angle-loop time constant (loop bandwidth).

    Stiff: ``attitude_time_constant_s``; PX4: MC_ROLL_P = MC_PITCH_P = 1 / tau; ArduPilot:
    ATC_ANG_RLL_P = ATC_ANG_PIT_P = 1 / tau.
    """
    if tau_s == attitude_time_constant_s(base):
        return base
    c = base.controller
    if c.profile == "px4":
        ctrl = replace(c, px4=replace(c.px4, mc_roll_p=1.0 / tau_s, mc_pitch_p=1.0 / tau_s))
    elif c.profile == "ardupilot":
        ap = replace(c.ardupilot, atc_ang_rll_p=1.0 / tau_s, atc_ang_pit_p=1.0 / tau_s)
        ctrl = replace(c, ardupilot=ap)
    else:
        ctrl = replace(c, attitude_time_constant_s=tau_s)
    return _checked(replace(base, controller=ctrl, name=f"{base.name}@attitude_tau={tau_s:g}s"))
