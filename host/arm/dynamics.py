"""Exact Newton-Euler wrench of the arm on a level, non-accelerating UAV; mass properties.

Body by body, in frame B (origin at the UAV centre of mass, z up; ``o = (0, 0, -l1)``):

* base ``m1``: a box fixed to the UAV, centred ``h/2`` below ``o`` (eq. 27);
* link ``m2``: a solid cylinder along ``u``, centre ``o + l2/2 u``;
* payload ``m3`` at ``o + l2 u``: a point, or a solid sphere turning with the link.

``F = sum m_i (g - a_i)`` and ``T = sum r_i x m_i (g - a_i) - sum (I_i alpha_i + w_i x I_i w_i)``
about B's origin. Link orientation ``R = Rz(t1) Ry(t2)`` (its z axis is ``u``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from uavarm.config import ArmParams

FloatArray = npt.NDArray[np.float64]

#: Standard gravity, m/s^2, acting along -z_B (the same constant as the firmware).
GRAVITY_M_S2 = 9.80665


def _frozen(values: FloatArray) -> FloatArray:
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class JointState:
    """Joint angles, rates and accelerations (planned or measured)."""

    theta_rad: tuple[float, float]
    dtheta_rad_s: tuple[float, float] = (0.0, 0.0)
    ddtheta_rad_s2: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class ArmWrench:
    """Force and torque the arm exerts on the UAV, and the arm's centre of mass (frame B)."""

    force_b_n: FloatArray
    torque_b_nm: FloatArray  # about B's origin
    com_b_m: FloatArray
    mass_kg: float


@dataclass(frozen=True)
class CombinedMass:
    """UAV + arm: centre of mass (eq. 9) and inertia about it (eq. 36)."""

    com_b_m: FloatArray
    inertia_c_kgm2: FloatArray
    mass_kg: float


def _rot(t1: float, t2: float) -> FloatArray:
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    rz = np.array([[c1, -s1, 0.0], [s1, c1, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[c2, 0.0, s2], [0.0, 1.0, 0.0], [-s2, 0.0, c2]])
    rot: FloatArray = rz @ ry
    return rot


def steiner(mass_kg: float, r_m: FloatArray) -> FloatArray:
    """Parallel-axis term of eq. 30: ``m (|r|^2 1 - r r^T)``."""
    r = np.asarray(r_m, dtype=float)
    term: FloatArray = mass_kg * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return term


def _link_body_inertia(arm: ArmParams) -> FloatArray:
    rr = arm.link_radius_m**2
    transverse = arm.m2_kg * (3.0 * rr + arm.l2_m**2) / 12.0
    return np.diag([transverse, transverse, 0.5 * arm.m2_kg * rr])


def _payload_inertia(arm: ArmParams) -> float:
    return 0.4 * arm.m3_kg * arm.payload_radius_m**2


def _base_centre(arm: ArmParams) -> FloatArray:
    return np.array([0.0, 0.0, -arm.l1_m - 0.5 * arm.base_height_m])


def _base_inertia(arm: ArmParams) -> FloatArray:
    w, d, h = arm.base_width_m, arm.base_depth_m, arm.base_height_m
    return arm.m1_kg / 12.0 * np.diag([d * d + h * h, w * w + h * h, w * w + d * d])


def _centres(arm: ArmParams, t1: float, t2: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    u = _rot(t1, t2)[:, 2]
    o = np.array([0.0, 0.0, -arm.l1_m])
    return _base_centre(arm), o + 0.5 * arm.l2_m * u, o + arm.l2_m * u


@dataclass(frozen=True)
class LinkMotion:
    """The link's axis ``u`` and its motion relative to B (joint rates only, no base motion)."""

    u: FloatArray
    du: FloatArray  # du/dt
    ddu: FloatArray  # d2u/dt2
    omega_rel: FloatArray  # the link's angular velocity relative to B
    alpha_rel: FloatArray  # its angular acceleration relative to B


def link_motion(state: JointState) -> LinkMotion:
    """Return the link's axis and its rates for a joint state (frame B)."""
    t1, t2 = state.theta_rad
    w1, w2 = state.dtheta_rad_s
    a1, a2 = state.ddtheta_rad_s2
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    u = np.array([c1 * s2, s1 * s2, c2])
    du1 = np.array([-s1 * s2, c1 * s2, 0.0])
    du2 = np.array([c1 * c2, s1 * c2, -s2])
    # d2u/dt2: the joint accelerations plus centripetal and Coriolis terms.
    ddu = (
        a1 * du1
        + a2 * du2
        - w1 * w1 * np.array([c1 * s2, s1 * s2, 0.0])
        + 2.0 * w1 * w2 * np.array([-s1 * c2, c1 * c2, 0.0])
        - w2 * w2 * u
    )
    du = w1 * du1 + w2 * du2
    k2 = np.array([-s1, c1, 0.0])  # joint-2 axis
    z = np.array([0.0, 0.0, 1.0])
    omega = w1 * z + w2 * k2
    alpha = a1 * z + a2 * k2 + w1 * w2 * np.cross(z, k2)
    return LinkMotion(u, du, ddu, omega, alpha)


def arm_wrench(arm: ArmParams, state: JointState) -> ArmWrench:
    """Exact wrench of the arm on the UAV (gravity included), and the arm's centre of mass."""
    t1, t2 = state.theta_rad
    motion = link_motion(state)
    ddu = motion.ddu
    omega, alpha = motion.omega_rel, motion.alpha_rel
    g = np.array([0.0, 0.0, -GRAVITY_M_S2])
    centres = _centres(arm, t1, t2)
    masses = (arm.m1_kg, arm.m2_kg, arm.m3_kg)
    accels = (np.zeros(3), 0.5 * arm.l2_m * ddu, arm.l2_m * ddu)
    force = np.zeros(3)
    torque = np.zeros(3)
    for m, r, acc in zip(masses, centres, accels, strict=True):
        f = m * (g - acc)
        force += f
        torque += np.cross(r, f)
    rot = _rot(t1, t2)
    rotating = rot @ _link_body_inertia(arm) @ rot.T + _payload_inertia(arm) * np.eye(3)
    torque -= rotating @ alpha + np.cross(omega, rotating @ omega)
    mass = sum(masses)
    com = sum((m * r for m, r in zip(masses, centres, strict=True)), np.zeros(3)) / mass
    return ArmWrench(_frozen(force), _frozen(torque), _frozen(com), mass)


def arm_inertia_b(arm: ArmParams, theta1_rad: float, theta2_rad: float) -> FloatArray:
    """Inertia tensor of the arm about B's origin, axes of B (eqs. 27-32, then to B).

    The link's tensor is rotated as ``R J R^T`` (eq. 28 writes ``T^T J T`` with T's columns the
    rotated axes, which rotates the wrong way) and shifted from the link's own centre.
    """
    base_c, link_c, pay_c = _centres(arm, theta1_rad, theta2_rad)
    rot = _rot(theta1_rad, theta2_rad)
    j = _base_inertia(arm) + steiner(arm.m1_kg, base_c)
    j = j + rot @ _link_body_inertia(arm) @ rot.T + steiner(arm.m2_kg, link_c)
    j = j + _payload_inertia(arm) * np.eye(3) + steiner(arm.m3_kg, pay_c)
    return _frozen(j)


def combine_with_uav(
    arm: ArmParams,
    theta1_rad: float,
    theta2_rad: float,
    uav_mass_kg: float,
    uav_inertia_b: FloatArray,
) -> CombinedMass:
    """UAV (centre of mass at B's origin, tensor ``uav_inertia_b``, eq. 26) plus the arm.

    Every part is shifted from its own centre of mass to ``r_c`` (Steiner applies only from a
    body's centre: eq. 33 shifts the arm's tensor from M's origin, which is not its centre).
    """
    w = arm_wrench(arm, JointState((theta1_rad, theta2_rad)))
    total = uav_mass_kg + w.mass_kg
    rc = w.mass_kg * w.com_b_m / total
    arm_about_own = arm_inertia_b(arm, theta1_rad, theta2_rad) - steiner(w.mass_kg, w.com_b_m)
    j = (
        np.asarray(uav_inertia_b, dtype=float)
        + steiner(uav_mass_kg, -rc)
        + arm_about_own
        + steiner(w.mass_kg, w.com_b_m - rc)
    )
    return CombinedMass(_frozen(rc), _frozen(j), total)
