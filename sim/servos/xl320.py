"""Shaft dynamics of one ROBOTIS XL-320 in joint mode: the physics a register write ends in.

This class knows only the servo's output shaft (the horn). Gear stages outside the servo
(the arm's 8/3 belt stage on joint 2) belong to the arm and are applied by the simulator.

Two ways to couple it to a physics engine
-----------------------------------------
1. The servo integrates its shaft (``step``): pass the load torque the physics computes at the
   horn (gravity, link reaction; N·m, positive = counter-clockwise = growing ticks) and,
   optionally, the load's inertia reflected to the horn so the stiff part of the coupling is
   implicit. Read ``angle_rad`` / ``rate_rad_s`` back and impose them on the physics.
2. The physics integrates the joint (``step_driven``): pass the measured horn angle and rate;
   the servo advances its controller and returns the torque its motor applies to the horn.

Model (SI units; every number is a field of :class:`XL320Params`)
-----------------------------------------------------------------
- Motor: linear torque-speed curve. At duty ``u`` (-1..1) the motor torque on the horn is
  ``tau = tau_stall * u - b * omega`` with ``b = tau_stall / omega_no_load``: at full duty the
  servo stalls at 0.39 N·m and runs free at 114 rpm (7.4 V; both scale with the supply
  voltage). So the speed it reaches falls linearly with the load:
  ``omega = omega_no_load * (u - tau_load / tau_stall)``. With torque off the H-bridge is open:
  no drive and no back-EMF braking, only gear friction.
- Controller (the servo firmware): an internal set-point moves toward Goal Position at most at
  the Moving Speed (0.111 rpm per unit; 0 = no limit), clamped to the no-load speed. Duty is
  ``u = ff + Kp*e + Ki*integral(e) - Kd*omega`` with ``e`` = set-point - present position in
  ticks, ``ff`` the no-load duty for the set-point's speed, and the gains from the P/I/D
  registers. The e-manual gives Kp = P/8 but not the output scale; we scale it so that the
  default P = 32 gives full output at ``full_output_error_rad`` (10 degrees) of error.
  Punch (minimum output) is added outside the deadband; inside it the drive is zero.
  The duty is limited by Torque Limit / 1023.
- Gear train: Coulomb friction with stiction; optional backlash and series compliance,
  quasi-static: ``horn = gear + (backlash/2)*tanh(tau_ext/tau_b) + tau_ext/k``.
- Present Load: the motor torque as a fraction of stall (1023 = 100 %), bit 10 set when the
  torque is clockwise, rounded to the register's unit (0.1 % of stall); optionally with
  Gaussian noise of ``load_noise_units`` (the register is the servo's estimate from its motor
  current, not a torque sensor; :meth:`XL320Dynamics.set_load_noise`). It is what the motor
  applies in the simulated physics, never a model's guess. Present Speed: 0.111 rpm units,
  bit 10 set when turning clockwise.
- Overload: the duty sits at its limit and the motor torque at >= 90 % of what that limit
  allows (stalled or back-driven) for ``overload_time_s``.
  Overheating: a first-order thermal model heated by ``(tau / tau_stall)^2``.
  The servo layer turns both into Hardware Error Status bits and applies Shutdown.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

# Position: 0..1023 ticks span 0..300 degrees of horn travel (joint mode).
TICK_RAD = math.radians(300.0) / 1023.0
CENTER_TICK = 512
# Speed register unit: about 0.111 rpm.
SPEED_UNIT_RAD_S = 0.111 * 2.0 * math.pi / 60.0
NOMINAL_VOLTAGE_V = 7.4
STALL_TORQUE_NM = 0.39
NO_LOAD_SPEED_RAD_S = 114.0 * 2.0 * math.pi / 60.0

# Internal integration step: well below the horn's mechanical time constants.
_MAX_SUBSTEP_S = 0.25e-3


def tick_to_rad(tick: float) -> float:
    """Horn angle in radians (0 at tick 0, counter-clockwise positive) for a position tick."""
    return tick * TICK_RAD


def rad_to_tick(angle_rad: float) -> float:
    """Position tick (not rounded, not clamped) for a horn angle in radians."""
    return angle_rad / TICK_RAD


@dataclass(frozen=True)
class XL320Params:
    """Physical and firmware-model parameters of one XL-320 (defaults: 7.4 V datasheet)."""

    supply_voltage_v: float = NOMINAL_VOLTAGE_V
    stall_torque_nm: float = STALL_TORQUE_NM  # at 7.4 V
    no_load_speed_rad_s: float = NO_LOAD_SPEED_RAD_S  # at 7.4 V
    # Motor rotor inertia reflected through 238:1, from a 10 ms mechanical time constant
    # (J = b * tau_m); the e-manual does not give it.
    rotor_inertia_kgm2: float = STALL_TORQUE_NM / NO_LOAD_SPEED_RAD_S * 0.010
    coulomb_friction_nm: float = 0.008
    # Controller model (see the module docstring).
    full_output_error_rad: float = math.radians(10.0)
    deadband_ticks: float = 1.0
    # Gear-train options; 0 = ideal rigid gears.
    backlash_rad: float = 0.0
    compliance_stiffness_nm_per_rad: float = 0.0
    backlash_torque_scale_nm: float = 0.005
    # Protection models.
    overload_time_s: float = 1.5
    overload_torque_fraction: float = 0.9
    ambient_temperature_c: float = 25.0
    stall_temperature_rise_k: float = 100.0
    thermal_time_constant_s: float = 120.0

    @property
    def stall_torque_at_supply_nm(self) -> float:
        """Stall torque at the configured supply voltage."""
        return self.stall_torque_nm * self.supply_voltage_v / NOMINAL_VOLTAGE_V

    @property
    def no_load_speed_at_supply_rad_s(self) -> float:
        """No-load speed at the configured supply voltage."""
        return self.no_load_speed_rad_s * self.supply_voltage_v / NOMINAL_VOLTAGE_V

    @property
    def back_emf_damping_nm_s(self) -> float:
        """Slope of the torque-speed line (independent of the voltage)."""
        return self.stall_torque_nm / self.no_load_speed_rad_s


@dataclass
class XL320Command:
    """What the control table tells the motor controller (raw register values)."""

    torque_enabled: bool = False
    goal_tick: int = CENTER_TICK
    moving_speed: int = 0  # 0 = no speed limit
    torque_limit: int = 1023
    p_gain: int = 32
    i_gain: int = 0
    d_gain: int = 0
    punch: int = 32


class XL320Dynamics:
    """Horn angle, rate, motor torque and protection state of one XL-320.

    Parameters
    ----------
    params
        Physical and model parameters.
    angle_rad
        Initial horn angle (0 at tick 0; the default is mid-travel, tick 512).
    """

    def __init__(self, params: XL320Params | None = None, angle_rad: float | None = None) -> None:
        self._revision = 0  # counts state changes (see present_values)
        self.params = params if params is not None else XL320Params()
        self.command = XL320Command()
        start = tick_to_rad(CENTER_TICK) if angle_rad is None else angle_rad
        self._gear_rad = start
        self._rate_rad_s = 0.0
        self._horn_offset_rad = 0.0
        self._setpoint_tick = rad_to_tick(start)
        self._setpoint_rate_tick_s = 0.0
        self._integral_tick_s = 0.0
        self._duty = 0.0
        self._motor_torque_nm = 0.0
        self._saturated_stall_s = 0.0
        self._temperature_c = self.params.ambient_temperature_c
        self._overload = False
        self._last_goal_tick = self.command.goal_tick
        self._was_enabled = False
        self._load_noise_units = 0.0
        self._load_rng: random.Random | None = None

    @property
    def params(self) -> XL320Params:
        """Physical and model parameters (setting them recomputes the derived constants)."""
        return self._params

    @params.setter
    def params(self, value: XL320Params) -> None:
        self._params = value
        self._present_key: tuple[int, bool, int] | None = None  # the values depend on params
        self._present: tuple[int, int, int, int, int, int] = (0, 0, 0, 0, 0, 0)
        # Derived once (the controller and the protection run every physics step); the
        # same expressions as the parameters' properties, so the same numbers.
        self._stall_nm = value.stall_torque_at_supply_nm
        self._no_load_rad_s = value.no_load_speed_at_supply_rad_s
        self._damping_nm_s = value.back_emf_damping_nm_s
        self._output_scale = 1023.0 / (4.0 * rad_to_tick(value.full_output_error_rad))
        self._voltage_register = min(255, round(value.supply_voltage_v * 10.0))

    # ------------------------------------------------------------------ state read-out
    @property
    def angle_rad(self) -> float:
        """Horn angle in radians, 0 at tick 0, counter-clockwise positive."""
        return self._gear_rad + self._horn_offset_rad

    @property
    def rate_rad_s(self) -> float:
        """Horn angular rate, counter-clockwise positive."""
        return self._rate_rad_s

    @property
    def motor_torque_nm(self) -> float:
        """Torque the motor applied to the horn over the last step (CCW positive)."""
        return self._motor_torque_nm

    @property
    def duty(self) -> float:
        """Motor duty of the last step, -1..1."""
        return self._duty

    @property
    def temperature_c(self) -> float:
        """Internal temperature."""
        return self._temperature_c

    @property
    def overload(self) -> bool:
        """Latched overload detection (cleared by :meth:`clear_faults`)."""
        return self._overload

    @property
    def present_tick(self) -> int:
        """Present Position register value (0..1023)."""
        return min(1023, max(0, round(rad_to_tick(self.angle_rad))))

    @property
    def present_speed_raw(self) -> int:
        """Present Speed register value: magnitude in 0.111 rpm, bit 10 = clockwise."""
        magnitude = min(1023, round(abs(self._rate_rad_s) / SPEED_UNIT_RAD_S))
        return magnitude | (1024 if self._rate_rad_s < 0.0 and magnitude else 0)

    def set_load_noise(self, sigma_units: float, seed: int) -> None:
        """Add Gaussian noise of ``sigma_units`` Present Load units to every refresh (0: none).

        The draws are seeded (``seed``), one per refresh of the present values, so a flight
        is repeatable.
        """
        if not (math.isfinite(sigma_units) and sigma_units >= 0.0):
            raise ValueError(f"load noise must be >= 0 units, got {sigma_units!r}")
        self._load_noise_units = sigma_units
        self._load_rng = random.Random(seed) if sigma_units > 0.0 else None
        self._present_key = None

    def _load_register(self, torque_nm: float) -> int:
        """Present Load for a motor torque: rounded units (with the noise), bit 10 = clockwise."""
        units = torque_nm / self._stall_nm * 1023.0
        if self._load_rng is not None:
            units += self._load_rng.gauss(0.0, self._load_noise_units)
        magnitude = min(1023, round(abs(units)))
        return magnitude | (1024 if units < 0.0 and magnitude else 0)

    @property
    def present_load_raw(self) -> int:
        """Present Load register value: magnitude in ~0.1 % of stall, bit 10 = clockwise."""
        return self.present_values()[2]

    @property
    def moving(self) -> bool:
        """Moving register: the set-point profile is still running or the horn still turns."""
        profile_running = abs(self._setpoint_tick - self.command.goal_tick) > 0.5
        turning = abs(self._rate_rad_s) > 2.0 * SPEED_UNIT_RAD_S
        return self.command.torque_enabled and (profile_running or turning)

    def present_values(self) -> tuple[int, int, int, int, int, int]:
        """Return the present-value registers at once (as the properties give them).

        (Present Position, Present Speed, Present Load, Present Voltage, Present
        Temperature, Moving): a servo refreshes them for every packet it answers.
        """
        cmd = self.command
        # The state changes only in the steps and set_shaft_state (which count revisions)
        # and in the command; servos refresh for every packet, often between two steps.
        key = (self._revision, cmd.torque_enabled, cmd.goal_tick)
        if key == self._present_key:
            return self._present
        rate = self._rate_rad_s
        torque = self._motor_torque_nm
        tick = min(1023, max(0, round((self._gear_rad + self._horn_offset_rad) / TICK_RAD)))
        speed = min(1023, round(abs(rate) / SPEED_UNIT_RAD_S))
        if rate < 0.0 and speed:
            speed |= 1024
        load = self._load_register(torque)
        moving = cmd.torque_enabled and (
            abs(self._setpoint_tick - cmd.goal_tick) > 0.5 or abs(rate) > 2.0 * SPEED_UNIT_RAD_S
        )
        temperature = max(0, min(255, round(self._temperature_c)))
        self._present_key = key
        self._present = (tick, speed, load, self._voltage_register, temperature, int(moving))
        return self._present

    # ------------------------------------------------------------------ control
    def clear_faults(self) -> None:
        """Reset the overload latch (a reboot of the servo)."""
        self._overload = False
        self._saturated_stall_s = 0.0

    def set_shaft_state(self, angle_rad: float, rate_rad_s: float) -> None:
        """Move the horn to a state imposed from outside (initial pose, physics reset)."""
        self._revision += 1
        self._gear_rad = angle_rad - self._horn_offset_rad
        self._rate_rad_s = rate_rad_s
        if not self.command.torque_enabled:
            self._setpoint_tick = rad_to_tick(angle_rad)

    def _controller_duty(self, dt_s: float, angle_rad: float, rate_rad_s: float) -> float:
        """Advance the firmware controller by dt and return the duty -1..1."""
        # Runs every physics step: ticks are angle / TICK_RAD and angle = tick * TICK_RAD
        # written out (the same operations as rad_to_tick / tick_to_rad).
        cmd = self.command
        if not cmd.torque_enabled:
            self._was_enabled = False
            self._setpoint_tick = angle_rad / TICK_RAD
            self._setpoint_rate_tick_s = 0.0
            self._integral_tick_s = 0.0
            return 0.0
        if not self._was_enabled:
            # Torque on: the profile starts where the horn is, not where it was left.
            self._was_enabled = True
            self._setpoint_tick = angle_rad / TICK_RAD
        # Set-point profile toward the goal at most at the Moving Speed.
        speed = cmd.moving_speed & 0x3FF
        if speed == 0:
            self._setpoint_tick = float(cmd.goal_tick)
            self._setpoint_rate_tick_s = 0.0
        else:
            max_rate_rad_s = min(self._no_load_rad_s, speed * SPEED_UNIT_RAD_S)
            remaining = cmd.goal_tick - self._setpoint_tick
            rate_tick_s = max_rate_rad_s / TICK_RAD
            step_tick = rate_tick_s * dt_s
            if abs(remaining) <= step_tick:
                self._setpoint_tick = float(cmd.goal_tick)
                self._setpoint_rate_tick_s = 0.0
            else:
                self._setpoint_tick += math.copysign(step_tick, remaining)
                self._setpoint_rate_tick_s = math.copysign(rate_tick_s, remaining)

        error_tick = self._setpoint_tick - angle_rad / TICK_RAD
        p = self._params
        # Output scale: P = 32 (Kp = 4) gives 1023 at full_output_error_rad.
        scale = self._output_scale
        if abs(error_tick) <= p.deadband_ticks:
            feedback = 0.0
        else:
            ki = cmd.i_gain * 1000.0 / 2048.0 * scale
            self._integral_tick_s += error_tick * dt_s
            if ki > 0.0:
                limit = 1023.0 / ki
                self._integral_tick_s = max(-limit, min(limit, self._integral_tick_s))
            feedback = cmd.p_gain / 8.0 * scale * error_tick + ki * self._integral_tick_s
            feedback += math.copysign(float(cmd.punch), error_tick)
        feedback -= cmd.d_gain * 4.0 / 1000.0 * scale * (rate_rad_s / TICK_RAD)
        # The no-load duty for the profile's speed, so an unloaded servo tracks without lag.
        feedforward = 1023.0 * (self._setpoint_rate_tick_s * TICK_RAD) / self._no_load_rad_s
        limit_units = float(min(cmd.torque_limit, 1023))
        out = max(-limit_units, min(limit_units, feedforward + feedback))
        return out / 1023.0

    def _update_protection(self, dt_s: float, torque_nm: float) -> None:
        p = self._params
        limit = min(self.command.torque_limit, 1023) / 1023.0
        stall = self._stall_nm
        # Output at its limit and the load taking (nearly) all of it: stalled or back-driven.
        saturated = limit > 0.0 and abs(self._duty) >= 0.98 * limit
        if (
            saturated
            and self.command.torque_enabled
            and abs(torque_nm) >= p.overload_torque_fraction * limit * stall
        ):
            self._saturated_stall_s += dt_s
            if self._saturated_stall_s >= p.overload_time_s:
                self._overload = True
        else:
            self._saturated_stall_s = 0.0
        ratio = torque_nm / stall
        target_c = p.ambient_temperature_c + p.stall_temperature_rise_k * ratio * ratio
        alpha = min(1.0, dt_s / p.thermal_time_constant_s)
        self._temperature_c += (target_c - self._temperature_c) * alpha

    def step(
        self, dt_s: float, external_torque_nm: float = 0.0, load_inertia_kgm2: float = 0.0
    ) -> None:
        """Advance the servo by ``dt_s`` with the servo integrating its own horn.

        Parameters
        ----------
        dt_s
            Time step in seconds (sub-stepped internally at 0.25 ms).
        external_torque_nm
            Torque the load applies to the horn, CCW positive (held over the step).
        load_inertia_kgm2
            Inertia of the load reflected to the horn, added to the rotor's.
        """
        if dt_s <= 0.0:
            return
        self._revision += 1
        p = self.params
        n = max(1, math.ceil(dt_s / _MAX_SUBSTEP_S))
        h = dt_s / n
        inertia = p.rotor_inertia_kgm2 + max(0.0, load_inertia_kgm2)
        stall = p.stall_torque_at_supply_nm
        torque_sum = 0.0
        for _ in range(n):
            self._duty = self._controller_duty(h, self.angle_rad, self._rate_rad_s)
            enabled = self.command.torque_enabled
            damping = p.back_emf_damping_nm_s if enabled else 0.0
            drive = stall * self._duty
            net_no_friction = drive + external_torque_nm
            omega = self._rate_rad_s
            if omega == 0.0 and abs(net_no_friction) <= p.coulomb_friction_nm:
                omega_new = 0.0  # stiction holds
            else:
                direction = omega if omega != 0.0 else net_no_friction
                friction = -math.copysign(p.coulomb_friction_nm, direction)
                omega_new = (omega + h / inertia * (net_no_friction + friction)) / (
                    1.0 + h * damping / inertia
                )
                if omega != 0.0 and (omega_new > 0.0) != (omega > 0.0):
                    omega_new = 0.0  # friction stops the horn, it does not reverse it
            self._rate_rad_s = omega_new
            self._gear_rad += h * omega_new
            motor_torque = drive - damping * omega_new
            torque_sum += motor_torque
            self._update_protection(h, motor_torque)
        self._motor_torque_nm = torque_sum / n
        self._horn_offset_rad = self._gear_offset(external_torque_nm)

    def step_driven(self, dt_s: float, angle_rad: float, rate_rad_s: float) -> float:
        """Advance the controller with the horn state the physics owns; return its torque.

        Parameters
        ----------
        dt_s
            Time step in seconds.
        angle_rad, rate_rad_s
            Horn angle (0 at tick 0) and rate measured in the physics.

        Returns
        -------
        float
            Motor torque on the horn (N·m, CCW positive) to apply over the next step;
            gear friction is included, backlash/compliance are left to the physics.
        """
        self._revision += 1
        self._gear_rad = angle_rad
        self._horn_offset_rad = 0.0
        self._rate_rad_s = rate_rad_s
        if dt_s <= 0.0:
            return self._motor_torque_nm
        self._duty = duty = self._controller_duty(dt_s, angle_rad, rate_rad_s)
        damping = self._damping_nm_s if self.command.torque_enabled else 0.0
        motor = self._stall_nm * duty - damping * rate_rad_s
        self._motor_torque_nm = motor
        self._update_protection(dt_s, motor)
        if rate_rad_s != 0.0:
            # Coulomb friction, but never more than stops the horn within this step: a full
            # +-F_c applied explicitly near zero speed overshoots it and chatters at the
            # physics rate (+-8 mN m every step), shaking the UAV in yaw as no gear train
            # does. The rotor's inertia is the least the joint has (the physics includes it),
            # so this bound never reverses the horn; under a steady load below F_c the horn
            # creeps at load * dt / J_rotor until the position loop takes the load.
            stop_nm = self._params.rotor_inertia_kgm2 * abs(rate_rad_s) / dt_s
            motor -= math.copysign(min(self._params.coulomb_friction_nm, stop_nm), rate_rad_s)
        return motor

    def _gear_offset(self, external_torque_nm: float) -> float:
        p = self.params
        offset = 0.0
        if p.backlash_rad > 0.0:
            offset += (
                0.5 * p.backlash_rad * math.tanh(external_torque_nm / p.backlash_torque_scale_nm)
            )
        if p.compliance_stiffness_nm_per_rad > 0.0:
            offset += external_torque_nm / p.compliance_stiffness_nm_per_rad
        return offset
