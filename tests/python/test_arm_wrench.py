"""Python mirror: exact wrench vs differentiated momenta, thesis variant, inertia."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.host.arm import (
    GRAVITY_M_S2,
    JointState,
    arm_inertia_b,
    arm_wrench,
    combine_with_uav,
    forward_kinematics_m,
    thesis_wrench,
)

ARM = ArmParams()
SPHERE = replace(ARM, payload_radius_m=0.04, link_radius_m=0.02, l1_m=0.08)
Traj = Callable[[float], tuple[tuple[float, float], tuple[float, float], tuple[float, float]]]


def _traj(a1: float, f1: float, b1: float, c2: float, a2: float, f2: float) -> Traj:
    def at(t: float) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        q = (a1 * math.sin(f1 * t) + b1 * t, c2 + a2 * math.sin(f2 * t + 0.5))
        dq = (a1 * f1 * math.cos(f1 * t) + b1, a2 * f2 * math.cos(f2 * t + 0.5))
        ddq = (-a1 * f1 * f1 * math.sin(f1 * t), -a2 * f2 * f2 * math.sin(f2 * t + 0.5))
        return q, dq, ddq

    return at


def _centres_and_rot(arm: ArmParams, q: tuple[float, float]) -> tuple[list[np.ndarray], np.ndarray]:
    # Independent of the model: positions from FK, orientation as Rz(t1) Ry(t2).
    o = np.array([0.0, 0.0, -arm.l1_m])
    tip = forward_kinematics_m(arm, q)
    c1, s1, c2, s2 = math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1])
    rot = np.array([[c1, -s1, 0], [s1, c1, 0], [0, 0, 1]]) @ np.array(
        [[c2, 0, s2], [0, 1, 0], [-s2, 0, c2]]
    )
    base = np.array([0.0, 0.0, -arm.l1_m - 0.5 * arm.base_height_m])
    return [base, o + 0.5 * tip, o + tip], rot


def _momenta(arm: ArmParams, traj: Traj, t: float) -> tuple[np.ndarray, np.ndarray]:
    h = 1e-5
    (ra, rot_a), (rb, rot_b), (rc, rot_c) = (
        _centres_and_rot(arm, traj(t + dt)[0]) for dt in (-h, h, 0.0)
    )
    masses = (arm.m1_kg, arm.m2_kg, arm.m3_kg)
    lin = np.zeros(3)
    ang = np.zeros(3)
    for m, a, b, c in zip(masses, ra, rb, rc, strict=True):
        v = (b - a) / (2 * h)
        lin += m * v
        ang += np.cross(c, m * v)
    w = (rot_b - rot_a) / (2 * h) @ rot_c.T
    omega = np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / 2
    rr, ll = arm.link_radius_m**2, arm.l2_m**2
    body = np.diag([arm.m2_kg * (3 * rr + ll) / 12] * 2 + [arm.m2_kg * rr / 2])
    ang += rot_c @ body @ rot_c.T @ omega + 0.4 * arm.m3_kg * arm.payload_radius_m**2 * omega
    return lin, ang


@pytest.mark.parametrize(
    ("arm", "traj"),
    [
        (ARM, _traj(0.9, 3.1, 0.8, math.pi - 0.3, 0.6, 4.3)),
        (ARM, _traj(0.0, 0.0, 5.0, math.pi - 0.7, 0.0, 0.0)),
        (ARM, _traj(0.0, 0.0, 0.0, math.pi, 0.9, 6.0)),
        (SPHERE, _traj(1.2, 2.3, 0.3, math.pi + 0.2, 0.7, 3.7)),
    ],
)
def test_exact_wrench_matches_differentiated_momenta(arm: ArmParams, traj: Traj) -> None:
    big_h = 1e-4
    mass = arm.m1_kg + arm.m2_kg + arm.m3_kg
    g = np.array([0.0, 0.0, -GRAVITY_M_S2])
    for k in range(10):
        t = 0.137 * k
        (p0, l0), (p1, l1) = _momenta(arm, traj, t - big_h), _momenta(arm, traj, t + big_h)
        dp, dl = (p1 - p0) / (2 * big_h), (l1 - l0) / (2 * big_h)
        centres, _ = _centres_and_rot(arm, traj(t)[0])
        masses = (arm.m1_kg, arm.m2_kg, arm.m3_kg)
        grav_torque = sum(np.cross(r, m * g) for m, r in zip(masses, centres, strict=True))
        w = arm_wrench(arm, JointState(*traj(t)))
        assert np.linalg.norm(dp) > 0.05
        assert np.linalg.norm(w.force_b_n - mass * g + dp) <= 0.005 * np.linalg.norm(dp)
        assert np.linalg.norm(w.torque_b_nm - grav_torque + dl) <= 0.005 * np.linalg.norm(dl)


def test_static_and_centripetal() -> None:
    mass = ARM.m1_kg + ARM.m2_kg + ARM.m3_kg
    w = arm_wrench(ARM, JointState((0.0, math.pi)))
    np.testing.assert_allclose(w.force_b_n, [0, 0, -mass * GRAVITY_M_S2], atol=1e-12)
    np.testing.assert_allclose(w.torque_b_nm, 0.0, atol=1e-12)
    spin = arm_wrench(ARM, JointState((0.0, 0.75 * math.pi), (3.0, 0.0)))
    r = ARM.l2_m * math.sin(0.75 * math.pi)
    assert spin.force_b_n[0] == pytest.approx(9.0 * (ARM.m2_kg * r / 2 + ARM.m3_kg * r))


def test_thesis_halves_the_payload_centripetal_force() -> None:
    # Table 1's 1/2 is right for the link (centre at l2/2), wrong for the point payload.
    w, t2 = 4.0, 0.75 * math.pi
    th = thesis_wrench(ARM, JointState((0.0, t2), (w, 0.0)), 2.5)
    r = ARM.l2_m * math.sin(t2)
    assert th.link_force_b_n[1][0] == pytest.approx(0.5 * ARM.m3_kg * w * w * r)
    assert th.link_force_b_n[0][0] == pytest.approx(ARM.m2_kg * w * w * r / 2)
    exact = arm_wrench(ARM, JointState((0.0, t2), (w, 0.0)))
    assert exact.force_b_n[0] == pytest.approx(w * w * r * (ARM.m2_kg / 2 + ARM.m3_kg))
    assert th.force_b_n[0] < 0.75 * exact.force_b_n[0]


def test_thesis_drops_joint1_euler_force_and_coriolis() -> None:
    acc = JointState((0.0, 0.75 * math.pi), (0.0, 0.0), (5.0, 0.0))
    assert abs(arm_wrench(ARM, acc).force_b_n[1]) > 0.1
    assert thesis_wrench(ARM, acc, 2.5).force_b_n[1] == pytest.approx(0.0, abs=1e-12)
    cor = JointState((0.0, 0.75 * math.pi), (2.0, 3.0))
    assert abs(arm_wrench(ARM, cor).force_b_n[1]) > 0.1
    assert thesis_wrench(ARM, cor, 2.5).force_b_n[1] == pytest.approx(0.0, abs=1e-12)


def test_thesis_equals_exact_force_at_rest() -> None:
    s = JointState((0.4, 2.6))
    np.testing.assert_allclose(thesis_wrench(ARM, s, 2.5).force_b_n, arm_wrench(ARM, s).force_b_n)


def _cloud_inertia(arm: ArmParams, q: tuple[float, float], n: int = 400) -> np.ndarray:
    # Link as n slices (thin discs), base box and payload point: summed second moments.
    centres, rot = _centres_and_rot(arm, q)
    j = np.zeros((3, 3))

    def point(m: float, r: np.ndarray) -> np.ndarray:
        return m * (float(r @ r) * np.eye(3) - np.outer(r, r))

    o = np.array([0.0, 0.0, -arm.l1_m])
    u = rot[:, 2]
    disc = np.diag([0.25, 0.25, 0.5]) * arm.link_radius_m**2
    for i in range(n):
        dm = arm.m2_kg / n
        j += point(dm, o + arm.l2_m * (i + 0.5) / n * u) + rot @ (dm * disc) @ rot.T
    w, d, h = arm.base_width_m, arm.base_depth_m, arm.base_height_m
    j += arm.m1_kg / 12 * np.diag([d * d + h * h, w * w + h * h, w * w + d * d])
    j += point(arm.m1_kg, centres[0]) + point(arm.m3_kg, centres[2])
    return j


@pytest.mark.parametrize("q", [(0.0, math.pi), (0.6, 2.5), (-2.0, 3.9)])
def test_inertia_matches_a_sliced_body(q: tuple[float, float]) -> None:
    arm = replace(ARM, link_radius_m=0.015)
    np.testing.assert_allclose(arm_inertia_b(arm, *q), _cloud_inertia(arm, q), atol=2e-6)


def test_combined_inertia_and_the_eq33_shortcut() -> None:
    q = (0.6, 2.5)
    j_uav = np.diag([0.03, 0.035, 0.05])
    c = combine_with_uav(ARM, q[0], q[1], 2.5, j_uav)
    w = arm_wrench(ARM, JointState(q))
    assert c.mass_kg == pytest.approx(2.5 + w.mass_kg)
    np.testing.assert_allclose(c.com_b_m, w.mass_kg * w.com_b_m / c.mass_kg)
    # About B's origin: the UAV's own tensor plus the arm's; then one Steiner step to r_c.
    about_b = j_uav + arm_inertia_b(ARM, *q)
    rc = c.com_b_m
    shift = c.mass_kg * (float(rc @ rc) * np.eye(3) - np.outer(rc, rc))
    np.testing.assert_allclose(c.inertia_c_kgm2, about_b - shift, atol=1e-12)

    # Eq. 33 as written shifts the arm's tensor about M's origin straight to C with Steiner;
    # Steiner holds only from the body's own centre of mass, so it is off by
    # m (J(r_arm - o) + J(r_c - o) - J(r_arm - r_c)) != 0.
    def st(m: float, r: np.ndarray) -> np.ndarray:
        return m * (float(r @ r) * np.eye(3) - np.outer(r, r))

    o = np.array([0.0, 0.0, -ARM.l1_m])
    m, ra = w.mass_kg, w.com_b_m
    j_about_m = arm_inertia_b(ARM, *q) - st(m, ra) + st(m, ra - o)
    eq33 = j_about_m + st(m, rc - o) + j_uav + st(2.5, -rc)
    err = np.abs(eq33 - c.inertia_c_kgm2).max()
    assert err > 0.02 * np.abs(c.inertia_c_kgm2).max()  # about 2.7 % here


def test_eq28_rotates_the_wrong_way() -> None:
    # The link's tensor about its own centre, from thin slices, against R J R^T (used) and the
    # thesis's T^T J T with T = R (the rotated axes as columns).
    arm = replace(ARM, link_radius_m=0.015)
    rr, ll = arm.link_radius_m**2, arm.l2_m**2
    body = np.diag([arm.m2_kg * (3 * rr + ll) / 12] * 2 + [arm.m2_kg * rr / 2])
    for q, vertical in (((0.6, 2.5), False), ((0.0, 2.2), False), ((0.7, math.pi), True)):
        _, rot = _centres_and_rot(arm, q)
        u = rot[:, 2]
        n = 400
        sliced = np.zeros((3, 3))
        disc = rot @ (np.diag([0.25, 0.25, 0.5]) * rr) @ rot.T
        for i in range(n):
            r = arm.l2_m * ((i + 0.5) / n - 0.5) * u
            sliced += arm.m2_kg / n * ((r @ r) * np.eye(3) - np.outer(r, r) + disc)
        np.testing.assert_allclose(rot @ body @ rot.T, sliced, atol=1e-7)
        eq28 = rot.T @ body @ rot
        assert np.allclose(eq28, sliced, atol=1e-7) == vertical
