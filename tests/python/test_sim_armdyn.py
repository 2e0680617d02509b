"""The simulator's own multibody model of the arm (sim/physics/armdyn.py)."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from uavarm.config import ArmParams
from uavarm.sim.physics.armdyn import ArmModel, arm_masses, planar_loads, predict
from uavarm.sim.physics.rotation import rot_zyx

G = 9.81
J_UAV = (0.03, 0.031, 0.055)
M_UAV = 2.6


def _model(**arm_kw: float) -> ArmModel:
    return ArmModel(arm_masses(ArmParams(**arm_kw), None, 3e-4, 2.3e-3))


def _random_state(rng: random.Random) -> tuple:
    r = rot_zyx(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-3.0, 3.0))
    om = tuple(rng.uniform(-1.5, 1.5) for _ in range(3))
    th = (rng.uniform(-2.5, 2.5), rng.uniform(2.2, 4.0), rng.uniform(-3, 3), rng.uniform(-3, 3))
    return r, om, th


def test_prediction_satisfies_every_equation_of_motion() -> None:
    rng = random.Random(11)
    model = _model(payload_radius_m=0.03)
    for _ in range(50):
        r, om, th = _random_state(rng)
        force = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(20, 40))
        torque = tuple(rng.uniform(-0.5, 0.5) for _ in range(3))
        joints = (rng.uniform(-0.3, 0.3), rng.uniform(-1, 1))
        p = predict(model, r, om, th, M_UAV, J_UAV, force, torque, joints, G)
        ref = model.loads(r, om, th, p.acc_w, p.domega_b, p.ddth1, p.ddth2, G)
        got = p.loads
        for a, b in zip(
            got.f_b + got.n_b + (got.q1_nm, got.q2_nm),
            ref.f_b + ref.n_b + (ref.q1_nm, ref.q2_nm),
            strict=True,
        ):
            assert a == pytest.approx(b, abs=1e-9)
        f_w = [sum(r[3 * i + j] * ref.f_b[j] for j in range(3)) for i in range(3)]
        for i in range(3):  # m a = m g + F - R f
            gravity = -M_UAV * G if i == 2 else 0.0
            assert M_UAV * p.acc_w[i] == pytest.approx(gravity + force[i] - f_w[i], abs=1e-9)
        jw = [J_UAV[i] * om[i] for i in range(3)]
        gyro = (
            om[1] * jw[2] - om[2] * jw[1],
            om[2] * jw[0] - om[0] * jw[2],
            om[0] * jw[1] - om[1] * jw[0],
        )
        for i in range(3):  # J dw + w x J w = tau - n
            lhs = J_UAV[i] * p.domega_b[i] + gyro[i]
            assert lhs == pytest.approx(torque[i] - ref.n_b[i], abs=1e-9)
        assert ref.q1_nm == pytest.approx(joints[0], abs=1e-9)
        assert ref.q2_nm == pytest.approx(joints[1], abs=1e-9)


def test_planar_loads_equal_the_general_loads_in_the_plane() -> None:
    rng = random.Random(5)
    model = _model(payload_radius_m=0.02)
    for _ in range(30):
        pitch = rng.uniform(-0.5, 0.5)
        oy, dth2, th2 = rng.uniform(-2, 2), rng.uniform(-3, 3), rng.uniform(2.2, 4.0)
        ax, az, doy, dd2 = (rng.uniform(-5, 5) for _ in range(4))
        c, s = math.cos(pitch), math.sin(pitch)
        r = (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
        ref = model.loads(
            r, (0.0, oy, 0.0), (0.0, th2, 0.0, dth2), (ax, 0.0, az), (0.0, doy, 0.0), 0.0, dd2, G
        )
        fx, fz, ny, q2 = planar_loads(model, pitch, oy, th2, dth2, ax, az, doy, dd2, G)
        assert fx == pytest.approx(c * ref.f_b[0] + s * ref.f_b[2], abs=1e-12)
        assert fz == pytest.approx(-s * ref.f_b[0] + c * ref.f_b[2], abs=1e-12)
        assert ny == pytest.approx(ref.n_b[1], abs=1e-12)
        assert q2 == pytest.approx(ref.q2_nm, abs=1e-12)


def test_lumped_rod_has_the_inertia_of_a_uniform_rod() -> None:
    arm = ArmParams(m1_kg=0.125, m2_kg=0.06, m3_kg=0.5, l1_m=0.05, l2_m=0.25)
    model = ArmModel(arm_masses(arm))
    rng = random.Random(2)
    n = 4000
    for _ in range(10):
        th1, th2 = rng.uniform(-2.5, 2.5), rng.uniform(2.2, 4.0)
        k = model.config(th1, th2, 0.0, 0.0)
        u = k.u
        # Brute force: the rod as n equal slices, the payload and the base as points.
        pts = [((i + 0.5) / n * arm.l2_m, arm.m2_kg / n) for i in range(n)]
        pts.append((arm.l2_m, arm.m3_kg))
        jxx = jzz = jxz = 0.0
        for d, m in pts:
            x, y, z = d * u[0], d * u[1], -arm.l1_m + d * u[2]
            jxx += m * (y * y + z * z)
            jzz += m * (x * x + y * y)
            jxz -= m * x * z
        jxx += arm.m1_kg * (arm.l1_m / 2) ** 2
        got = k.j
        assert got[0] == pytest.approx(jxx, rel=1e-5)
        assert got[2] == pytest.approx(jzz, rel=1e-5, abs=1e-9)
        assert got[4] == pytest.approx(jxz, rel=1e-5, abs=1e-9)


def test_static_loads_are_the_arm_weight_and_its_moment() -> None:
    arm = ArmParams()
    model = ArmModel(arm_masses(arm))
    level = rot_zyx(0.0, 0.0, 0.0)
    hanging = model.loads(
        level,
        (0.0, 0.0, 0.0),
        (0.0, math.pi, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        0.0,
        0.0,
        G,
    )
    total = arm.m1_kg + arm.m2_kg + arm.m3_kg
    assert hanging.f_b == pytest.approx((0.0, 0.0, total * G), abs=1e-12)
    assert hanging.n_b == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    tilt = math.radians(40.0)
    out = model.loads(
        level,
        (0.0, 0.0, 0.0),
        (0.0, math.pi - tilt, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        0.0,
        0.0,
        G,
    )
    lever = arm.l2_m * math.sin(tilt)
    # The UAV holds the arm: the arm's moment on the UAV about +y is its weight's moment.
    expected = (arm.m3_kg * lever + arm.m2_kg * lever / 2.0) * G
    assert -out.n_b[1] == pytest.approx(expected, rel=1e-12)
    # Joint 2 holds the same gravity torque (nothing between M and B bends).
    assert abs(out.q2_nm) == pytest.approx(expected, rel=1e-12)


def test_payload_change_keeps_the_link() -> None:
    m = arm_masses(ArmParams(m3_kg=0.5))
    empty = m.with_payload(0.0)
    assert empty.total_kg == pytest.approx(m.total_kg - 0.5)
    assert empty.link_kg == pytest.approx(m.link_kg)
    back = empty.with_payload(0.5, 0.02)
    assert back.sphere_inertia_kgm2 == pytest.approx(0.4 * 0.5 * 0.02**2)
    assert dataclasses.replace(back, sphere_inertia_kgm2=0.0) == m
