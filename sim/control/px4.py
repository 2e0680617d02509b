"""PX4 v1.15 multicopter flight control: position, velocity, attitude and rate loops, allocation.

The structure of PX4's modules, in the project's ENU / FLU frames (PX4 flies NED / FRD; the
gains are the same per axis, only signs flip), with the defaults of
:class:`uavarm.sim.scenario.params.Px4Params`:

**Position and velocity** (``mc_pos_control``, ``PositionControl``):
``v_sp = v_ref + MPC_XY_P (p_ref - p)`` (z: MPC_Z_P; speeds limited by MPC_XY_VEL_MAX,
MPC_Z_VEL_MAX_UP/DN); ``a_sp = a_ref + P e_v + I - D a`` with the velocity gains stated as
accelerations (MPC_XY_VEL_P/I/D_ACC, MPC_Z_VEL_*), ``a`` the velocity estimate's derivative
low-passed at MPC_VELD_LP. The body z axis is ``(a_x, a_y, g)`` normalized (horizontal and
vertical acceleration decoupled), tilt limited to MPC_TILTMAX_AIR; the vertical thrust is
``h (1 + a_z / g)`` with ``h`` the hover thrust, the collective that divided by the tilt's
cosine, at least MPC_THR_MIN; vertical priority with MPC_THR_XY_MARG, MPC_THR_MAX; tracking
anti-windup of the horizontal integrator (gain ``2 / P``) and the vertical integrator frozen
at the thrust limits and clamped to ``+-g``. The attitude setpoint is the body z axis with the
reference heading; the thrust is normalized (1 = every rotor at full thrust).

**Hover thrust** (``mc_hover_thrust_estimator``, ``ZeroOrderHoverThrustEkf``): a one-state
Kalman filter fusing the vertical acceleration with ``a_z = g T / h - g`` (HTE_HT_NOISE,
HTE_ACC_GATE, the learnt acceleration noise); a new estimate moves the vertical integrator
so the thrust does not jump (``PositionControl::updateHoverThrust``). The mass parameter sets
``h = m g / T_max`` and restarts the filter there.

**Attitude** (``mc_att_control``, ``AttitudeControl``): the tilt part of the error is
prioritized, the yaw part scaled by MC_YAW_WEIGHT (and the yaw gain divided by it); the rate
setpoint is ``2 imag(q^-1 q_d)`` times (MC_ROLL_P, MC_PITCH_P, MC_YAW_P / MC_YAW_WEIGHT),
limited to MC_*RATE_MAX.

**Rates** (``mc_rate_control``, ``RateControl``): the gyro through IMU_GYRO_CUTOFF, its
derivative through IMU_DGYRO_CUTOFF (both 2nd-order Butterworth);
``u = K (P e + I - D w' + FF w_sp)``; the integrator scaled down for large errors (400 deg/s),
frozen in the direction the allocation reported saturated, clamped to MC_*_INT_LIM; the yaw
output through MC_YAW_TQ_CUTOFF (first order). ``u`` is normalized torque:
:class:`~uavarm.sim.control.allocation.Px4Allocation` turns it into rotor commands with
PX4's saturation order and gives the torques the rotors produce.
"""

from __future__ import annotations

import math

from uavarm.sim.control import quat
from uavarm.sim.control.allocation import Px4Allocation, airframe
from uavarm.sim.control.base import check_mass
from uavarm.sim.control.filters import Butterworth2x3, LowPass
from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3
from uavarm.sim.physics.rotation import euler_zyx
from uavarm.sim.scenario.params import G_MPS2, Px4Params, UavParams

I_FACTOR_RATE_RAD_S = math.radians(400.0)  # RateControl::updateIntegral
HTE_ACC_VAR_INIT = 5.0  # ZeroOrderHoverThrustEkf: _acc_var
HTE_LPF_TAU_S = 1.0
HTE_NOISE_TAU_S = 2.0


class HoverThrustEstimator:
    """PX4's zero-order hover-thrust EKF (one state, learnt acceleration noise)."""

    def __init__(self, p: Px4Params, hover_thrust: float) -> None:
        self.process_var = p.hte_ht_noise**2
        self.gate = p.hte_acc_gate
        self.err_init_var = p.hte_ht_err_init**2
        self.reset(hover_thrust)

    def reset(self, hover_thrust: float) -> None:
        """Restart at ``hover_thrust`` with the initial uncertainty."""
        self.hover_thrust = min(max(hover_thrust, 0.1), 0.9)
        self.state_var = self.err_init_var
        self.acc_var = HTE_ACC_VAR_INIT
        self.residual_lpf = 0.0
        self.ratio_lpf = 0.0

    def update(self, dt_s: float, acc_up_mps2: float, thrust_up: float) -> float:
        """Predict over ``dt_s``, fuse one vertical acceleration; return the hover thrust."""
        self.state_var += self.process_var * dt_s * dt_s
        h = self.hover_thrust
        jac = -G_MPS2 * thrust_up / (h * h)
        innov_var = max(jac * self.state_var * jac + self.acc_var, self.acc_var)
        innov = acc_up_mps2 - (G_MPS2 * thrust_up / h - G_MPS2)
        gain = self.state_var * jac / innov_var
        ratio = innov * innov / (self.gate * self.gate * innov_var)
        residual = innov
        if ratio < 1.0:
            self.hover_thrust = min(max(h + gain * innov, 0.1), 0.9)
            self.state_var = min(max((1.0 - gain * jac) * self.state_var, 1e-10), 1.0)
            residual = acc_up_mps2 - (G_MPS2 * thrust_up / self.hover_thrust - G_MPS2)
        elif abs(self.ratio_lpf) > 0.2:
            self.state_var += 1e3 * self.process_var * dt_s
        a = dt_s / (HTE_LPF_TAU_S + dt_s)
        self.residual_lpf = (1.0 - a) * self.residual_lpf + a * residual
        signed = math.copysign(min(ratio, 1.0), innov)
        self.ratio_lpf = (1.0 - a) * self.ratio_lpf + a * signed
        a_n = dt_s / (HTE_NOISE_TAU_S + dt_s)
        res = residual - self.residual_lpf
        self.acc_var = min(
            max((1.0 - a_n) * self.acc_var + a_n * (res * res + jac * self.state_var * jac), 1.0),
            400.0,
        )
        return self.hover_thrust


class Px4FlightController:
    """PX4's position, attitude and rate controllers with its allocation (module docstring).

    Parameters
    ----------
    p
        The PX4 parameters.
    uav
        The airframe (rotor layout and thrust: the allocation's effectiveness).
    mass_kg
        Initial mass parameter (sets the hover thrust).
    position_dt_s, rate_dt_s
        Steps of the position stage and of the rate loop (for the fixed filters).
    """

    profile = "px4"

    def __init__(
        self,
        p: Px4Params,
        uav: UavParams,
        mass_kg: float,
        position_dt_s: float,
        rate_dt_s: float,
    ) -> None:
        self.p = p
        self.alloc = Px4Allocation(airframe(uav))
        self.units = self.alloc.units
        self.thrust_unit_n = self.units[3]
        self.mass_kg = check_mass(mass_kg)
        h = mass_kg * G_MPS2 / self.thrust_unit_n
        self.hover_thrust = h
        self.hte = HoverThrustEstimator(p, h)
        self._vel_int = [0.0, 0.0, 0.0]
        self._prev_vel: Vec3 | None = None
        self._vel_dot = [LowPass(position_dt_s, p.mpc_veld_lp) for _ in range(3)]
        self._tan_tilt = math.tan(math.radians(p.mpc_tiltmax_air))
        self.acc_sp_w: Vec3 = (0.0, 0.0, 0.0)
        # Attitude stage.
        self._att_gain = (p.mc_roll_p, p.mc_pitch_p, p.mc_yaw_p)
        self._yaw_w = min(max(p.mc_yaw_weight, 0.0), 1.0)
        self._rate_max = tuple(
            math.radians(v) for v in (p.mc_rollrate_max, p.mc_pitchrate_max, p.mc_yawrate_max)
        )
        self.rate_cmd_b: Vec3 = (0.0, 0.0, 0.0)
        self.thrust_norm = h
        # The last setpoint's quaternion and body z axis, and the command they came from.
        self._qd_of: AttitudeCommand | None = None
        self._qd: quat.Quat = (1.0, 0.0, 0.0, 0.0)
        self._qd_z: Vec3 = (0.0, 0.0, 1.0)
        # Rate stage.
        k = (p.mc_rollrate_k, p.mc_pitchrate_k, p.mc_yawrate_k)
        self._kp = (k[0] * p.mc_rollrate_p, k[1] * p.mc_pitchrate_p, k[2] * p.mc_yawrate_p)
        self._ki = (k[0] * p.mc_rollrate_i, k[1] * p.mc_pitchrate_i, k[2] * p.mc_yawrate_i)
        self._kd = (k[0] * p.mc_rollrate_d, k[1] * p.mc_pitchrate_d, k[2] * p.mc_yawrate_d)
        self._kff = (p.mc_rollrate_ff, p.mc_pitchrate_ff, p.mc_yawrate_ff)
        self._int_lim = (p.mc_rr_int_lim, p.mc_pr_int_lim, p.mc_yr_int_lim)
        fs = 1.0 / rate_dt_s
        self._gyro_lp = Butterworth2x3(fs, p.imu_gyro_cutoff)
        self._dgyro_lp = Butterworth2x3(fs, p.imu_dgyro_cutoff)
        self._prev_rate: Vec3 | None = None
        self._yaw_lp = LowPass(rate_dt_s, p.mc_yaw_tq_cutoff)
        self._int = [0.0, 0.0, 0.0]
        self._sat = (0, 0, 0)
        self.torque_norm: Vec3 = (0.0, 0.0, 0.0)

    # -- mass / hover thrust ------------------------------------------------------------------
    def set_mass(self, mass_kg: float) -> None:
        """Set the hover thrust from a mass (MPC_THR_HOVER) and restart the estimator there.

        Only a change does that (a parameter set): the daemon repeats its mass every cycle.
        """
        if check_mass(mass_kg) == self.mass_kg:
            return
        self.mass_kg = mass_kg
        h = mass_kg * G_MPS2 / self.thrust_unit_n
        self._update_hover_thrust(h)
        self.hte.reset(h)

    def _update_hover_thrust(self, new: float) -> None:
        # PositionControl::updateHoverThrust: keep the thrust, move the integrator (ENU).
        old = self.hover_thrust
        self.hover_thrust = new
        az = self.acc_sp_w[2]
        self._vel_int[2] += (az + G_MPS2) * old / new - G_MPS2 - az

    def torque_per_rad(self, axis: int) -> float:
        """Proportional torque per radian of attitude offset with the UAV still (N m / rad)."""
        return self._att_gain[axis] * self._kp[axis] * self.units[axis]

    @property
    def integral_nm(self) -> Vec3:
        """The rate integrators in N m."""
        u = self.units
        return (self._int[0] * u[0], self._int[1] * u[1], self._int[2] * u[2])

    # -- position stage -----------------------------------------------------------------------
    def position_update(
        self, dt_s: float, ref: Reference, pos_w_m: Vec3, vel_w_mps: Vec3, attitude_rad: Vec3
    ) -> AttitudeCommand:
        """One cycle of PX4's position and velocity control on the state estimate."""
        p = self.p
        prev = self._prev_vel
        self._prev_vel = vel_w_mps
        vd = [0.0, 0.0, 0.0]
        for i in range(3):
            raw = 0.0 if prev is None else (vel_w_mps[i] - prev[i]) / dt_s
            vd[i] = self._vel_dot[i].update(raw)
        kp = (p.mpc_xy_p, p.mpc_xy_p, p.mpc_z_p)
        vsp = [ref.vel_w_mps[i] + kp[i] * (ref.pos_w_m[i] - pos_w_m[i]) for i in range(3)]
        vxy = math.hypot(vsp[0], vsp[1])
        if vxy > p.mpc_xy_vel_max:
            vsp[0] *= p.mpc_xy_vel_max / vxy
            vsp[1] *= p.mpc_xy_vel_max / vxy
        vsp[2] = min(max(vsp[2], -p.mpc_z_vel_max_dn), p.mpc_z_vel_max_up)
        kpv = (p.mpc_xy_vel_p_acc, p.mpc_xy_vel_p_acc, p.mpc_z_vel_p_acc)
        kiv = (p.mpc_xy_vel_i_acc, p.mpc_xy_vel_i_acc, p.mpc_z_vel_i_acc)
        kdv = (p.mpc_xy_vel_d_acc, p.mpc_xy_vel_d_acc, p.mpc_z_vel_d_acc)
        ev = [vsp[i] - vel_w_mps[i] for i in range(3)]
        acc = [
            ref.acc_w_mps2[i] + kpv[i] * ev[i] + self._vel_int[i] - kdv[i] * vd[i]
            for i in range(3)
        ]
        self.acc_sp_w = (acc[0], acc[1], acc[2])
        # Acceleration -> thrust vector (horizontal and vertical decoupled).
        bz = [acc[0], acc[1], G_MPS2]
        h_xy = math.hypot(bz[0], bz[1])
        if h_xy > bz[2] * self._tan_tilt:
            s = bz[2] * self._tan_tilt / h_xy
            bz[0] *= s
            bz[1] *= s
        n = math.sqrt(bz[0] ** 2 + bz[1] ** 2 + bz[2] ** 2)
        bz = [bz[0] / n, bz[1] / n, bz[2] / n]
        h = self.hover_thrust
        thrust_up = h + acc[2] * h / G_MPS2
        collective = max(thrust_up / bz[2], p.mpc_thr_min)
        thr = [bz[0] * collective, bz[1] * collective, bz[2] * collective]
        if (thr[2] <= p.mpc_thr_min and ev[2] <= 0.0) or (
            thr[2] >= p.mpc_thr_max and ev[2] >= 0.0
        ):
            ev[2] = 0.0
        # Vertical priority with a horizontal margin, then the horizontal limit.
        xy = math.hypot(thr[0], thr[1])
        tmax2 = p.mpc_thr_max**2
        margin = min(xy, p.mpc_thr_xy_marg)
        thr[2] = min(thr[2], math.sqrt(max(tmax2 - margin * margin, 0.0)))
        xy_max = math.sqrt(max(tmax2 - thr[2] * thr[2], 0.0))
        if xy > xy_max:
            thr[0] *= xy_max / xy
            thr[1] *= xy_max / xy
        # Tracking anti-windup of the horizontal integrator.
        prod = (thr[0] * G_MPS2 / h, thr[1] * G_MPS2 / h)
        limited = prod if acc[0] ** 2 + acc[1] ** 2 > prod[0] ** 2 + prod[1] ** 2 else acc[:2]
        arw = 2.0 / kpv[0]
        ev[0] -= arw * (acc[0] - limited[0])
        ev[1] -= arw * (acc[1] - limited[1])
        for i in range(3):
            self._vel_int[i] += ev[i] * kiv[i] * dt_s
        self._vel_int[2] = min(max(self._vel_int[2], -G_MPS2), G_MPS2)
        if p.mpc_use_hte:
            self._update_hover_thrust(self.hte.update(dt_s, vd[2], thr[2]))
        tn = math.sqrt(thr[0] ** 2 + thr[1] ** 2 + thr[2] ** 2)
        roll, pitch, yaw = _attitude_from_body_z(
            (thr[0] / tn, thr[1] / tn, thr[2] / tn), ref.yaw_rad
        )
        return AttitudeCommand(roll, pitch, yaw, tn * self.thrust_unit_n)

    # -- attitude stage -----------------------------------------------------------------------
    def attitude_update(self, dt_s: float, cmd: AttitudeCommand, attitude_rad: Vec3) -> None:
        """PX4's quaternion attitude P with the reduced (tilt-first) setpoint and yaw weight."""
        q = quat.quat_from_euler(*attitude_rad)
        if cmd is not self._qd_of:  # a new setpoint (the loop runs faster than it changes)
            qd = quat.quat_from_euler(cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad)
            self._qd_of, self._qd, self._qd_z = cmd, qd, quat.z_axis(qd)
        qd = self._qd
        qd_red = quat.mul(quat.shortest_arc(quat.z_axis(q), self._qd_z), q)
        dyaw = quat.canonical(quat.mul(quat.conj(qd_red), qd))
        w = dyaw[0]  # both clamped to [-1, 1] (min(max(v, -1), 1), as comparisons)
        w = -1.0 if w < -1.0 else w
        w = 1.0 if w > 1.0 else w
        z = dyaw[3]
        z = -1.0 if z < -1.0 else z
        z = 1.0 if z > 1.0 else z
        yw = self._yaw_w
        turn = (math.cos(yw * math.acos(w)), 0.0, 0.0, math.sin(yw * math.asin(z)))
        qd_w = quat.mul(qd_red, turn)
        qe = quat.canonical(quat.mul(quat.conj(q), qd_w))
        k = self._att_gain
        gains = (k[0], k[1], k[2] / yw if yw > 1e-4 else k[2])
        out = []
        for i in range(3):
            r = 2.0 * qe[i + 1] * gains[i]
            m = self._rate_max[i]
            out.append(m if r > m else (-m if r < -m else r))
        self.rate_cmd_b = (out[0], out[1], out[2])
        self.thrust_norm = cmd.thrust_n / self.thrust_unit_n

    # -- rate stage ---------------------------------------------------------------------------
    def rate_update(self, dt_s: float, rate_b: Vec3) -> tuple[float, Vec3]:
        """PX4's rate PID on the (bias-corrected) gyro, then the allocation."""
        prev = self._prev_rate
        self._prev_rate = rate_b
        sp = self.rate_cmd_b
        w = self._gyro_lp.update(rate_b)
        if prev is None:
            dw = self._dgyro_lp.update((0.0, 0.0, 0.0))
        else:
            dw = self._dgyro_lp.update(
                (
                    (rate_b[0] - prev[0]) / dt_s,
                    (rate_b[1] - prev[1]) / dt_s,
                    (rate_b[2] - prev[2]) / dt_s,
                )
            )
        kp, ki, kd, kff = self._kp, self._ki, self._kd, self._kff
        sat, lims, integ = self._sat, self._int_lim, self._int
        u = [0.0, 0.0, 0.0]
        for i in range(3):
            s = sp[i]
            e = s - w[i]
            u[i] = kp[i] * e + integ[i] - kd[i] * dw[i] + kff[i] * s
            # No integration in the direction the allocation saturated.
            if sat[i] > 0:
                if e > 0.0:
                    e = 0.0
            elif sat[i] < 0 and e < 0.0:
                e = 0.0
            f = e / I_FACTOR_RATE_RAD_S
            f = 1.0 - f * f
            if not f > 0.0:
                f = 0.0
            v = integ[i] + f * ki[i] * e * dt_s
            lim = lims[i]
            if v < -lim:
                v = -lim
            if v > lim:
                v = lim
            integ[i] = v
        u[2] = self._yaw_lp.update(u[2])
        self.torque_norm = (u[0], u[1], u[2])
        _, torque, thrust, self._sat = self.alloc.allocate_values(
            u[0], u[1], u[2], self.thrust_norm
        )
        return thrust, torque


def _attitude_from_body_z(bz: Vec3, yaw_rad: float) -> Vec3:
    """ZYX Euler angles of the attitude with body z ``bz`` and heading ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    # y = z x x_c (x_c the heading direction), x = y x z.
    y = (-bz[2] * s, bz[2] * c, bz[0] * s - bz[1] * c)
    n = math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2)
    y = (y[0] / n, y[1] / n, y[2] / n)
    x = (
        y[1] * bz[2] - y[2] * bz[1],
        y[2] * bz[0] - y[0] * bz[2],
        y[0] * bz[1] - y[1] * bz[0],
    )
    r = (x[0], y[0], bz[0], x[1], y[1], bz[1], x[2], y[2], bz[2])
    return euler_zyx(r)
