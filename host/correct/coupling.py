"""The arm's yaw reaction to the UAV's own roll and pitch accelerations (products of inertia).

The firmware's wrench is for a UAV that does not rotate. When the UAV rolls with angular
acceleration ``alpha``, the servos turn the arm with it and the arm pushes back. With the link
tilted out, the whole vehicle's inertia tensor about its centre of mass has products of
inertia with z (0.5 kg at 0.15 m out and 0.2 m down: ``|J_xz|`` about 0.016 kg m^2), so every
roll or pitch acceleration also twists the UAV in yaw: ``-(J_zx alpha_x + J_zy alpha_y)``.
The attitude loop's own roll/pitch motion, the position controller's tilt commands and the
correction's tilt make such accelerations all the time; at rest with the link tilted they are
most of the yaw error left.

The daemon cannot measure ``alpha`` (the gyro it could differentiate is noisy, and late), but
it sees the position controller's roll and pitch command, which carries the position noise:
:class:`AttitudeResponse` runs the configured attitude loop (angle P, rate PI, the rotors'
first-order lag) on it and predicts the acceleration a little ahead, when the yaw correction
takes effect. Superposition: only the response to that command is modelled; the arm's torque
and the correction's torque offsets cancel each other by design. Feeding in the correction's
tilt as well made things worse in the whole stack (the yaw sweep, two seeds: 13.6 and 12.8
against 12.3 and 10.8 mdeg RMS yaw; no change on the variants), so it is left out. What no
daemon can know is the loop's reaction to its own gyro noise, or to the arm's uncancelled
torque transients.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavarm.host.correct.attitude_loop import AttitudeLoop
from uavarm.host.ident.arrays import FloatArray

# The model's integration step: well below the rotors' lag and the loop's time constants.
STEP_S = 0.001
# Longest gap the model integrates across (a telemetry gap restarts it from rest instead).
MAX_GAP_S = 0.2


@dataclass
class _Axis:
    """One body axis (roll or pitch): the loop's states, rotor torque and the body's motion."""

    angle_rad: float = 0.0
    rate_rad_s: float = 0.0
    integral_nm: float = 0.0
    torque_nm: float = 0.0
    accel_rad_s2: float = 0.0
    target_rad: float = 0.0  # the shaped attitude target (input shaping)
    error_rad_s: float = 0.0  # the filtered rate error
    output_nm: float = 0.0  # the low-passed controller output
    started: bool = False


def yaw_torque_of_base_acceleration(inertia_c_kgm2: FloatArray, alpha_xy: FloatArray) -> float:
    """Return the yaw torque the UAV's roll/pitch acceleration asks of the yaw loop (N m).

    ``inertia_c_kgm2`` is the whole vehicle's inertia tensor (UAV + arm, 3x3, about the
    combined centre of mass r_c, B axes; tensor elements, the off-diagonal ones ``-sum m x z``
    etc.); ``alpha_xy`` the angular acceleration about x_B and y_B. The vehicle turns about
    r_c, so its yaw row ``J_zx alpha_x + J_zy alpha_y + J_zz alpha_z = tau_z`` needs
    ``tau_z = J_zx alpha_x + J_zy alpha_y`` to keep yaw still; the arm's disturbance is the
    negative of that. The whole tensor, not the arm's: about r_c the UAV's own mass, off the
    axis by -r_c, adds ``-m_uav r_cx r_cz`` (a fifth of the arm's part with 0.5 kg at 140 deg).
    """
    j = np.asarray(inertia_c_kgm2, dtype=np.float64)
    return float(-(j[2, 0] * alpha_xy[0] + j[2, 1] * alpha_xy[1]))


class AttitudeResponse:
    """The flight controller's roll and pitch response to its attitude command (a model).

    Parameters
    ----------
    loop
        The attitude loop's structure and gains (what the flight controller is configured with).
    motor_time_constant_s
        The rotors' first-order thrust lag (0: none modelled).
    """

    def __init__(self, loop: AttitudeLoop, motor_time_constant_s: float) -> None:
        if not (math.isfinite(motor_time_constant_s) and motor_time_constant_s >= 0.0):
            raise ValueError("attitude response: the motor time constant must be >= 0")
        self.loop = loop
        self.motor_time_constant_s = motor_time_constant_s
        self._axes: tuple[_Axis, _Axis] | None = None
        self._command: tuple[float, float] = (0.0, 0.0)
        self._t_us: int | None = None
        self._carry_s = 0.0

    def reset(self) -> None:
        """Forget the state (the next command starts it at rest, at that attitude)."""
        self._axes = None
        self._t_us = None

    def _step(self, axes: tuple[_Axis, _Axis], inertia_xy: tuple[float, float]) -> None:
        self._run(axes, inertia_xy, 1)

    def _run(
        self, axes: tuple[_Axis, _Axis], inertia_xy: tuple[float, float], steps: int
    ) -> None:
        """Integrate ``steps`` model steps of ``STEP_S``.

        The axes do not interact, so each runs all its steps with its gains and states in
        locals (the arithmetic, and so every result, is that of one step at a time).
        """
        loop = self.loop
        tm = self.motor_time_constant_s
        ts = loop.shaping_tau_s
        k_motor = min(STEP_S / tm, 1.0) if tm != 0.0 else 0.0
        for i, a in enumerate(axes):
            command = self._command[i]
            tau = loop.tau_s[i]
            te = loop.error_tau_s[i]
            k_error = min(STEP_S / te, 1.0) if te > 0.0 else 0.0
            p = loop.rate_p_nm_per_rad_s[i]
            d = loop.rate_d_nm_per_rad_s2[i]
            d_on_error = loop.d_on_error
            ki = loop.integral_gain_per_s[i]
            to = loop.output_tau_s[i]
            k_output = min(STEP_S / to, 1.0) if to > 0.0 else 0.0
            inertia = inertia_xy[i]
            angle, rate, integral = a.angle_rad, a.rate_rad_s, a.integral_nm
            torque, accel, target = a.torque_nm, a.accel_rad_s2, a.target_rad
            error, output, started = a.error_rad_s, a.output_nm, a.started
            for _ in range(steps):
                if ts > 0.0:
                    # Input shaping: the target follows the command, its rate is fed forward.
                    target_rate = (command - target) / ts
                    target += target_rate * STEP_S
                    rate_command = (target - angle) / tau + target_rate
                else:
                    rate_command = (command - angle) / tau
                raw_error = rate_command - rate
                last_error = error
                if te > 0.0 and started:
                    error += (raw_error - error) * k_error
                else:
                    error = raw_error
                commanded = p * error + integral
                if d > 0.0 and started:
                    if d_on_error:
                        commanded += d * (error - last_error) / STEP_S
                    else:
                        commanded -= d * accel
                started = True
                integral += ki * p * (error * STEP_S)
                if to > 0.0:
                    output += (commanded - output) * k_output
                    commanded = output
                torque = commanded if tm == 0.0 else torque + (commanded - torque) * k_motor
                accel = torque / inertia
                rate += accel * STEP_S
                angle += rate * STEP_S
            a.angle_rad, a.rate_rad_s, a.integral_nm = angle, rate, integral
            a.torque_nm, a.accel_rad_s2, a.target_rad = torque, accel, target
            a.error_rad_s, a.output_nm, a.started = error, output, started

    def advance(
        self, t_us: int, command_rad: tuple[float, float], inertia_xy_kgm2: tuple[float, float]
    ) -> None:
        """Integrate up to ``t_us`` with the previous command held, then take the new one.

        ``command_rad`` is the (roll, pitch) attitude the flight controller now follows and
        ``inertia_xy_kgm2`` the whole vehicle's inertia about x_B and y_B (UAV + arm).
        """
        if not all(math.isfinite(v) for v in (*command_rad, *inertia_xy_kgm2)) or min(
            inertia_xy_kgm2
        ) <= 0.0:
            raise ValueError("attitude response: need a finite command and a positive inertia")
        gap_s = math.inf if self._t_us is None else (t_us - self._t_us) * 1e-6
        if self._axes is None or not 0.0 <= gap_s <= MAX_GAP_S:
            # At rest at the commanded attitude: the response to the command so far is done.
            self._axes = (
                _Axis(command_rad[0], target_rad=command_rad[0]),
                _Axis(command_rad[1], target_rad=command_rad[1]),
            )
            self._carry_s = 0.0
        else:
            steps_f = (gap_s + self._carry_s) / STEP_S
            steps = int(steps_f)
            self._carry_s = (steps_f - steps) * STEP_S
            self._run(self._axes, inertia_xy_kgm2, steps)
        self._t_us = t_us
        self._command = (float(command_rad[0]), float(command_rad[1]))

    def acceleration_ahead(
        self, lead_s: float, inertia_xy_kgm2: tuple[float, float]
    ) -> FloatArray:
        """Return the predicted (x, y) angular acceleration ``lead_s`` ahead (rad/s^2).

        The current command is held over the lead; zeros before the first :meth:`advance`.
        """
        if self._axes is None:
            return np.zeros(2)
        axes = (
            _Axis(**vars(self._axes[0])),
            _Axis(**vars(self._axes[1])),
        )
        self._run(axes, inertia_xy_kgm2, max(round(lead_s / STEP_S), 0))
        return np.array([axes[0].accel_rad_s2, axes[1].accel_rad_s2])


def modelled_response_time_s(
    loop: AttitudeLoop, motor_time_constant_s: float, axis: int = 0, horizon_s: float = 2.0
) -> float:
    """Return when the modelled loop reaches 63 % of a small attitude step (s, bare UAV).

    The configured loop (:class:`AttitudeResponse`) on the nominal inertia, the rotors' lag
    included: how long after an attitude-setpoint change the UAV has mostly followed it, the
    lead the tilt feed-forward needs. NaN when it does not get there within ``horizon_s``.
    """
    if axis not in (0, 1):
        raise ValueError("the response model has the roll (0) and pitch (1) axes")
    response = AttitudeResponse(loop, motor_time_constant_s)
    j = (loop.inertia_kgm2[0], loop.inertia_kgm2[1])
    step = 0.01
    response.advance(0, (0.0, 0.0), j)
    command = (step, 0.0) if axis == 0 else (0.0, step)
    axes = response._axes
    assert axes is not None
    response._command = command
    t = 0.0
    while t < horizon_s:
        response._step(axes, j)
        t += STEP_S
        if axes[axis].angle_rad >= (1.0 - math.exp(-1.0)) * step:
            return t
    return math.nan
