"""Python mirror: FK/IK, the eq. 6 correction, limits, reachability, singularity."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavarm.config import ArmParams
from uavarm.host.arm import (
    IkError,
    forward_kinematics_m,
    inverse_kinematics_m,
    m_to_b,
    within_limits,
    wrap_pi,
)

ARM = ArmParams()
WIDE = replace(
    ARM,
    joint1=replace(ARM.joint1, min_rad=-math.pi - 0.01, max_rad=math.pi + 0.01),
    joint2=replace(ARM.joint2, min_rad=0.5 * math.pi - 0.01, max_rad=1.5 * math.pi + 0.01),
)


def test_fk_reference_points() -> None:
    np.testing.assert_allclose(forward_kinematics_m(ARM, (0.0, math.pi)), [0, 0, -0.25], atol=1e-15)
    np.testing.assert_allclose(
        forward_kinematics_m(ARM, (0.0, math.pi / 2)), [0.25, 0, 0], atol=1e-15
    )
    h = 0.25 * math.sqrt(0.5)
    np.testing.assert_allclose(
        forward_kinematics_m(ARM, (math.pi / 2, 0.75 * math.pi)), [0, h, -h], atol=1e-15
    )
    np.testing.assert_allclose(m_to_b(ARM, np.array([0.0, 0.0, -0.25])), [0, 0, -0.3])


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-math.pi + 1e-6, math.pi - 1e-6),
    st.floats(0.5 * math.pi, 1.5 * math.pi),
)
def test_both_branches_reproduce_the_point(t1: float, t2: float) -> None:
    target = forward_kinematics_m(WIDE, (t1, t2))
    ik = inverse_kinematics_m(WIDE, target)
    # On the axis zone (within 1e-4 l2 = 25 um) the pose is taken as straight down.
    tol = 1.01e-4 * WIDE.l2_m if ik.singular else 1e-12
    for sol in ik.solutions:
        np.testing.assert_allclose(forward_kinematics_m(WIDE, sol.theta_rad), target, atol=tol)
        assert sol.within_limits
    assert ik.solutions[0].theta_rad[1] <= math.pi + 1e-12
    assert ik.solutions[1].theta_rad[1] >= math.pi - 1e-12
    if not ik.singular:
        a, b = ik.solutions
        assert b.theta_rad[1] == pytest.approx(2 * math.pi - a.theta_rad[1])
        assert abs(wrap_pi(b.theta_rad[0] - a.theta_rad[0])) == pytest.approx(math.pi)


@pytest.mark.parametrize("t2", [0.6 * math.pi, 0.8 * math.pi, 1.3 * math.pi])
def test_thesis_eq6_misses_the_point(t2: float) -> None:
    target = forward_kinematics_m(ARM, (0.4, t2))
    first = inverse_kinematics_m(ARM, target).solutions[0].theta_rad
    eq6 = (first[0] + math.pi / 2, -first[1])
    miss = float(np.linalg.norm(forward_kinematics_m(ARM, eq6) - target))
    assert miss == pytest.approx(math.sqrt(2) * ARM.l2_m * abs(math.sin(t2)), rel=1e-9)
    assert miss > 0.1 * ARM.l2_m


@pytest.mark.parametrize(
    ("point", "status"),
    [
        ((0.0, 0.0, -0.125), "off_sphere"),
        ((0.0, 0.0, -0.5), "off_sphere"),
        ((0.0, 0.0, 0.25), "upper_hemisphere"),
        ((0.0, 0.0, -0.2511), "off_sphere"),
        ((0.25, 0.0, 0.0011), "upper_hemisphere"),
        ((math.nan, 0.0, -0.25), "not_finite"),
        ((0.0, math.inf, -0.25), "not_finite"),
    ],
)
def test_unreachable_targets_raise_with_a_status(
    point: tuple[float, float, float], status: str
) -> None:
    with pytest.raises(IkError) as info:
        inverse_kinematics_m(ARM, point)
    assert info.value.status == status
    assert str(info.value)


def test_tolerance_boundary_is_accepted() -> None:
    assert inverse_kinematics_m(ARM, (0.0, 0.0, -0.2509)).solutions[0].theta_rad[1] == math.pi
    eq = inverse_kinematics_m(ARM, (0.25, 0.0, 0.0009))
    assert eq.solutions[0].theta_rad[1] == pytest.approx(math.pi / 2)


def test_singularity_keeps_the_hint() -> None:
    ik = inverse_kinematics_m(ARM, (0.0, 0.0, -0.25), theta1_hint_rad=0.7)
    assert ik.singular
    for sol in ik.solutions:
        assert sol.theta_rad == (0.7, math.pi)
        assert sol.within_limits
    near = inverse_kinematics_m(ARM, (3e-6, -4e-6, -0.25), theta1_hint_rad=-0.2)
    assert near.singular
    assert near.solutions[0].theta_rad[0] == -0.2


def test_joint_limits_pick_the_branch() -> None:
    d = math.pi / 180
    ik = inverse_kinematics_m(ARM, forward_kinematics_m(ARM, (170 * d, 150 * d)))
    assert not ik.solutions[0].within_limits
    assert ik.solutions[1].within_limits
    assert ik.solutions[1].theta_rad[0] == pytest.approx(-10 * d)
    assert ik.solutions[1].theta_rad[1] == pytest.approx(210 * d)
    far = inverse_kinematics_m(ARM, forward_kinematics_m(ARM, (0.3, 100 * d)))
    assert not any(s.within_limits for s in far.solutions)
    assert within_limits(ARM, (0.0, math.pi))
    assert not within_limits(ARM, (2.7, math.pi))


def test_wrap_pi_matches_the_firmware_convention() -> None:
    assert wrap_pi(math.pi) == math.pi
    assert wrap_pi(-math.pi) == pytest.approx(math.pi)
    assert wrap_pi(math.pi + 0.5) == pytest.approx(-math.pi + 0.5)
    assert wrap_pi(7 * 2 * math.pi + 0.25) == pytest.approx(0.25)
