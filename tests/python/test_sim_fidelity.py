"""Fidelity of the simulator's physics: conservation laws, the pendulum, the thesis's order
of magnitude, and the agreement of pymunk and the numeric multibody model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.sim.flight.goal_driver import GoalDriver
from uavarm.sim.flight.physics_only import run_physics_only
from uavarm.sim.flight.world import World
from uavarm.sim.physics.armdyn import ArmModel
from uavarm.sim.physics.step import Physics
from uavarm.sim.scenario.config import load_scenario
from uavarm.sim.scenario.maneuvers import JointMove
from uavarm.sim.scenario.params import UavParams
from uavarm.sim.servos.servo import VirtualXL320
from uavarm.sim.servos.xl320 import XL320Params

DT = 0.002
CONFIGS = __import__("pathlib").Path(__file__).resolve().parents[2] / "configs"


def make_physics(
    arm: ArmParams | None = None,
    uav: UavParams | None = None,
    g: float = 9.81,
    theta: tuple[float, float] = (0.0, math.pi),
    friction_nm: float | None = None,
) -> Physics:
    params = None if friction_nm is None else XL320Params(coulomb_friction_nm=friction_nm)
    servos = (VirtualXL320(1, params), VirtualXL320(2, params))
    return Physics(
        uav or UavParams(drag_n_per_mps=0.0),
        arm or ArmParams(),
        servos,
        DT,
        20,
        theta,
        g_mps2=g,
    )


def drive(ph: Physics, moves: list[JointMove], start: tuple[float, float]) -> GoalDriver:
    return GoalDriver(ph.arm_params, ph.servos, list(moves), start, 1.5, 6.0)


SWING = [
    JointMove(0.1, None, math.radians(135.0), 0.8),
    JointMove(1.2, None, math.radians(205.0), 1.0),
    JointMove(2.4, None, math.radians(180.0), 0.6),
]


def test_horizontal_momentum_is_conserved_in_free_float() -> None:
    # No gravity, no thrust: the arm's swing only moves momentum between the bodies.
    ph = make_physics(g=0.0)
    driver = drive(ph, SWING, (0.0, math.pi))
    peak_link = 0.0
    worst = 0.0
    for _ in range(int(3.2 / DT)):
        driver.update(ph.t_s)
        ph.step(0.0, (0.0, 0.0, 0.0))
        px, _, _ = ph.planar.momentum()
        worst = max(worst, abs(px))
        peak_link = max(peak_link, abs(ph.planar.momentum(ph.planar.arm_bodies())[0]))
    assert peak_link > 0.1  # the swing really moved momentum into the arm
    assert worst < 1e-9 * peak_link + 1e-12


def test_horizontal_momentum_balances_the_thrust_impulse() -> None:
    # Thrust balancing gravity, controllers off: the body pitches, so the tilted thrust is the
    # only horizontal force; p_x(t) - p_x(0) must equal its impulse.
    ph = make_physics()
    driver = drive(ph, SWING, (0.0, math.pi))
    thrust = ph.total_mass_kg * 9.81
    p0 = ph.planar.momentum()[0]
    impulse = 0.0
    worst = 0.0
    for _ in range(int(3.0 / DT)):
        driver.update(ph.t_s)
        ph.step(thrust, (0.0, 0.0, 0.0))
        impulse += ph.last_force_w[0] * DT
        worst = max(worst, abs(ph.planar.momentum()[0] - p0 - impulse))
    assert abs(impulse) > 0.05  # the pitching really tilted the thrust
    assert worst < 1e-6


def test_3d_linear_momentum_is_conserved_with_joint1_sweeps() -> None:
    # Free float with the arm tilted and joint 1 sweeping: the motion leaves the x-z plane,
    # so pymunk, the numeric part and the correction between them all take part.
    ph = make_physics(g=0.0, theta=(0.0, math.radians(140.0)))
    moves = [
        JointMove(0.1, math.radians(90.0), None, 0.8),
        JointMove(1.0, math.radians(-60.0), math.radians(200.0), 1.2),
        JointMove(2.3, math.radians(0.0), math.radians(150.0), 0.7),
    ]
    driver = drive(ph, moves, (0.0, math.radians(140.0)))
    arm_scale = 0.0
    worst = [0.0, 0.0]
    for _ in range(int(3.2 / DT)):
        driver.update(ph.t_s)
        ph.step(0.0, (0.0, 0.0, 0.0))
        p = ph.linear_momentum_w()
        worst = [max(worst[0], abs(p[0])), max(worst[1], abs(p[1]))]
        s = ph.true_state()
        arm_scale = max(arm_scale, ph.masses.tip_kg * ph.masses.l2_m * abs(s.dtheta1_rad_s))
    assert arm_scale > 0.1
    # Within 2 % of the arm's own momentum scale (the pymunk/numeric model mismatch).
    assert max(worst) < 0.02 * arm_scale, (worst, arm_scale)


def _compound_pendulum_period(arm: ArmParams, rotor2: float, g: float) -> float:
    l2 = arm.l2_m
    inertia = arm.m2_kg * l2 * l2 / 3.0 + arm.m3_kg * l2 * l2 + rotor2
    md = arm.m2_kg * l2 / 2.0 + arm.m3_kg * l2
    return 2.0 * math.pi * math.sqrt(inertia / (md * g))


def _measure_period(ph: Physics, seconds: float, thrust: float) -> float:
    crossings: list[float] = []
    prev = ph.theta2 - math.pi
    for _ in range(int(seconds / DT)):
        ph.step(thrust, (0.0, 0.0, 0.0))
        now = ph.theta2 - math.pi
        if prev < 0.0 <= now:  # upward crossing, interpolated
            crossings.append(ph.t_s - DT * now / (now - prev))
        prev = now
    assert len(crossings) >= 3
    return float(np.mean(np.diff(crossings)))


@pytest.mark.parametrize("theta1_deg", [0.0, 90.0])
def test_small_swing_period_matches_the_pendulum_formula(theta1_deg: float) -> None:
    # A very heavy UAV is a fixed pivot; servos limp (torque off) and frictionless. At
    # theta1 = 90 deg the link swings in the y-z plane: the numeric part and the correction
    # must give the same pendulum as pymunk's own plane.
    arm = ArmParams()
    heavy = UavParams(mass_kg=5000.0, drag_n_per_mps=0.0, max_thrust_per_rotor_n=1e5)
    th = (math.radians(theta1_deg), math.pi + 0.08)
    ph = make_physics(arm=arm, uav=heavy, theta=th, friction_nm=0.0)
    thrust = ph.total_mass_kg * 9.81
    period = _measure_period(ph, 4.0, thrust)
    expected = _compound_pendulum_period(arm, ph.masses.rotor2_inertia_kgm2, 9.81)
    assert period == pytest.approx(expected, rel=0.005)


def test_thesis_x_swing_displacement_is_of_the_thesis_order() -> None:
    # Thesis 8.2.1: a 0.5 kg joint-2 swing deflects the UAV by 10-15 cm within about 2 s.
    # With the default gains we get about 12 cm (peak, first 45 degree swing; seed 1).
    scenario = load_scenario(CONFIGS / "thesis_x_swing.toml")
    r = run_physics_only(scenario, duration_s=6.0, seed=1)
    t = r.series["t_s"]
    ex = r.series["err_x_m"]
    peak = float(np.max(np.abs(ex)))
    t_peak = float(t[np.argmax(np.abs(ex))])
    assert 0.06 <= peak <= 0.25, peak
    assert 2.0 < t_peak < 4.5  # within ~2 s of the swing's start at t = 2 s


def _pymunk_arm_reaction(
    ph: Physics, before: tuple[float, float, float], dt: float
) -> tuple[float, float, float]:
    """The link+payload's force and moment on the UAV from pymunk's momentum exchange."""
    pl = ph.planar
    bodies = pl.arm_bodies()
    after = pl.momentum(bodies)
    mass = sum(b.mass for b in bodies)
    g = ph.g
    fx = (after[0] - before[0]) / dt
    fz = (after[1] - before[1]) / dt + mass * g
    grav = 0.0
    for b in bodies:
        c = b.local_to_world(b.center_of_gravity)
        grav += c.x * (-b.mass * g)
    rb = pl.uav.position
    tau_pm = (after[2] - before[2]) / dt - grav - (rb.x * fz - rb.y * fx)
    # Reaction on the UAV; pymunk's sense is about -y, so the +y moment is tau_pm.
    return (-fx, -fz, tau_pm)


def test_pymunk_and_numeric_wrench_agree_on_a_planar_swing() -> None:
    scenario = load_scenario(CONFIGS / "thesis_x_swing.toml")
    world = World(scenario, seed=1)
    from uavarm.sim.flight.physics_only import attach_goal_driver

    attach_goal_driver(world, 1)
    ph = world.physics
    # The numeric model of just the bodies pymunk keeps apart from the UAV (no base).
    link_only = ArmModel(dataclasses.replace(ph.masses, base_kg=0.0))
    world.advance_to(1.9)
    pm: list[tuple[float, float, float]] = []
    nm: list[tuple[float, float, float]] = []
    for _ in range(int(1.6 / DT)):
        before = ph.planar.momentum(ph.planar.arm_bodies())
        world.step()
        pm.append(_pymunk_arm_reaction(ph, before, DT))
        s = ph.true_state()
        th = (s.theta1_rad, s.theta2_rad, s.dtheta1_rad_s, s.dtheta2_rad_s)
        loads = link_only.loads(
            ph.rotation, s.omega_b_rad_s, th, ph.acc_w, ph.domega_b, *ph.ddtheta, ph.g
        )
        r = ph.rotation
        f = loads.f_b
        nm.append(
            (
                -(r[0] * f[0] + r[1] * f[1] + r[2] * f[2]),
                -(r[6] * f[0] + r[7] * f[1] + r[8] * f[2]),
                -loads.n_b[1],
            )
        )
    a = np.asarray(pm)
    b = np.asarray(nm)
    static_fz = -(ph.masses.link_kg + ph.masses.payload_kg) * 9.81
    for i, offset in ((0, 0.0), (1, static_fz), (2, 0.0)):
        signal = b[:, i] - offset
        err = a[:, i] - b[:, i]
        rel = float(np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(signal**2)))
        assert rel <= 0.02, (i, rel)


def test_same_seed_same_flight_other_seed_other_noise() -> None:
    scenario = load_scenario(CONFIGS / "thesis_x_swing.toml")
    a = run_physics_only(scenario, duration_s=3.0, seed=7)
    b = run_physics_only(scenario, duration_s=3.0, seed=7)
    c = run_physics_only(scenario, duration_s=3.0, seed=8)
    for name in ("x_m", "y_m", "z_m", "theta2_rad", "est_x_m", "cmd_thrust_n"):
        assert np.array_equal(a.series[name], b.series[name]), name
    assert not np.array_equal(a.series["est_x_m"], c.series["est_x_m"])
    assert a.summary_dict()["errors"] == b.summary_dict()["errors"]


def test_a_held_joint_does_not_chatter_against_its_friction() -> None:
    # The payload tilted out and held (yaw sweep, before joint 1 moves), sensor noise on: the
    # joint-1 torque the UAV feels must come from the load, not from friction flipping sign
    # every physics step (it used to be a +-8 mN m square wave: the servo's whole Coulomb
    # friction, a yaw disturbance made only by the explicit step overshooting zero speed).
    scenario = load_scenario(CONFIGS / "thesis_yaw_sweep.toml")
    series = run_physics_only(scenario, duration_s=5.0, seed=3).series
    hold = (series["t_s"] >= 3.0) & (series["t_s"] < 5.0)
    torque = series["joint1_torque_nm"][hold]
    friction = XL320Params().coulomb_friction_nm
    assert float(np.std(torque)) < 0.4 * friction
    flips = np.count_nonzero(np.diff(np.sign(torque)) != 0)
    assert flips < 0.2 * torque.size
