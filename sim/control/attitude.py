"""Attitude controller (the flight-controller board's layer): angle P -> rate PI -> torque.

The attitude error is the SO(3) error ``e_R = vee(R_d^T R - R^T R_d) / 2``; the rate command
``-e_R / tau`` (``tau`` = attitude time constant for roll/pitch, the yaw one for yaw), clamped;
the torque ``J_nom (bw (w_cmd - w) + I-term) + w x J_nom w``, clamped to the rotors' torque
limits. ``J_nom`` is the bare UAV's inertia: the board is tuned for the vehicle without the
arm, so the arm's inertia slows the real response (as it would in flight).
"""

from __future__ import annotations

from uavarm.sim.control.types import AttitudeCommand, Vec3
from uavarm.sim.physics.rotation import rot_zyx
from uavarm.sim.scenario.params import ControllerParams


class AttitudeController:
    """Cascaded attitude/rate controller with torque limits.

    Parameters
    ----------
    params
        Time constants, rate-loop bandwidth, integrator and limits.
    inertia_kgm2
        Nominal principal inertia (Jxx, Jyy, Jzz) the board is tuned for.
    torque_limits_nm
        Largest |torque| about x, y, z.
    """

    def __init__(
        self, params: ControllerParams, inertia_kgm2: Vec3, torque_limits_nm: Vec3
    ) -> None:
        self.p = params
        self.j = inertia_kgm2
        self.limits = torque_limits_nm
        self._int = [0.0, 0.0, 0.0]
        self.rate_cmd_b: Vec3 = (0.0, 0.0, 0.0)
        self._cmd: AttitudeCommand | None = None
        self._rd = rot_zyx(0.0, 0.0, 0.0)
        p = params
        self._inv_tau = (
            1.0 / p.attitude_time_constant_s,
            1.0 / p.attitude_time_constant_s,
            1.0 / p.yaw_time_constant_s,
        )
        self._max_rate = (p.max_rate_rad_s, p.max_rate_rad_s, p.max_yaw_rate_rad_s)
        self._ki = tuple(p.rate_integral_gain * p.rate_bandwidth_rad_s * j for j in inertia_kgm2)

    @property
    def integral_nm(self) -> Vec3:
        """The rate loop's integrator torques (x, y, z)."""
        return (self._int[0], self._int[1], self._int[2])

    def update(self, dt_s: float, cmd: AttitudeCommand, attitude_rad: Vec3, rate_b: Vec3) -> Vec3:
        """Body torques for one cycle from the attitude and gyro rates."""
        p = self.p
        if cmd is not self._cmd:  # the command changes at the position controller's rate
            self._cmd = cmd
            self._rd = rot_zyx(cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad)
        rd = self._rd
        r = rot_zyx(*attitude_rad)
        # M = R_d^T R; e_R = vee(M - M^T) / 2.
        m01 = rd[0] * r[1] + rd[3] * r[4] + rd[6] * r[7]
        m10 = rd[1] * r[0] + rd[4] * r[3] + rd[7] * r[6]
        m02 = rd[0] * r[2] + rd[3] * r[5] + rd[6] * r[8]
        m20 = rd[2] * r[0] + rd[5] * r[3] + rd[8] * r[6]
        m12 = rd[1] * r[2] + rd[4] * r[5] + rd[7] * r[8]
        m21 = rd[2] * r[1] + rd[5] * r[4] + rd[8] * r[7]
        e = (0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01))
        bw = p.rate_bandwidth_rad_s
        lim = p.rate_integral_limit_nm
        wc = [0.0, 0.0, 0.0]
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            w = -e[i] * self._inv_tau[i]
            m = self._max_rate[i]
            w = m if w > m else (-m if w < -m else w)
            wc[i] = w
            err = w - rate_b[i]
            ji = self.j[i]
            integ = self._int[i] + self._ki[i] * err * dt_s
            integ = lim if integ > lim else (-lim if integ < -lim else integ)
            self._int[i] = integ
            out[i] = ji * bw * err + integ
        ox, oy, oz = rate_b
        jx, jy, jz = self.j
        out[0] += (jz - jy) * oy * oz
        out[1] += (jx - jz) * oz * ox
        out[2] += (jy - jx) * ox * oy
        self.rate_cmd_b = (wc[0], wc[1], wc[2])
        lx, ly, lz = self.limits
        return (
            lx if out[0] > lx else (-lx if out[0] < -lx else out[0]),
            ly if out[1] > ly else (-ly if out[1] < -ly else out[1]),
            lz if out[2] > lz else (-lz if out[2] < -lz else out[2]),
        )
