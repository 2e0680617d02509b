"""The rotating-base wrench terms against momentum differentiation (issue 18).

The arm swings on a base that turns about two axes at once (so the body rate and its
derivative are not parallel). The wrench on the UAV is computed independently from the
arm's linear and angular momentum in the inertial frame, differentiated numerically:
``F = sum m_i g - dP/dt`` and ``T_O = sum p_i x m_i g - dL_O/dt`` (B's origin held fixed in
space), then rotated into B. ``arm_wrench + base_rotation_wrench`` must match it; without
the new terms it must not.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.host.arm.dynamics import (
    GRAVITY_M_S2,
    JointState,
    _base_centre,
    _base_inertia,
    _link_body_inertia,
    _payload_inertia,
    _rot,
    arm_wrench,
)
from uavarm.host.arm.rotating_base import base_rotation_wrench

Mat = np.ndarray
TOL = 2e-6  # the numerical differentiation is good to about 1e-7 here


def _rx(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rz(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def base_attitude(t: float) -> Mat:
    """World-from-B: a yaw of about 0.6 rad/s and a roll of about 0.4 rad/s, both varying."""
    return _rz(0.6 * t + 0.3 * t * t) @ _rx(0.2 * math.sin(2.0 * t))


def joints(t: float) -> JointState:
    """A swing of both joints with its analytic rates and accelerations."""
    th1 = 0.4 + 0.8 * math.sin(1.3 * t)
    th2 = 2.6 + 0.3 * math.sin(1.7 * t)
    return JointState(
        (th1, th2),
        (0.8 * 1.3 * math.cos(1.3 * t), 0.3 * 1.7 * math.cos(1.7 * t)),
        (-0.8 * 1.69 * math.sin(1.3 * t), -0.3 * 2.89 * math.sin(1.7 * t)),
    )


def _d(f: Callable[[float], Mat], t: float, h: float) -> Mat:
    return (f(t + h) - f(t - h)) / (2.0 * h)


def _vee(w: Mat) -> Mat:
    return np.array([w[2, 1], w[0, 2], w[1, 0]])


def body_rate(t: float, h: float = 1e-5) -> Mat:
    """Omega in B: the vee of R^T dR/dt."""
    r = base_attitude(t)
    return _vee(r.T @ _d(base_attitude, t, h))


def momentum_wrench(arm: ArmParams, t: float) -> tuple[Mat, Mat]:
    """Force and torque on the UAV (frame B) from the arm's inertial momentum."""
    o = np.array([0.0, 0.0, -arm.l1_m])

    def centres_w(s: float) -> list[Mat]:
        th1, th2 = joints(s).theta_rad
        u = _rot(th1, th2)[:, 2]
        rb = base_attitude(s)
        return [rb @ c for c in (_base_centre(arm), o + 0.5 * arm.l2_m * u, o + arm.l2_m * u)]

    masses = (arm.m1_kg, arm.m2_kg, arm.m3_kg)

    def linear(s: float, h: float = 1e-5) -> Mat:
        vel = [(a - b) / (2 * h) for a, b in zip(centres_w(s + h), centres_w(s - h), strict=True)]
        return sum((m * v for m, v in zip(masses, vel, strict=True)), np.zeros(3))

    def angular(s: float, h: float = 1e-5) -> Mat:
        vel = [(a - b) / (2 * h) for a, b in zip(centres_w(s + h), centres_w(s - h), strict=True)]
        spin = np.zeros(3)
        for p, m, v in zip(centres_w(s), masses, vel, strict=True):
            spin += np.cross(p, m * v)
        # Base box: turns with B. Link (+ sphere payload): turns with B then the joints.
        rb = base_attitude(s)
        w_base = _vee(_d(base_attitude, s, h) @ rb.T)
        spin += rb @ _base_inertia(arm) @ rb.T @ w_base

        def link_w(q: float) -> Mat:
            return base_attitude(q) @ _rot(*joints(q).theta_rad)

        rl = link_w(s)
        w_link = _vee(_d(link_w, s, h) @ rl.T)
        inertia = rl @ _link_body_inertia(arm) @ rl.T + _payload_inertia(arm) * np.eye(3)
        spin += inertia @ w_link
        return spin

    g = np.array([0.0, 0.0, -GRAVITY_M_S2])
    h = 1e-3
    force_w = sum(m * g for m in masses) - (linear(t + h) - linear(t - h)) / (2 * h)
    torque_w = sum(
        (np.cross(p, m * g) for p, m in zip(centres_w(t), masses, strict=True)), np.zeros(3)
    ) - (angular(t + h) - angular(t - h)) / (2 * h)
    # Gravity is constant in W; arm_wrench takes it along -z_B, so compare in a level
    # instant's terms: rotate into B, then swap W's gravity for B's.
    rb = base_attitude(t)
    mass = sum(masses)
    com_w = sum((m * p for m, p in zip(masses, centres_w(t), strict=True)), np.zeros(3)) / mass
    grav_f_w = mass * g
    grav_t_w = np.cross(com_w, grav_f_w)
    grav_f_b = mass * np.array([0.0, 0.0, -GRAVITY_M_S2])
    grav_t_b = np.cross(rb.T @ com_w, grav_f_b)
    force_b = rb.T @ (force_w - grav_f_w) + grav_f_b
    torque_b = rb.T @ (torque_w - grav_t_w) + grav_t_b
    return force_b, torque_b


@pytest.fixture(params=[0.0, 0.5], ids=["point payload", "sphere payload r 5 cm"])
def arm(request: pytest.FixtureRequest) -> ArmParams:
    radius = float(request.param) * 0.1
    return replace(ArmParams(), m3_kg=0.5, payload_radius_m=radius)


@pytest.mark.parametrize("t", [0.3, 1.1, 2.4])
def test_rotating_base_matches_momentum_differentiation(arm: ArmParams, t: float) -> None:
    omega = body_rate(t)
    domega = (body_rate(t + 1e-4) - body_rate(t - 1e-4)) / 2e-4
    state = joints(t)
    still = arm_wrench(arm, state)
    extra = base_rotation_wrench(arm, state, omega, domega)
    force_ref, torque_ref = momentum_wrench(arm, t)
    np.testing.assert_allclose(still.force_b_n + extra.force_b_n, force_ref, atol=TOL)
    np.testing.assert_allclose(still.torque_b_nm + extra.torque_b_nm, torque_ref, atol=TOL)
    # The terms are what the check sees: without them the still-base wrench is off.
    assert np.linalg.norm(still.force_b_n - force_ref) > 100 * TOL
    assert np.linalg.norm(still.torque_b_nm - torque_ref) > 100 * TOL


def test_no_rotation_adds_nothing() -> None:
    arm = ArmParams()
    extra = base_rotation_wrench(arm, joints(0.7), np.zeros(3), np.zeros(3))
    assert np.allclose(extra.force_b_n, 0.0)
    assert np.allclose(extra.torque_b_nm, 0.0)
    assert extra.mass_kg == pytest.approx(arm_wrench(arm, joints(0.7)).mass_kg)


def test_half_a_radian_per_second_of_yaw_is_tenths_of_a_newton() -> None:
    """The scale the issue measured: 0.5 rad/s of yaw, 0.5 kg reached out at 45 degrees."""
    arm = replace(ArmParams(), m3_kg=0.5)
    state = JointState((0.0, math.pi - math.pi / 4))
    extra = base_rotation_wrench(arm, state, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0))
    # Centrifugal: sum m_i * 0.25 * horizontal radius, outward along the arm's reach.
    assert 0.02 < float(np.linalg.norm(extra.force_b_n)) < 0.5
    assert extra.force_b_n[0] != pytest.approx(0.0)
