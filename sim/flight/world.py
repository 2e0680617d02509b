"""The simulated world: physics, servos, sensors and the MRS-style control pipeline, in lockstep.

API (what the whole-stack runner drives)
----------------------------------------
``World(scenario, seed)``
    Builds the physics (pymunk x-z plane + numeric out-of-plane part, see ``physics.py``),
    two virtual XL-320s on a :class:`~uavarm.sim.servos.bus.ServoBus`, the sensors, the
    onboard attitude estimator and the pipeline (tracker -> the ``[controller] profile``'s
    position stage -> adder -> its attitude and rate loops, ``sim/control``). The
    scenario's payload events and UAV goals are scheduled; joint moves are NOT (they are the
    firmware's job; physics-only runs add :class:`~uavarm.sim.flight.goal_driver.GoalDriver`).
``advance_to(t_s)``
    Runs whole physics steps until ``t_s`` (the last step ends at or before ``t_s``).
    ``step()`` runs one. ``t_s`` / ``t_us`` is the simulated time, ``dt_s`` the step.
``bus`` / ``servos``
    The virtual servo bus (firmware bytes: ``bus.write(data, t_us)``,
    ``bus.read_until(t_us)``; advance the world first) and the servo objects (joint 1, 2).
``set_correction(roll, pitch, yaw[, thrust_n])``
    Euler-angle additions (rad) and a collective-thrust addition (N) for the adder, used from
    the next control cycle on.
``set_mass_parameter(kg)`` / ``mass_parameter_kg``
    The mass the position controller uses (thesis 8.4).
``set_position_offset((dx, dy, dz))``
    Mirrored-trajectory offset into the tracker (thesis 8.2).
``set_position_goal(pos, yaw)``, ``set_payload(kg, radius_m)``
    Goal for the tracker; attach (picked up at rest) or release (0) a payload now.
``latest_estimate`` / ``pop_estimates()``
    The 100 Hz state estimate (noisy, delayed): the only UAV state the compensation path may
    use. ``latest_command`` / ``latest_corrected`` are the adder's input and output.
``true_state()``, ``true_wrench()``, ``end_effector_w_m()``, ``reference()``
    Ground truth (UAV pose, joint angles, the arm's true wrench on the UAV, end-effector in
    W) and the nominal reference (without the mirrored offset): for evaluation and the
    labelled 'oracle' mode only.
    ``latest_reference`` is the tracker's output (with the offset) the controller follows.
``on_control(fn)`` / ``on_step(divider, fn)``
    Hooks: ``fn(world)`` at each control cycle before the pipeline runs (the oracle, a
    recorder), or every ``divider`` physics steps after the step.

Control cycles (100 Hz) run at the start of the physics step due at their time: payload and
goal events, then the estimate sample, the hooks, tracker, the profile's position stage and
the adder. The profile's angle loop runs at its attitude rate, after the onboard estimator
(``sim/control/estimator.py``) has taken the gyro samples since its last run, the accelerometer and
the heading aid; it flies on the estimate the sensors' delay ago. The rate loop runs at its own
rate on the bias-corrected gyro and returns what the rotors give (the profile's allocation).
The ``stiff`` profile flies on the true attitude as it always did. A non-finite state or a tilt
past 80 degrees raises :class:`SimulationDiverged`.
"""

from __future__ import annotations

import collections
import copy
import math
from collections.abc import Callable

import numpy as np

from uavarm.sim.control.adder import Adder
from uavarm.sim.control.base import FlightController
from uavarm.sim.control.estimator import AttitudeEstimator
from uavarm.sim.control.filters import LowPass
from uavarm.sim.control.profiles import make_flight_controller
from uavarm.sim.control.tracker import Tracker
from uavarm.sim.control.types import AttitudeCommand, Reference
from uavarm.sim.flight.sensors import Sensors, StateEstimate
from uavarm.sim.physics.rotation import Vec3, mul_mtv, rot_zyx
from uavarm.sim.physics.step import Physics, TrueState, TrueWrench
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.maneuvers import PayloadEvent, UavGoal
from uavarm.sim.scenario.params import G_MPS2, rotor_torque_limits
from uavarm.sim.servos.bus import ServoBus
from uavarm.sim.servos.servo import VirtualXL320

Hook = Callable[["World"], None]

# Cutoff of the velocity-derivative the estimator's accelerometer compensation uses (the same
# 5 Hz as PX4's MPC_VELD_LP).
ACC_COMP_CUTOFF_HZ = 5.0
# Reference rate of SensorParams.gyro_noise_rad_s (per sample at this rate).
GYRO_NOISE_REF_HZ = 250.0



class SimulationDiverged(RuntimeError):
    """The physics produced a non-finite or absurd state (reported, never silently kept)."""


class World:
    """One simulated flight (see the module docstring for the API)."""

    def __init__(self, scenario: Scenario, seed: int = 0) -> None:
        self.scenario = scenario
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        sim = scenario.sim
        self.dt_s = 1.0 / sim.physics_rate_hz
        arm = scenario.arm
        self.servos = (
            VirtualXL320(arm.joint1.servo_id),
            VirtualXL320(arm.joint2.servo_id),
        )
        for k, servo in enumerate(self.servos):
            servo.dynamics.set_load_noise(sim.servo_load_noise_units, seed * 16 + 7 + k)
        self.bus = ServoBus(list(self.servos))
        self.physics = Physics(
            scenario.uav,
            arm,
            self.servos,
            self.dt_s,
            sim.pymunk_iterations,
            scenario.start_theta_rad,
            round(sim.physics_rate_hz / sim.servo_sync_hz),
        )
        ph = self.physics
        ctrl = scenario.controller
        self.profile = ctrl.profile
        self._control_div = round(sim.physics_rate_hz / ctrl.rate_hz)
        self._att_div = round(sim.physics_rate_hz / ctrl.outer_attitude_rate_hz)
        self._rate_div = round(sim.physics_rate_hz / ctrl.inner_rate_hz)
        self.control_dt_s = 1.0 / ctrl.rate_hz
        self.attitude_dt_s = 1.0 / ctrl.outer_attitude_rate_hz
        self.rate_dt_s = 1.0 / ctrl.inner_rate_hz
        start = ph.true_state().pos_w_m
        self.tracker = Tracker(
            start,
            0.0,
            ctrl.tracker_time_constant_s,
            ctrl.tracker_max_speed_mps,
            ctrl.tracker_max_accel_mps2,
        )
        # The same filter without the mirrored offset, for the errors: identical to the
        # tracker until an offset is first set, so it is only created then (a copy).
        self.nominal: Tracker | None = None
        mass = ph.total_mass_kg if math.isnan(ctrl.mass_kg) else ctrl.mass_kg
        self.adder = Adder()
        hover = ph.total_mass_kg * G_MPS2
        self.torque_limits_nm = rotor_torque_limits(scenario.uav, hover)
        self.flight_controller: FlightController = make_flight_controller(
            ctrl, scenario.uav, mass, hover
        )
        # The stiff profile's parts by their old names (tests and the physics-only oracle).
        self.attitude_ctrl = getattr(self.flight_controller, "attitude", None)
        self.position_ctrl = getattr(self.flight_controller, "position", None)
        self.sensors = Sensors(scenario.sensors, self.dt_s, self.rng)
        self.uses_estimate = ctrl.uses_estimate
        self.estimator: AttitudeEstimator | None = None
        self.estimated_attitude_rad: Vec3 = (0.0, 0.0, 0.0)
        if self.uses_estimate:
            self.sensors.enable_imu(np.random.default_rng((seed, 1)))
            b = self.sensors.gyro_bias_b_rad_s
            # Converged before take-off on the heading aid, the gyro bias known: the vehicle
            # believes it faces the reference heading, so it truly faces it less the aid's bias.
            hb = self.sensors.heading_bias_rad
            ph.yaw_rad = -hb
            snap = ph.snapshot
            ph.snapshot = (snap[0], snap[1], snap[2], snap[3], snap[4], snap[5], snap[6],
                           snap[7], -hb)  # fmt: skip
            start = (0.0, 0.0, 0.0)
            self.estimator = AttitudeEstimator(
                ctrl.att_w_acc, ctrl.att_w_mag, ctrl.att_w_gyro_bias, ctrl.att_bias_max,
                attitude_rad=start, bias_rad_s=(-b[0], -b[1], -b[2]),
            )  # fmt: skip
            self.estimated_attitude_rad = start
            delay = max(1, round(scenario.sensors.estimator_delay_s / self.attitude_dt_s))
            self._att_history: collections.deque[Vec3] = collections.deque(
                [start] * (delay + 1), maxlen=delay + 1
            )
            self._gyro_scale = math.sqrt(ctrl.inner_rate_hz / GYRO_NOISE_REF_HZ)
            self._gyro_sum = [0.0, 0.0, 0.0]
            self._gyro_n = 0
            self._gyro_now: Vec3 = (0.0, 0.0, 0.0)
            self._acc_comp = [LowPass(self.control_dt_s, ACC_COMP_CUTOFF_HZ) for _ in range(3)]
            self._acc_comp_w: Vec3 = (0.0, 0.0, 0.0)
            self._prev_est_vel: Vec3 | None = None
        self._thrust_n = hover
        self.sensors.record(self.physics.snapshot)
        self.latest_estimate: StateEstimate = self.sensors.sample(0.0)
        self._estimates: list[StateEstimate] = []
        self.latest_reference: Reference = self.tracker.reference()
        self.latest_command = AttitudeCommand(0.0, 0.0, 0.0, hover)
        self.latest_corrected = self.latest_command
        self.torque_cmd_b: Vec3 = (0.0, 0.0, 0.0)
        if sim.start_trimmed:
            ph.trim(hover)
        self._events: list[PayloadEvent | UavGoal] = sorted(
            (m for m in scenario.maneuvers if isinstance(m, PayloadEvent | UavGoal)),
            key=lambda m: m.t_s,
        )
        self._next_event = 0
        self._control_hooks: list[Hook] = []
        self._step_hooks: list[tuple[int, Hook]] = []
        self.control_cycles = 0

    # -- time -----------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated time (s)."""
        return self.physics.t_s

    @property
    def t_us(self) -> int:
        """Simulated time (integer microseconds)."""
        return round(self.physics.t_s * 1e6)

    def advance_to(self, t_s: float) -> None:
        """Run physics steps until the next one would end after ``t_s``."""
        n = math.floor((t_s + 1e-9) / self.dt_s) - self.physics.steps
        for _ in range(n):  # empty when n <= 0
            self.step()

    def step(self) -> None:
        """One physics step, with the control cycles due at its start."""
        ph = self.physics
        k = ph.steps
        if k % self._control_div == 0:
            self._control_cycle()
        fc = self.flight_controller
        if not self.uses_estimate:
            if k % self._att_div == 0:
                # The inner loop flies on the true attitude and a noisy gyro.
                n = self.sensors.gyro_noise()
                snap = ph.snapshot
                om = ph.omega_b
                fc.attitude_update(
                    self.attitude_dt_s, self.latest_corrected, (snap[6], snap[7], snap[8])
                )
                self._thrust_n, self.torque_cmd_b = fc.rate_update(
                    self.attitude_dt_s, (om[0] + n[0], om[1] + n[1], om[2] + n[2])
                )
            thrust = self.latest_corrected.thrust_n if self.profile == "stiff" else self._thrust_n
            ph.step(thrust, self.torque_cmd_b)
            self.sensors.record(ph.snapshot)
        else:
            if k % self._rate_div == 0:
                self._sample_gyro()
            if k % self._att_div == 0:
                self._estimate_attitude()
                fc.attitude_update(self.attitude_dt_s, self.latest_corrected, self._att_history[0])
            if k % self._rate_div == 0:
                assert self.estimator is not None
                rate = self.estimator.corrected_rate(self._gyro_now)
                self._thrust_n, self.torque_cmd_b = fc.rate_update(self.rate_dt_s, rate)
            ph.step(self._thrust_n, self.torque_cmd_b)
            # The truth with the estimator's attitude in place of the true one.
            self.sensors.record(ph.snapshot[:6] + self.estimated_attitude_rad)
        for div, hook in self._step_hooks:
            if ph.steps % div == 0:
                hook(self)

    # -- the onboard estimator --------------------------------------------------------------
    def _sample_gyro(self) -> None:
        """One gyro sample: truth + white noise (same density at any rate) + the run's bias."""
        n = self.sensors.imu_noise()
        s = self.scenario.sensors.gyro_noise_rad_s * self._gyro_scale
        om = self.physics.omega_b
        b = self.sensors.gyro_bias_b_rad_s
        g = (om[0] + b[0] + s * n[0], om[1] + b[1] + s * n[1], om[2] + b[2] + s * n[2])
        self._gyro_now = g
        self._gyro_sum[0] += g[0]
        self._gyro_sum[1] += g[1]
        self._gyro_sum[2] += g[2]
        self._gyro_n += 1

    def _estimate_attitude(self) -> None:
        """Run the estimator on the mean gyro, the accelerometer and the heading aid."""
        est = self.estimator
        assert est is not None
        ph = self.physics
        m = max(self._gyro_n, 1)
        gyro = (self._gyro_sum[0] / m, self._gyro_sum[1] / m, self._gyro_sum[2] / m)
        self._gyro_sum = [0.0, 0.0, 0.0]
        self._gyro_n = 0
        p = self.scenario.sensors
        n = self.sensors.imu_noise()
        snap = ph.snapshot
        r = rot_zyx(snap[6], snap[7], snap[8])
        a = ph.acc_w
        f = mul_mtv(r, (a[0], a[1], a[2] + G_MPS2))
        an = p.accel_noise_mps2
        accel = (f[0] + an * n[3], f[1] + an * n[4], f[2] + an * n[5])
        heading = snap[8] + self.sensors.heading_bias_rad + p.heading_noise_rad * n[6]
        comp = self._acc_comp_w if self.scenario.controller.att_acc_comp else (0.0, 0.0, 0.0)
        self.estimated_attitude_rad = est.update(self.attitude_dt_s, gyro, accel, heading, comp)
        self._att_history.append(self.estimated_attitude_rad)

    def _update_acc_comp(self, est: StateEstimate) -> None:
        """Differentiate and low-pass the velocity estimate (the estimator's acceleration aid)."""
        prev = self._prev_est_vel
        self._prev_est_vel = est.vel_w_mps
        if prev is None:
            return
        dt = self.control_dt_s
        v = est.vel_w_mps
        self._acc_comp_w = (
            self._acc_comp[0].update((v[0] - prev[0]) / dt),
            self._acc_comp[1].update((v[1] - prev[1]) / dt),
            self._acc_comp[2].update((v[2] - prev[2]) / dt),
        )

    def _control_cycle(self) -> None:
        t = self.t_s
        snap = self.physics.snapshot
        if not all(map(math.isfinite, snap)) or abs(snap[7]) > 1.4 or abs(snap[6]) > 1.4:
            raise SimulationDiverged(
                f"t = {t:.3f} s: UAV state {snap} is not finite or tilted past 80 degrees"
            )
        while self._next_event < len(self._events) and self._events[self._next_event].t_s <= t:
            ev = self._events[self._next_event]
            self._next_event += 1
            if isinstance(ev, PayloadEvent):
                self.set_payload(ev.mass_kg, ev.radius_m)
            else:
                self.set_position_goal(ev.pos_w_m, ev.yaw_rad)
        est = self.sensors.sample(t)
        self.latest_estimate = est
        self._estimates.append(est)
        if self.uses_estimate:
            self._update_acc_comp(est)
        for hook in self._control_hooks:
            hook(self)
        dt = self.control_dt_s
        if self.nominal is not None:
            self.nominal.update(dt)
        ref = self.tracker.update(dt)
        self.latest_reference = ref
        cmd = self.flight_controller.position_update(
            dt, ref, est.pos_w_m, est.vel_w_mps, est.attitude_rad
        )
        self.latest_command = cmd
        self.latest_corrected = self.adder.apply(cmd)
        self.control_cycles += 1

    # -- inputs ---------------------------------------------------------------------------
    def set_correction(
        self, roll_rad: float, pitch_rad: float, yaw_rad: float, thrust_n: float = 0.0
    ) -> None:
        """Euler-angle corrections (rad) and a collective-thrust addition (N) for the adder."""
        self.adder.set_correction(roll_rad, pitch_rad, yaw_rad, thrust_n)

    def set_mass_parameter(self, mass_kg: float) -> None:
        """Mass the position controller uses (kg; PX4 and ArduPilot: their hover thrust)."""
        self.flight_controller.set_mass(mass_kg)

    @property
    def mass_parameter_kg(self) -> float:
        """Current mass parameter."""
        return self.flight_controller.mass_kg

    def set_position_offset(self, offset_w_m: Vec3) -> None:
        """Mirrored-trajectory offset added to the tracker's goal (world, m)."""
        if not all(math.isfinite(v) for v in offset_w_m):
            raise ValueError(f"position offset must be finite, got {offset_w_m!r}")
        if self.nominal is None and any(v != 0.0 for v in offset_w_m):
            self.nominal = copy.deepcopy(self.tracker)
            self.nominal.set_offset((0.0, 0.0, 0.0))
        self.tracker.set_offset(offset_w_m)

    def set_position_goal(self, pos_w_m: Vec3, yaw_rad: float | None = None) -> None:
        """Set a new tracker goal (world)."""
        self.tracker.set_goal(pos_w_m, yaw_rad)
        if self.nominal is not None:
            self.nominal.set_goal(pos_w_m, yaw_rad)

    def set_payload(self, mass_kg: float, radius_m: float = 0.0) -> None:
        """Attach a payload picked up at rest (``mass_kg > 0``) or release it (0)."""
        self.physics.set_payload(mass_kg, radius_m, at_rest=True)

    def on_control(self, hook: Hook) -> None:
        """Call ``hook(world)`` at each control cycle, before the pipeline runs."""
        self._control_hooks.append(hook)

    def on_step(self, divider: int, hook: Hook) -> None:
        """Call ``hook(world)`` after every ``divider``-th physics step."""
        if divider < 1:
            raise ValueError("divider must be >= 1")
        self._step_hooks.append((divider, hook))

    # -- outputs --------------------------------------------------------------------------
    def pop_estimates(self) -> list[StateEstimate]:
        """Estimate samples made since the last call (oldest first)."""
        out = self._estimates
        self._estimates = []
        return out

    def true_state(self) -> TrueState:
        """Ground truth of the UAV and the arm."""
        return self.physics.true_state()

    def true_wrench(self) -> TrueWrench:
        """Return the arm's true wrench on the UAV (force at B, moment about B; body frame)."""
        return self.physics.true_wrench()

    def end_effector_w_m(self) -> Vec3:
        """End-effector position in the world frame."""
        return self.physics.end_effector_w_m()

    def reference(self) -> Reference:
        """Return the nominal reference (the tracker without the mirrored offset)."""
        return (self.nominal or self.tracker).reference()
