"""The thesis's own force model (Tables 1-2, eqs. 9-15) as written, for comparison.

Interpretations where the text is ambiguous (the same as firmware/core/arm/thesis_model.hpp):
Table 1's F_C11/F_C21 labels are swapped (eq. 10 sums the link's own terms); the angular
accelerations are vectors along the joint axes (z and k2 = (-s1, c1, 0)); r2 and l2 are free
vectors; eq. 13 is solved by least squares (scipy.linalg.lstsq), with r2 taken as zero within
1e-6 l2 of the axis; M_R (eq. 15) is about r_c and has no gravity term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from uavarm.config import ArmParams
from uavarm.host.arm.dynamics import GRAVITY_M_S2, FloatArray, JointState, _frozen


@dataclass(frozen=True)
class ThesisWrench:
    """Eqs. 14-15: force (gravity included) and torque about r_c; the intermediate terms."""

    force_b_n: FloatArray
    torque_c_nm: FloatArray  # about r_c, axes of B
    com_b_m: FloatArray  # r_c of eq. 9 (UAV + arm)
    link_force_b_n: tuple[FloatArray, FloatArray]  # F_2, F_3 of eq. 10
    p: tuple[float, float]
    q: tuple[float, float]


def thesis_wrench(arm: ArmParams, state: JointState, uav_mass_kg: float) -> ThesisWrench:
    """Evaluate Tables 1-2 and eqs. 9-15 of the thesis for one joint state."""
    t1, t2 = state.theta_rad
    w1, w2 = state.dtheta_rad_s
    a1, a2 = state.ddtheta_rad_s2
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    l2v = arm.l2_m * np.array([c1 * s2, s1 * s2, c2])  # eq. 7
    r2v = np.array([l2v[0], l2v[1], 0.0])
    if float(r2v @ r2v) <= 1.0e-12 * arm.l2_m**2:
        r2v = np.zeros(3)
    z = np.array([0.0, 0.0, 1.0])
    k2 = np.array([-s1, c1, 0.0])
    o = np.array([0.0, 0.0, -arm.l1_m])
    g = np.array([0.0, 0.0, -GRAVITY_M_S2])
    base_c = np.array([0.0, 0.0, -arm.l1_m - 0.5 * arm.base_height_m])
    centres = (o + 0.5 * l2v, o + l2v)
    total = uav_mass_kg + arm.m1_kg + arm.m2_kg + arm.m3_kg
    rc = (arm.m1_kg * base_c + arm.m2_kg * centres[0] + arm.m3_kg * centres[1]) / total
    force = (arm.m1_kg + arm.m2_kg + arm.m3_kg) * g
    torque = np.zeros(3)
    fis: list[FloatArray] = []
    ps: list[float] = []
    qs: list[float] = []
    for m, c in zip((arm.m2_kg, arm.m3_kg), centres, strict=True):
        hm = 0.5 * m
        fc1 = hm * w1 * w1 * r2v  # Table 1
        fc2 = hm * w2 * w2 * l2v
        fe1 = -hm * np.cross(a1 * z, r2v)  # Table 2
        fe2 = -hm * np.cross(a2 * k2, l2v)
        fi = fc1 + fc2 + fe2  # eq. 10
        un = c - rc  # eq. 11
        ut = np.cross(np.cross(un, r2v), un)
        sol, _, _, _ = scipy.linalg.lstsq(np.column_stack([un, ut]), fi)  # eq. 13
        p_i, q_i = float(sol[0]), float(sol[1])
        force = force + p_i * un  # eq. 14
        torque = torque + np.cross(un, q_i * ut + fe1)  # eq. 15
        fis.append(_frozen(fi))
        ps.append(p_i)
        qs.append(q_i)
    return ThesisWrench(
        _frozen(force),
        _frozen(torque),
        _frozen(rc),
        (fis[0], fis[1]),
        (ps[0], ps[1]),
        (qs[0], qs[1]),
    )
