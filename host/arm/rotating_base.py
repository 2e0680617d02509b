"""The wrench terms of a rotating UAV that :func:`arm_wrench` leaves out (issue 18).

:func:`uavarm.host.arm.dynamics.arm_wrench` (and the firmware's wrench, the same model) is
exact for a base that neither rotates nor accelerates. A UAV turning at ``Omega`` (body rate,
frame B) with ``dOmega`` adds, for each body ``i`` at ``r_i`` moving at ``v_i`` relative to B:

* force: ``-m_i (dOmega x r_i + Omega x (Omega x r_i) + 2 Omega x v_i)`` (Euler, centrifugal
  and Coriolis accelerations of the body's centre);
* torque about B's origin: ``r_i`` times that force, and the change of each body's own
  ``I alpha + w x I w`` when its angular velocity becomes ``Omega + w_rel`` and its angular
  acceleration ``dOmega + alpha_rel + Omega x w_rel``.

Where they belong: added to the firmware's wrench on the host, with the body rates of the
flight stack's state estimate and the firmware's joint state. Not wired in yet: the daemon's
:class:`uavarm.host.cycle.UavStateEstimate` carries no body rates (the UDP datagram has none;
MAVLink's ATTITUDE and the simulator's gyro do). At 0.5 rad/s the terms reach a few tenths of
a newton: small against gravity, not against the few-centimetre errors judged here.
"""

from __future__ import annotations

import numpy as np

from uavarm.config import ArmParams
from uavarm.host.arm.dynamics import (
    ArmWrench,
    FloatArray,
    JointState,
    _base_centre,
    _base_inertia,
    _frozen,
    _link_body_inertia,
    _payload_inertia,
    _rot,
    link_motion,
)


def _vec(values: object) -> FloatArray:
    out: FloatArray = np.asarray(values, dtype=float).reshape(3)
    return out


def base_rotation_wrench(
    arm: ArmParams,
    state: JointState,
    omega_b_rad_s: object,
    domega_b_rad_s2: object,
) -> ArmWrench:
    """Return what the UAV's own rotation adds to :func:`arm_wrench` (frame B).

    Parameters
    ----------
    arm
        The arm's parameters (the firmware's, as configured).
    state
        Joint angles, rates and accelerations.
    omega_b_rad_s, domega_b_rad_s2
        The UAV's body rate and its derivative, frame B (z up).

    Returns
    -------
    ArmWrench
        The extra force and torque (about B's origin); ``com_b_m`` and ``mass_kg`` are the
        arm's, unchanged by the rotation.
    """
    omega = _vec(omega_b_rad_s)
    domega = _vec(domega_b_rad_s2)
    motion = link_motion(state)
    u, du, w_rel, alpha_rel = motion.u, motion.du, motion.omega_rel, motion.alpha_rel
    o = np.array([0.0, 0.0, -arm.l1_m])
    half = 0.5 * arm.l2_m
    bodies = (
        (arm.m1_kg, _base_centre(arm), np.zeros(3)),
        (arm.m2_kg, o + half * u, half * du),
        (arm.m3_kg, o + arm.l2_m * u, arm.l2_m * du),
    )
    force = np.zeros(3)
    torque = np.zeros(3)
    for mass, r, v in bodies:
        euler_centrifugal = np.cross(domega, r) + np.cross(omega, np.cross(omega, r))
        frame_acc = euler_centrifugal + 2.0 * np.cross(omega, v)  # + Coriolis
        f = -mass * frame_acc
        force += f
        torque += np.cross(r, f)
    # Each body's own rotation: the difference that Omega makes to I alpha + w x I w.
    rot = _rot(*state.theta_rad)
    link = rot @ _link_body_inertia(arm) @ rot.T + _payload_inertia(arm) * np.eye(3)
    base = _base_inertia(arm)
    w_link = omega + w_rel
    alpha_link = domega + alpha_rel + np.cross(omega, w_rel)
    torque -= link @ alpha_link + np.cross(w_link, link @ w_link)
    torque += link @ alpha_rel + np.cross(w_rel, link @ w_rel)
    torque -= base @ domega + np.cross(omega, base @ omega)
    mass_kg = arm.m1_kg + arm.m2_kg + arm.m3_kg
    com = sum((m * r for m, r, _ in bodies), np.zeros(3)) / mass_kg
    return ArmWrench(_frozen(force), _frozen(torque), _frozen(com), mass_kg)
