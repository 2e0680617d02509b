"""Torque feed-forward through the attitude loop: angle offsets the loop turns into torque.

The flight controller's attitude loop (its configured structure and gains, not something
measured: the generic form's keys, or an autopilot's published parameters with the airframe's
N m per normalized torque unit) is, per body axis i:

    rate command  w_c = e_i / tau_i            (angle error e, tau = 1 / angle P)
    torque        u   = P_i (w_c - w) + I      (rate P in N m per rad/s: J bw, or K P unit)
    integrator    I'  = k_i P_i (w_c - w)      (k_i = rate I / rate P, clamped to +-I_max)

plus, for the autopilots, a D term, filters and (ArduPilot) input shaping, which with the UAV
held still only delay or advance the torque (:meth:`AttitudeLoop.torque_lag_s`; the caller
reads the plan that much further ahead). An attitude-setpoint offset d with the UAV held still
(w = 0, attitude unchanged) gives the proportional torque P = (P_i / tau) d, and the integrator
then grows with I' = k_i P.
To cancel an arm torque M with the UAV not moving, P + I = -M at all times, so

    d = (-M - I) tau / (J bw),    I' = k_i (-M - I):

the integrator's arm-induced part follows -M with the time constant 1 / k_i, and the offset
fades as it takes over. :class:`TorqueFeedforward` runs that integrator inside the corrector
(superposition: only the part the arm's torque causes; the flight's own part is not ours to
know and needs no cancelling). The offset is held for one cycle by the adder, so a forward
Euler step of the modelled integrator is exactly what the real one integrates while the UAV
stays still. The integrator starts as if the torque it first sees had long been held.

Small angles: the body axes x, y, z are taken as the roll, pitch and yaw offsets of the
adder, right near hover where the compensation acts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.cycle import Vec3


@dataclass(frozen=True)
class AttitudeLoop:
    """The attitude loop's configured structure and gains (per body axis x, y, z).

    Per axis: angle P ``w_c = e / tau``; rate PID with proportional gain ``rate_p`` (N m per
    rad/s), integral ``I' = k_i rate_p (w_c - w)`` clamped at ``integral_limit``, derivative
    ``rate_d`` (N m per rad/s^2; on the measured rate, or on the rate error when
    ``d_on_error``); first-order lags of the rate error (``error_tau``: ArduPilot's FLTT and
    FLTE) and of the torque output (``output_tau``: PX4's yaw torque low-pass), and the input
    shaping of the angle setpoint with its rate fed forward (``shaping_tau``: ArduPilot's
    ATC_INPUT_TC; 0: none). The stiff loop is ``rate_p = J bw`` with nothing else.
    """

    tau_s: Vec3  # angle error -> rate command time constants (roll, pitch, yaw): 1 / angle P
    rate_p_nm_per_rad_s: Vec3  # rate loop proportional gain, N m per rad/s
    integral_gain_per_s: Vec3  # I' = k_i rate_p (rate error): integral over proportional gain
    integral_limit_nm: Vec3  # the integrators' clamps
    inertia_kgm2: Vec3  # the nominal inertia (the bare UAV's, for the loop's response time)
    rate_d_nm_per_rad_s2: Vec3 = (0.0, 0.0, 0.0)
    d_on_error: bool = False
    error_tau_s: Vec3 = (0.0, 0.0, 0.0)
    output_tau_s: Vec3 = (0.0, 0.0, 0.0)
    shaping_tau_s: float = 0.0
    source: str = "generic"

    def __post_init__(self) -> None:
        values = (*self.tau_s, *self.rate_p_nm_per_rad_s, *self.inertia_kgm2,
                  *self.integral_limit_nm)  # fmt: skip
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ValueError("attitude loop: time constants, gains, inertia and limits > 0")
        others = (*self.integral_gain_per_s, *self.rate_d_nm_per_rad_s2, *self.error_tau_s,
                  *self.output_tau_s, self.shaping_tau_s)  # fmt: skip
        if not all(math.isfinite(v) and v >= 0.0 for v in others):
            raise ValueError("attitude loop: integral gains, D gains and lags must be >= 0")

    @classmethod
    def generic(
        cls,
        tau_s: Vec3,
        bandwidth_rad_s: float,
        integral_gain_per_s: float,
        integral_limit_nm: float,
        inertia_kgm2: Vec3,
    ) -> AttitudeLoop:
        """Return the stiff loop's form: rate P ``J bw``, one integral gain and clamp."""
        j = inertia_kgm2
        return cls(
            tau_s,
            (j[0] * bandwidth_rad_s, j[1] * bandwidth_rad_s, j[2] * bandwidth_rad_s),
            (integral_gain_per_s,) * 3,
            (integral_limit_nm,) * 3,
            inertia_kgm2,
        )

    def torque_per_rad(self, axis: int) -> float:
        """Proportional torque per radian of attitude offset on ``axis`` (N m / rad)."""
        return self.rate_p_nm_per_rad_s[axis] / self.tau_s[axis]

    def torque_lag_s(self, axis: int) -> float:
        """Return how much later than the proportional command the torque comes (s, may be < 0).

        First order: the error and output lags add; input shaping lags by its time constant,
        and its fed-forward rate leads by the angle loop's ``tau``; a D term on the error leads
        by ``rate_d / rate_p``.
        """
        lag = self.error_tau_s[axis] + self.output_tau_s[axis]
        if self.shaping_tau_s > 0.0:
            lag += self.shaping_tau_s - self.tau_s[axis]
        if self.d_on_error:
            lag -= self.rate_d_nm_per_rad_s2[axis] / self.rate_p_nm_per_rad_s[axis]
        return lag


def attitude_loop_from_config(config: CorrectionConfig) -> AttitudeLoop | None:
    """Return the configured attitude loop, or None while the nominal inertia is not given.

    ``autopilot = "generic"`` reads the loop keys of ``[correction]`` (``attitude_tau_s`` ...);
    ``"px4"`` and ``"ardupilot"`` read the autopilot's parameters from ``autopilot_params``
    (defaults: the autopilot's published ones, :data:`PX4_DEFAULTS`,
    :data:`ARDUPILOT_DEFAULTS`) and the airframe's N m per normalized torque unit
    (``torque_unit_*_nm``).
    """
    inertia = (config.uav_jxx_kgm2, config.uav_jyy_kgm2, config.uav_jzz_kgm2)
    if not all(math.isfinite(j) for j in inertia):
        return None
    if config.autopilot == "px4":
        return px4_loop(autopilot_values(config), _units(config), inertia)
    if config.autopilot == "ardupilot":
        return ardupilot_loop(autopilot_values(config), _units(config), inertia)
    return AttitudeLoop.generic(
        (config.attitude_tau_s, config.attitude_tau_s, config.yaw_tau_s),
        config.rate_bandwidth_rad_s,
        config.rate_integral_gain,
        config.rate_integral_limit_nm,
        inertia,
    )


# The autopilots' published defaults of the parameters the loop model reads (PX4 v1.15:
# mc_att_control, mc_rate_control, sensors; ArduCopter 4.5: AC_AttitudeControl(_Multi)).
PX4_DEFAULTS: dict[str, float] = {
    "mc_roll_p": 6.5, "mc_pitch_p": 6.5, "mc_yaw_p": 2.8,
    "mc_rollrate_p": 0.15, "mc_rollrate_i": 0.2, "mc_rollrate_d": 0.003, "mc_rollrate_k": 1.0,
    "mc_pitchrate_p": 0.15, "mc_pitchrate_i": 0.2, "mc_pitchrate_d": 0.003,
    "mc_pitchrate_k": 1.0,
    "mc_yawrate_p": 0.2, "mc_yawrate_i": 0.1, "mc_yawrate_d": 0.0, "mc_yawrate_k": 1.0,
    "mc_rr_int_lim": 0.3, "mc_pr_int_lim": 0.3, "mc_yr_int_lim": 0.3,
    "mc_yaw_tq_cutoff": 2.0, "imu_gyro_cutoff": 40.0, "imu_dgyro_cutoff": 20.0,
}  # fmt: skip
ARDUPILOT_DEFAULTS: dict[str, float] = {
    "atc_ang_rll_p": 4.5, "atc_ang_pit_p": 4.5, "atc_ang_yaw_p": 4.5, "atc_input_tc": 0.15,
    "atc_rate_ff_enab": 1.0,
    "atc_rat_rll_p": 0.135, "atc_rat_rll_i": 0.135, "atc_rat_rll_d": 0.0036,
    "atc_rat_rll_imax": 0.5, "atc_rat_rll_fltt": 20.0, "atc_rat_rll_flte": 0.0,
    "atc_rat_pit_p": 0.135, "atc_rat_pit_i": 0.135, "atc_rat_pit_d": 0.0036,
    "atc_rat_pit_imax": 0.5, "atc_rat_pit_fltt": 20.0, "atc_rat_pit_flte": 0.0,
    "atc_rat_yaw_p": 0.18, "atc_rat_yaw_i": 0.018, "atc_rat_yaw_d": 0.0,
    "atc_rat_yaw_imax": 0.5, "atc_rat_yaw_fltt": 20.0, "atc_rat_yaw_flte": 2.5,
    "ins_gyro_filter": 20.0,
}  # fmt: skip
AUTOPILOT_DEFAULTS = {"px4": PX4_DEFAULTS, "ardupilot": ARDUPILOT_DEFAULTS}


def autopilot_values(config: CorrectionConfig) -> dict[str, float]:
    """Return the autopilot's parameters: its published defaults with the configured ones over.

    Raises
    ------
    ValueError
        For a parameter the model of this autopilot does not know.
    """
    defaults = AUTOPILOT_DEFAULTS.get(config.autopilot, {})
    given = dict(config.autopilot_params)
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ValueError(
            f"correction.autopilot_params: not a {config.autopilot} parameter the loop model "
            f"reads: {', '.join(unknown)}"
        )
    return {**defaults, **given}


def _units(config: CorrectionConfig) -> Vec3:
    units = (config.torque_unit_roll_nm, config.torque_unit_pitch_nm, config.torque_unit_yaw_nm)
    if not all(math.isfinite(u) and u > 0.0 for u in units):
        raise ValueError(
            f"correction: autopilot {config.autopilot!r} needs torque_unit_roll_nm, "
            "torque_unit_pitch_nm and torque_unit_yaw_nm (N m per normalized torque unit of "
            "the airframe's allocation)"
        )
    return units


def _lag_s(cutoff_hz: float) -> float:
    """Time constant of a first-order low-pass (0 for no filter)."""
    return 0.0 if cutoff_hz <= 0.0 else 1.0 / (2.0 * math.pi * cutoff_hz)


def px4_loop(v: dict[str, float], units: Vec3, inertia: Vec3) -> AttitudeLoop:
    """PX4's loop: angle P, rate PID in normalized torque (times ``units``), yaw torque low-pass.

    The gyro low-pass (IMU_GYRO_CUTOFF, 2nd-order Butterworth: about ``sqrt(2) / (2 pi fc)``
    of delay) sits in the rate feedback, not between a setpoint offset and the torque.
    """
    axes = ("roll", "pitch", "yaw")
    k = tuple(v[f"mc_{a}rate_k"] for a in axes)
    p = tuple(k[i] * v[f"mc_{a}rate_p"] * units[i] for i, a in enumerate(axes))
    i_gain = tuple(
        v[f"mc_{a}rate_i"] / v[f"mc_{a}rate_p"] if v[f"mc_{a}rate_p"] > 0 else 0.0 for a in axes
    )
    d = tuple(k[i] * v[f"mc_{a}rate_d"] * units[i] for i, a in enumerate(axes))
    lims = (v["mc_rr_int_lim"] * units[0], v["mc_pr_int_lim"] * units[1],
            v["mc_yr_int_lim"] * units[2])  # fmt: skip
    return AttitudeLoop(
        tau_s=(1.0 / v["mc_roll_p"], 1.0 / v["mc_pitch_p"], 1.0 / v["mc_yaw_p"]),
        rate_p_nm_per_rad_s=(p[0], p[1], p[2]),
        integral_gain_per_s=(i_gain[0], i_gain[1], i_gain[2]),
        integral_limit_nm=lims,
        inertia_kgm2=inertia,
        rate_d_nm_per_rad_s2=(d[0], d[1], d[2]),
        output_tau_s=(0.0, 0.0, _lag_s(v["mc_yaw_tq_cutoff"])),
        source="px4",
    )


def ardupilot_loop(v: dict[str, float], units: Vec3, inertia: Vec3) -> AttitudeLoop:
    """ArduPilot's loop, linearized for small angles.

    The angle sqrt controller is ``ATC_ANG_*_P`` times the error for small errors; with
    ATC_RATE_FF_ENAB the attitude target follows the setpoint with ATC_INPUT_TC and its rate is
    fed forward; the rate PID acts on the error filtered at FLTT and FLTE, its D term on the
    error.
    """
    axes = ("rll", "pit", "yaw")
    p = tuple(v[f"atc_rat_{a}_p"] * units[i] for i, a in enumerate(axes))
    i_gain = tuple(
        v[f"atc_rat_{a}_i"] / v[f"atc_rat_{a}_p"] if v[f"atc_rat_{a}_p"] > 0 else 0.0
        for a in axes
    )
    d = tuple(v[f"atc_rat_{a}_d"] * units[i] for i, a in enumerate(axes))
    lims = tuple(v[f"atc_rat_{a}_imax"] * units[i] for i, a in enumerate(axes))
    err = tuple(_lag_s(v[f"atc_rat_{a}_fltt"]) + _lag_s(v[f"atc_rat_{a}_flte"]) for a in axes)
    return AttitudeLoop(
        tau_s=tuple(1.0 / v[f"atc_ang_{a}_p"] for a in axes),  # type: ignore[arg-type]
        rate_p_nm_per_rad_s=(p[0], p[1], p[2]),
        integral_gain_per_s=(i_gain[0], i_gain[1], i_gain[2]),
        integral_limit_nm=(lims[0], lims[1], lims[2]),
        inertia_kgm2=inertia,
        rate_d_nm_per_rad_s2=(d[0], d[1], d[2]),
        d_on_error=True,
        error_tau_s=(err[0], err[1], err[2]),
        shaping_tau_s=v["atc_input_tc"] if v["atc_rate_ff_enab"] else 0.0,
        source="ardupilot",
    )


@dataclass(frozen=True)
class TorqueOffsets:
    """Angle offsets for one cycle (body x, y, z ~ roll, pitch, yaw) and the modelled integrator."""

    offset_rad: Vec3
    held_nm: Vec3  # torque the modelled integrator holds against the arm (before this cycle)


class TorqueFeedforward:
    """The modelled integrator and the offsets that cancel the rest of the arm's torque."""

    def __init__(self, loop: AttitudeLoop) -> None:
        self.loop = loop
        self._held: list[float] | None = None
        self._last_t_us: int | None = None
        self._last_torque: Vec3 = (0.0, 0.0, 0.0)

    @property
    def held_nm(self) -> Vec3:
        """Torque the modelled integrator holds (zeros before the first step)."""
        h = self._held or [0.0, 0.0, 0.0]
        return (h[0], h[1], h[2])

    def reset(self, torque_b_nm: Vec3) -> None:
        """Start over as if ``torque_b_nm`` had long been held (the integrator holds it all)."""
        self._held = [-torque_b_nm[0], -torque_b_nm[1], -torque_b_nm[2]]
        self._last_torque = torque_b_nm

    def absorb(self, delta_nm: Vec3, elapsed_s: float) -> None:
        """Count a torque the model did not know of as partly held by the loop's integrator.

        ``delta_nm`` has acted on the vehicle for ``elapsed_s`` without being fed forward (a
        payload picked up heavier than the firmware was told, the told mass corrected
        since): the real integrator has gathered the part ``1 - exp(-k_i elapsed)`` of it
        that this model's integrator would have gathered for a torque it had to hold alone;
        the offsets cover the rest from now on. An infinite ``elapsed_s`` holds it all.
        """
        if self._held is None:
            return
        for i in range(3):
            k = self.loop.integral_gain_per_s[i]
            f = 1.0 if math.isinf(elapsed_s) else 1.0 - math.exp(-k * max(elapsed_s, 0.0))
            lim = self.loop.integral_limit_nm[i]
            self._held[i] = min(max(self._held[i] - f * delta_nm[i], -lim), lim)

    def step(self, t_us: int, torque_b_nm: Vec3) -> TorqueOffsets:
        """Offsets for the torque to cancel from ``t_us`` on, and the integrator advanced to it.

        ``torque_b_nm`` is the arm's torque the loop's output must meet (already led by the
        caller); the integrator integrates the previous cycle's proportional torque over the
        time since then.
        """
        loop = self.loop
        if self._held is None or self._last_t_us is None:
            self.reset(torque_b_nm)
        else:
            dt = min(max((t_us - self._last_t_us) * 1e-6, 0.0), 0.1)
            for i in range(3):
                k = loop.integral_gain_per_s[i] * dt
                lim = loop.integral_limit_nm[i]
                proportional = -self._last_torque[i] - self._held[i]
                self._held[i] = min(max(self._held[i] + k * proportional, -lim), lim)
        assert self._held is not None
        self._last_t_us = t_us
        held = (self._held[0], self._held[1], self._held[2])
        self._last_torque = torque_b_nm
        offs = tuple((-torque_b_nm[i] - held[i]) / loop.torque_per_rad(i) for i in range(3))
        return TorqueOffsets((offs[0], offs[1], offs[2]), held)


class OffsetTorque:
    """The torque an applied attitude offset adds through the loop: (J bw / tau) (d + k_i ∫d).

    An offset d enters the rate loop as a rate command d / tau, so for the loop it is the
    same as an external torque of its proportional part plus what the integrator builds from
    it. The model's residual check adds this to the arm's torque (both act on the UAV body);
    with the feed-forward working the sum stays at the torque held before the move.
    """

    def __init__(self, loop: AttitudeLoop) -> None:
        self.loop = loop
        self._integral = [0.0, 0.0, 0.0]
        self._last: Vec3 = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        """Forget the integral (with the modelled integrator)."""
        self._integral = [0.0, 0.0, 0.0]
        self._last = (0.0, 0.0, 0.0)

    def step(self, offsets_rad: Vec3, dt_s: float) -> Vec3:
        """Torque for the offsets applied now; the integral takes the last ones over ``dt_s``."""
        loop = self.loop
        out = []
        for i in range(3):
            lim = loop.integral_limit_nm[i]
            g = loop.torque_per_rad(i)
            held = self._integral[i] + loop.integral_gain_per_s[i] * g * self._last[i] * dt_s
            self._integral[i] = min(max(held, -lim), lim)
            out.append(g * offsets_rad[i] + self._integral[i])
        self._last = offsets_rad
        return (out[0], out[1], out[2])
