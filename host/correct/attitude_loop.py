"""Torque feed-forward through the attitude loop: angle offsets the loop turns into torque.

The flight controller's attitude loop (its configured structure and gains, not something
measured) is, per body axis i:

    rate command  w_c = e_i / tau_i            (angle error e, time constant tau)
    torque        u   = J_i bw (w_c - w) + I   (nominal inertia J, rate-loop bandwidth bw)
    integrator    I'  = k_i bw J_i (w_c - w)   (integral gain k_i, clamped to +-I_max)

An attitude-setpoint offset d with the UAV held still (w = 0, attitude unchanged) gives the
proportional torque P = (J bw / tau) d at once, and the integrator then grows with I' = k_i P.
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
    """The attitude loop's configured structure and gains (per body axis x, y, z)."""

    tau_s: Vec3  # angle error -> rate command time constants (roll, pitch, yaw)
    bandwidth_rad_s: float  # rate loop: torque = J bw (rate error) + I
    integral_gain_per_s: float  # I' = k_i bw J (rate error)
    integral_limit_nm: float  # the integrator's clamp
    inertia_kgm2: Vec3  # the nominal inertia the loop's torques are scaled with

    def __post_init__(self) -> None:
        values = (*self.tau_s, self.bandwidth_rad_s, *self.inertia_kgm2, self.integral_limit_nm)
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ValueError("attitude loop: time constants, bandwidth, inertia and limit > 0")
        if not (math.isfinite(self.integral_gain_per_s) and self.integral_gain_per_s >= 0.0):
            raise ValueError("attitude loop: the integral gain must be >= 0")

    def torque_per_rad(self, axis: int) -> float:
        """Proportional torque per radian of attitude offset on ``axis`` (N m / rad)."""
        return self.inertia_kgm2[axis] * self.bandwidth_rad_s / self.tau_s[axis]


def attitude_loop_from_config(config: CorrectionConfig) -> AttitudeLoop | None:
    """Return the configured attitude loop, or None while the nominal inertia is not given."""
    inertia = (config.uav_jxx_kgm2, config.uav_jyy_kgm2, config.uav_jzz_kgm2)
    if not all(math.isfinite(j) for j in inertia):
        return None
    return AttitudeLoop(
        tau_s=(config.attitude_tau_s, config.attitude_tau_s, config.yaw_tau_s),
        bandwidth_rad_s=config.rate_bandwidth_rad_s,
        integral_gain_per_s=config.rate_integral_gain,
        integral_limit_nm=config.rate_integral_limit_nm,
        inertia_kgm2=inertia,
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
            k = loop.integral_gain_per_s * dt
            lim = loop.integral_limit_nm
            for i in range(3):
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
        lim = loop.integral_limit_nm
        out = []
        for i in range(3):
            g = loop.torque_per_rad(i)
            held = self._integral[i] + loop.integral_gain_per_s * g * self._last[i] * dt_s
            self._integral[i] = min(max(held, -lim), lim)
            out.append(g * offsets_rad[i] + self._integral[i])
        self._last = offsets_rad
        return (out[0], out[1], out[2])
