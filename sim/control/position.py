"""SE(3)-style position controller (Lee et al., as in the MRS system): desired attitude + thrust.

``f = m (kp e_p + kv e_v + ki int(e_p) + a_ref) + m g e_z`` with ``m`` the mass parameter
(settable at run time, thesis section 8.4). The desired body z axis is ``f / |f|`` (tilt
limited), the desired heading the reference yaw; the thrust is ``f`` projected on the current
body z axis. Output: ZYX Euler angles of the desired rotation and the thrust.
"""

from __future__ import annotations

import math

from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3
from uavarm.sim.physics.rotation import euler_zyx, rot_zyx
from uavarm.sim.scenario.params import G_MPS2, ControllerParams


class PositionController:
    """SE(3) position controller with world-frame integrators.

    Parameters
    ----------
    params
        Gains and limits.
    mass_kg
        Initial mass parameter.
    """

    def __init__(self, params: ControllerParams, mass_kg: float) -> None:
        self.p = params
        self.mass_kg = mass_kg
        self._int = [0.0, 0.0, 0.0]
        self._tan_max = math.tan(math.radians(params.max_tilt_deg))

    def set_mass(self, mass_kg: float) -> None:
        """Change the mass parameter (the controllers' idea of the total mass)."""
        if not (math.isfinite(mass_kg) and mass_kg > 0.0):
            raise ValueError(f"mass parameter must be a positive number, got {mass_kg!r}")
        self.mass_kg = mass_kg

    @property
    def integral_w(self) -> Vec3:
        """Integrator states (as accelerations, m/s^2)."""
        p = self.p
        return (p.ki_xy * self._int[0], p.ki_xy * self._int[1], p.ki_z * self._int[2])

    def update(
        self,
        dt_s: float,
        ref: Reference,
        pos_w_m: Vec3,
        vel_w_mps: Vec3,
        attitude_rad: Vec3,
    ) -> AttitudeCommand:
        """One controller cycle from the state estimate (position, velocity, roll/pitch/yaw)."""
        p = self.p
        kp = (p.kp_xy, p.kp_xy, p.kp_z)
        kv = (p.kv_xy, p.kv_xy, p.kv_z)
        ki = (p.ki_xy, p.ki_xy, p.ki_z)
        a = [0.0, 0.0, 0.0]
        for i in range(3):
            e = ref.pos_w_m[i] - pos_w_m[i]
            ev = ref.vel_w_mps[i] - vel_w_mps[i]
            if ki[i] > 0.0:
                lim = p.integral_limit_mps2 / ki[i]
                self._int[i] = max(-lim, min(lim, self._int[i] + e * dt_s))
            a[i] = kp[i] * e + kv[i] * ev + ki[i] * self._int[i] + ref.acc_w_mps2[i]
        fz = self.mass_kg * (a[2] + G_MPS2)
        fz = max(fz, 0.1 * self.mass_kg * G_MPS2)
        fx = self.mass_kg * a[0]
        fy = self.mass_kg * a[1]
        # Tilt limit: the horizontal part at most tan(max_tilt) of the vertical.
        h = math.hypot(fx, fy)
        hmax = fz * self._tan_max
        if h > hmax:
            fx *= hmax / h
            fy *= hmax / h
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        b3 = (fx / norm, fy / norm, fz / norm)
        c, s = math.cos(ref.yaw_rad), math.sin(ref.yaw_rad)
        # b2 = b3 x b1c, normalised; b1 = b2 x b3.
        b2 = (b3[1] * 0.0 - b3[2] * s, b3[2] * c - b3[0] * 0.0, b3[0] * s - b3[1] * c)
        n2 = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
        b2 = (b2[0] / n2, b2[1] / n2, b2[2] / n2)
        b1 = (
            b2[1] * b3[2] - b2[2] * b3[1],
            b2[2] * b3[0] - b2[0] * b3[2],
            b2[0] * b3[1] - b2[1] * b3[0],
        )
        r_des = (b1[0], b2[0], b3[0], b1[1], b2[1], b3[1], b1[2], b2[2], b3[2])
        roll_d, pitch_d, yaw_d = euler_zyx(r_des)
        r_now = rot_zyx(*attitude_rad)
        thrust = fx * r_now[2] + fy * r_now[5] + fz * r_now[8]
        return AttitudeCommand(roll_d, pitch_d, yaw_d, max(0.0, thrust))
