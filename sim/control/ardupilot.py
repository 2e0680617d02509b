"""ArduCopter 4.5 flight control: position controller, attitude controller, rate PIDs, mixer.

The structure of ArduPilot's libraries in the project's ENU / FLU frames, with the defaults of
:class:`uavarm.sim.scenario.params.ArduPilotParams`:

**Position** (``AC_PosControl``): horizontal position error -> velocity target by the sqrt
controller (PSC_POSXY_P, acceleration WPNAV_ACCEL) plus the reference velocity; velocity PID
(``AC_PID_2D``: PSC_VELXY_P/I/D, error low-pass FLTE, derivative low-pass FLTD, integrator
IMAX, frozen while the lean angle is limited) plus the reference acceleration -> lean angles
``pitch = atan(a_fwd / g)``, ``roll = atan(-a_left cos(pitch) / g)`` in the heading frame,
acceleration limited to ``g tan(ANGLE_MAX)``. Vertical: sqrt controller (PSC_POSZ_P,
PILOT_ACCEL_Z) -> velocity P (PSC_VELZ_P) -> acceleration PID (PSC_ACCZ_P/I/D, FLTE, IMAX,
per mille throttle) on the measured vertical acceleration, plus the learnt hover throttle
(MOT_THST_HOVER, MOT_HOVER_LEARN: ``h += dt / (dt + 10 s) (throttle - h)``); the throttle is
boosted by ``1 / cos(tilt)`` and low-passed at 2 Hz by the motors (POSCONTROL_THROTTLE_CUTOFF
_FREQ). The mass parameter sets the hover throttle ``m g / T_max``.

**Attitude** (``AC_AttitudeControl``): with ATC_RATE_FF_ENAB the attitude target follows the
desired Euler angles through input shaping: ``rate += sqrt_controller(desired - target,
1 / ATC_INPUT_TC, ATC_ACCEL_*_MAX)``, its change limited by the same acceleration; the target
integrates that rate, which is fed forward into the body-rate target. The angle error between
target and estimate gives ``sqrt_controller(error, ATC_ANG_*_P, ATC_ACCEL_*_MAX / 2)``.

**Rates** (``AC_AttitudeControl_Multi``, ``AC_PID``): gyro low-passed at INS_GYRO_FILTER
(2nd order); per axis the target filtered at FLTT, the error at FLTE, the error's derivative at
FLTD; ``out = P e + I + D e'``, the integrator frozen while the mixer is at a limit in its
direction and clamped to IMAX, outputs within +-1; the mixer
(:class:`~uavarm.sim.control.allocation.ArduPilotMixer`) turns them into motor commands.
"""

from __future__ import annotations

import math

from uavarm.sim.control import quat
from uavarm.sim.control.allocation import ArduPilotMixer, airframe
from uavarm.sim.control.base import check_mass
from uavarm.sim.control.filters import Butterworth2x3, LowPass, lowpass_alpha
from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3
from uavarm.sim.physics.rotation import wrap_pi
from uavarm.sim.scenario.params import G_MPS2, ArduPilotParams, UavParams

THST_HOVER_TC_S = 10.0  # AP_MOTORS_THST_HOVER_TC
THST_HOVER_MIN = 0.125
THST_HOVER_MAX = 0.6875
ACCEL_RP_CONTROLLER_RAD_S2 = (math.radians(40.0), math.radians(720.0))
ACCEL_Y_CONTROLLER_RAD_S2 = (math.radians(10.0), math.radians(120.0))


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """ArduPilot's sqrt controller: linear near zero, constant deceleration beyond."""
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        linear = second_ord_lim / (p * p)
        if error > linear:
            rate = math.sqrt(2.0 * second_ord_lim * (error - linear / 2.0))
        elif error < -linear:
            rate = -math.sqrt(2.0 * second_ord_lim * (-error - linear / 2.0))
        else:
            rate = error * p
    if dt_s > 0.0:
        lim = abs(error) / dt_s
        rate = min(max(rate, -lim), lim)
    return rate


class ApPid:
    """``AC_PID.update_all``: target, error and derivative filters, integrator with IMAX."""

    def __init__(
        self,
        dt_s: float,
        p: float,
        i: float,
        d: float,
        imax: float,
        fltt_hz: float,
        flte_hz: float,
        fltd_hz: float,
    ) -> None:
        self.kp, self.ki, self.kd, self.imax = p, i, d, imax
        self.a_t = lowpass_alpha(dt_s, fltt_hz)
        self.a_e = lowpass_alpha(dt_s, flte_hz)
        self.a_d = lowpass_alpha(dt_s, fltd_hz)
        self.target = 0.0
        self.error = 0.0
        self.derivative = 0.0
        self.integrator = 0.0
        self._reset = True

    def update(self, target: float, measurement: float, dt_s: float, limit: bool) -> float:
        """One update; ``limit``: the output is saturated (the integrator may only shrink)."""
        if self._reset:
            self._reset = False
            self.target = target
            self.error = target - measurement
            self.derivative = 0.0
        else:
            last = self.error
            self.target += self.a_t * (target - self.target)
            self.error += self.a_e * ((self.target - measurement) - self.error)
            self.derivative += self.a_d * ((self.error - last) / dt_s - self.derivative)
        e = self.error
        if self.ki != 0.0 and (
            not limit or (self.integrator > 0.0 > e) or (self.integrator < 0.0 < e)
        ):
            self.integrator = min(max(self.integrator + e * self.ki * dt_s, -self.imax), self.imax)
        return self.kp * e + self.integrator + self.kd * self.derivative


class ArduPilotFlightController:
    """ArduCopter's position, attitude and rate controllers with its mixer (module docstring).

    Parameters
    ----------
    p
        The ArduPilot parameters.
    uav
        The airframe (the mixer's factors and the thrust).
    mass_kg
        Initial mass parameter (sets the hover throttle).
    position_dt_s, loop_dt_s
        Steps of the position controller and of the main (attitude and rate) loop.
    """

    profile = "ardupilot"

    def __init__(
        self,
        p: ArduPilotParams,
        uav: UavParams,
        mass_kg: float,
        position_dt_s: float,
        loop_dt_s: float,
    ) -> None:
        self.p = p
        self.mixer = ArduPilotMixer(airframe(uav), p.mot_yaw_headroom / 1000.0)
        self.units = self.mixer.units
        self.thrust_unit_n = self.units[3]
        self.mass_kg = check_mass(mass_kg)
        self.throttle_hover = mass_kg * G_MPS2 / self.thrust_unit_n
        pd = position_dt_s
        self._vel_pid = [
            ApPid(pd, p.psc_velxy_p, p.psc_velxy_i, p.psc_velxy_d, p.psc_velxy_imax / 100.0,
                  0.0, p.psc_velxy_flte, p.psc_velxy_fltd)
            for _ in range(2)
        ]  # fmt: skip
        self._accz_pid = ApPid(
            pd, p.psc_accz_p, p.psc_accz_i, p.psc_accz_d, p.psc_accz_imax, 0.0,
            p.psc_accz_flte, 0.0,
        )  # fmt: skip
        self._prev_vz: float | None = None
        self._lean_limited = False
        self._tan_max = math.tan(math.radians(p.angle_max / 100.0))
        self.throttle = self.throttle_hover
        self._throttle_cmd = self.throttle_hover
        # Attitude: the shaped target (Euler) and its rate.
        self._target: list[float] | None = None
        self._target_rate = [0.0, 0.0, 0.0]
        acc = (p.atc_accel_r_max, p.atc_accel_p_max, p.atc_accel_y_max)
        self._euler_accel = tuple(math.radians(a / 100.0) for a in acc)
        self._ang_p = (p.atc_ang_rll_p, p.atc_ang_pit_p, p.atc_ang_yaw_p)
        lo, hi = ACCEL_RP_CONTROLLER_RAD_S2
        ylo, yhi = ACCEL_Y_CONTROLLER_RAD_S2
        self._angle_accel = (
            min(max(self._euler_accel[0] / 2.0, lo), hi),
            min(max(self._euler_accel[1] / 2.0, lo), hi),
            min(max(self._euler_accel[2] / 2.0, ylo), yhi),
        )
        self.rate_cmd_b: Vec3 = (0.0, 0.0, 0.0)
        # Rates.
        ld = loop_dt_s
        self._rate_pid = [
            ApPid(ld, p.atc_rat_rll_p, p.atc_rat_rll_i, p.atc_rat_rll_d, p.atc_rat_rll_imax,
                  p.atc_rat_rll_fltt, p.atc_rat_rll_flte, p.atc_rat_rll_fltd),
            ApPid(ld, p.atc_rat_pit_p, p.atc_rat_pit_i, p.atc_rat_pit_d, p.atc_rat_pit_imax,
                  p.atc_rat_pit_fltt, p.atc_rat_pit_flte, p.atc_rat_pit_fltd),
            ApPid(ld, p.atc_rat_yaw_p, p.atc_rat_yaw_i, p.atc_rat_yaw_d, p.atc_rat_yaw_imax,
                  p.atc_rat_yaw_fltt, p.atc_rat_yaw_flte, p.atc_rat_yaw_fltd),
        ]  # fmt: skip
        self._gyro_lp = Butterworth2x3(1.0 / ld, p.ins_gyro_filter)
        self._throttle_lp = LowPass(ld, p.throttle_cutoff_hz, self.throttle_hover)
        self._limit = (0, 0, 0)
        self.output: Vec3 = (0.0, 0.0, 0.0)

    def set_mass(self, mass_kg: float) -> None:
        """Set the hover throttle (MOT_THST_HOVER) from a mass (only a change does anything)."""
        if check_mass(mass_kg) == self.mass_kg:
            return
        self.mass_kg = mass_kg
        self.throttle_hover = min(
            max(mass_kg * G_MPS2 / self.thrust_unit_n, THST_HOVER_MIN), THST_HOVER_MAX
        )

    def torque_per_rad(self, axis: int) -> float:
        """Proportional torque per radian of attitude offset with the UAV still (N m / rad)."""
        return self._ang_p[axis] * self._rate_pid[axis].kp * self.units[axis]

    @property
    def integral_nm(self) -> Vec3:
        """The rate integrators in N m."""
        u = self.units
        i = [pid.integrator for pid in self._rate_pid]
        return (i[0] * u[0], i[1] * u[1], i[2] * u[2])

    # -- position -----------------------------------------------------------------------------
    def position_update(
        self, dt_s: float, ref: Reference, pos_w_m: Vec3, vel_w_mps: Vec3, attitude_rad: Vec3
    ) -> AttitudeCommand:
        """One cycle of AC_PosControl (horizontal and vertical) on the state estimate."""
        p = self.p
        ex = ref.pos_w_m[0] - pos_w_m[0]
        ey = ref.pos_w_m[1] - pos_w_m[1]
        en = math.hypot(ex, ey)
        acc_xy = p.wpnav_accel / 100.0
        if en > 1e-9:
            v = sqrt_controller(en, p.psc_posxy_p, acc_xy, dt_s)
            vt = (v * ex / en, v * ey / en)
        else:
            vt = (0.0, 0.0)
        vt = (vt[0] + ref.vel_w_mps[0], vt[1] + ref.vel_w_mps[1])
        a = [
            ref.acc_w_mps2[i]
            + self._vel_pid[i].update(vt[i], vel_w_mps[i], dt_s, self._lean_limited)
            for i in range(2)
        ]
        amax = G_MPS2 * self._tan_max
        an = math.hypot(a[0], a[1])
        self._lean_limited = an > amax
        if self._lean_limited:
            a = [a[0] * amax / an, a[1] * amax / an]
        yaw = attitude_rad[2]
        c, s = math.cos(yaw), math.sin(yaw)
        fwd = a[0] * c + a[1] * s
        left = -a[0] * s + a[1] * c
        pitch = math.atan(fwd / G_MPS2)
        roll = math.atan(-left * math.cos(pitch) / G_MPS2)
        # Vertical.
        ez = ref.pos_w_m[2] - pos_w_m[2]
        vz = sqrt_controller(ez, p.psc_posz_p, p.pilot_accel_z / 100.0, dt_s) + ref.vel_w_mps[2]
        az_t = p.psc_velz_p * (vz - vel_w_mps[2]) + ref.acc_w_mps2[2]
        prev = self._prev_vz
        self._prev_vz = vel_w_mps[2]
        az_meas = 0.0 if prev is None else (vel_w_mps[2] - prev) / dt_s
        limit = self.throttle >= 1.0 or self.throttle <= 0.0
        thr = (
            self._accz_pid.update(az_t * 100.0, az_meas * 100.0, dt_s, limit) * 0.001
            + self.throttle_hover
        )
        tilt_cos = max(math.cos(attitude_rad[0]) * math.cos(attitude_rad[1]), 0.5)
        self.throttle = min(max(thr / tilt_cos, 0.0), 1.0)
        if p.mot_hover_learn:
            h = self.throttle_hover + dt_s / (dt_s + THST_HOVER_TC_S) * (
                thr - self.throttle_hover
            )
            self.throttle_hover = min(max(h, THST_HOVER_MIN), THST_HOVER_MAX)
        return AttitudeCommand(roll, pitch, ref.yaw_rad, self.throttle * self.thrust_unit_n)

    # -- attitude -----------------------------------------------------------------------------
    def attitude_update(self, dt_s: float, cmd: AttitudeCommand, attitude_rad: Vec3) -> None:
        """Input shaping, angle sqrt controller and the shaped rate's feedforward."""
        p = self.p
        desired = (cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad)
        if self._target is None:
            self._target = list(desired)
        tgt = self._target
        if p.atc_rate_ff_enab:
            for i in range(3):
                err = wrap_pi(desired[i] - tgt[i])
                want = sqrt_controller(
                    err, 1.0 / max(p.atc_input_tc, 0.01), self._euler_accel[i], dt_s
                )
                dv = self._euler_accel[i] * dt_s
                r = self._target_rate[i]
                self._target_rate[i] = min(max(want, r - dv), r + dv)
                tgt[i] = wrap_pi(tgt[i] + self._target_rate[i] * dt_s)
        else:
            self._target = tgt = list(desired)
            self._target_rate = [0.0, 0.0, 0.0]
        qt = quat.quat_from_euler(tgt[0], tgt[1], tgt[2])
        q = quat.quat_from_euler(*attitude_rad)
        rel = quat.canonical(quat.mul(quat.conj(q), qt))
        out = []
        # Euler-rate feedforward as a body rate of the target, seen from the body.
        ff = _euler_rate_to_body(tgt[0], tgt[1], self._target_rate)
        ffb = _rotate(rel, ff)
        for i in range(3):
            err = 2.0 * rel[i + 1]
            out.append(sqrt_controller(err, self._ang_p[i], self._angle_accel[i], dt_s) + ffb[i])
        self.rate_cmd_b = (out[0], out[1], out[2])
        self._throttle_cmd = cmd.thrust_n / self.thrust_unit_n

    # -- rates --------------------------------------------------------------------------------
    def rate_update(self, dt_s: float, rate_b: Vec3) -> tuple[float, Vec3]:
        """Run the rate PIDs on the low-passed gyro, then the mixer."""
        sp = self.rate_cmd_b
        w = self._gyro_lp.update(rate_b)
        u = []
        for i in range(3):
            o = self._rate_pid[i].update(sp[i], w[i], dt_s, self._limit[i] != 0)
            u.append(min(max(o, -1.0), 1.0))
        self.output = (u[0], u[1], u[2])
        thr = self._throttle_lp.update(self._throttle_cmd)
        _, torque, thrust, self._limit = self.mixer.allocate_values(u[0], u[1], u[2], thr)
        return thrust, torque


def _euler_rate_to_body(roll: float, pitch: float, rate: list[float]) -> Vec3:
    """Body rates of ZYX Euler-angle rates (AC_AttitudeControl::euler_rate_to_ang_vel)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    dr, dp, dy = rate
    return (dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy)


def _rotate(q: quat.Quat, v: Vec3) -> Vec3:
    """Rotate ``v`` by unit quaternion ``q`` (q v q*)."""
    r = quat.quat_to_matrix(q)
    return (
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    )
