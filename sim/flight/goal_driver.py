"""Physics-only stand-in for the firmware's trajectory generator: joint goals into the servos.

Without a firmware process, joint moves from the maneuver list are interpolated here and
written to the servos' Goal Position registers through the control-table model (the same
access checks a host write gets; no bytes on the bus), at ``[sim] goal_rate_hz``. At start it
does what a firmware does: torque on, Moving Speed 0 (no servo-side profile).

Profiles: a move with a duration follows a minimum-jerk curve; without one, a trapezoidal
speed profile with the ``[sim]`` joint speed and acceleration limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.config import ArmParams, JointParams
from uavarm.sim.physics.step import joint_to_horn_rad
from uavarm.sim.scenario.maneuvers import CartesianMove, JointMove, inverse_kinematics
from uavarm.sim.servos import control_table as ct
from uavarm.sim.servos.servo import VirtualXL320
from uavarm.sim.servos.xl320 import rad_to_tick


@dataclass(frozen=True)
class Profile:
    """One joint's move from ``start`` to ``end`` beginning at ``t0_s``."""

    t0_s: float
    start_rad: float
    end_rad: float
    duration_s: float
    # Trapezoid parameters (speed, accel); 0 speed = minimum-jerk curve.
    speed_rad_s: float = 0.0
    accel_rad_s2: float = 0.0

    def at(self, t_s: float) -> float:
        """Angle at time ``t_s``."""
        tau = t_s - self.t0_s
        d = self.end_rad - self.start_rad
        if tau <= 0.0:
            return self.start_rad
        if tau >= self.duration_s:
            return self.end_rad
        if self.speed_rad_s == 0.0:
            s = tau / self.duration_s
            return self.start_rad + d * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
        v, a = self.speed_rad_s, self.accel_rad_s2
        ta = v / a
        sign = 1.0 if d >= 0.0 else -1.0
        if tau < ta:
            x = 0.5 * a * tau * tau
        elif tau < self.duration_s - ta:
            x = 0.5 * a * ta * ta + v * (tau - ta)
        else:
            rem = self.duration_s - tau
            x = abs(d) - 0.5 * a * rem * rem
        return self.start_rad + sign * x


def make_profile(
    t0_s: float,
    start_rad: float,
    end_rad: float,
    duration_s: float | None,
    max_speed_rad_s: float,
    max_accel_rad_s2: float,
) -> Profile:
    """Make a minimum-jerk profile over ``duration_s``, or the fastest trapezoid in limits."""
    if duration_s is not None:
        return Profile(t0_s, start_rad, end_rad, max(duration_s, 1e-6))
    dist = abs(end_rad - start_rad)
    if dist == 0.0:
        return Profile(t0_s, start_rad, end_rad, 0.0)
    v, a = max_speed_rad_s, max_accel_rad_s2
    if dist < v * v / a:
        v = math.sqrt(dist * a)  # triangle: never reaches the speed limit
    return Profile(t0_s, start_rad, end_rad, dist / v + v / a, v, a)


class GoalDriver:
    """Writes interpolated joint goals to the servos' Goal Position registers.

    Parameters
    ----------
    arm
        Joint limits and gear stages.
    servos
        Joint-1 and joint-2 servos.
    moves
        Joint and Cartesian moves, any order.
    start_rad
        Initial joint goals (the pose the arm starts in).
    max_speed_rad_s, max_accel_rad_s2
        Limits for moves without a duration.
    """

    def __init__(
        self,
        arm: ArmParams,
        servos: tuple[VirtualXL320, VirtualXL320],
        moves: list[JointMove | CartesianMove],
        start_rad: tuple[float, float],
        max_speed_rad_s: float,
        max_accel_rad_s2: float,
    ) -> None:
        self.arm = arm
        self.servos = servos
        self.joints: tuple[JointParams, JointParams] = (arm.joint1, arm.joint2)
        self._moves = sorted(moves, key=lambda m: m.t_s)
        self._next = 0
        self._vmax = max_speed_rad_s
        self._amax = max_accel_rad_s2
        self.goal_rad = list(start_rad)
        self._profiles: list[Profile | None] = [None, None]
        self.write_errors = 0
        self.rejected_moves = 0
        self._written = [-1, -1]
        for servo in servos:
            self._write(servo, ct.ADDR_MOVING_SPEED, 0, 2)
            self._write(servo, ct.ADDR_TORQUE_ENABLE, 1, 1)
        self._write_goals()

    def _write(self, servo: VirtualXL320, address: int, value: int, size: int) -> None:
        error, _ = servo.table.write(address, int(value).to_bytes(size, "little"))
        if error:
            self.write_errors += 1
        elif address == ct.ADDR_GOAL_POSITION:
            # A real servo acts on a goal write at once: hand it to the motor controller
            # (the rest of the registers reach it at the servo's periodic register sync).
            servo.dynamics.command.goal_tick = value

    def _start(self, move: JointMove | CartesianMove, t_s: float) -> None:
        if isinstance(move, CartesianMove):
            try:
                targets = inverse_kinematics(
                    self.arm, move.target_m_m, (self.goal_rad[0], self.goal_rad[1])
                )
            except ValueError:
                self.rejected_moves += 1
                return
            target: tuple[float | None, float | None] = targets
        else:
            target = (move.theta1_rad, move.theta2_rad)
        for i in range(2):
            goal = target[i]
            if goal is None:
                continue
            j = self.joints[i]
            goal = min(max(goal, j.min_rad), j.max_rad)
            self._profiles[i] = make_profile(
                t_s, self.goal_rad[i], goal, move.duration_s, self._vmax, self._amax
            )

    def update(self, t_s: float) -> None:
        """Start due moves, advance the profiles and write the goals.

        Goals that did not move give the ticks already written, so the goals are only
        converted to ticks when one moved.
        """
        while self._next < len(self._moves) and self._moves[self._next].t_s <= t_s + 1e-9:
            self._start(self._moves[self._next], t_s)
            self._next += 1
        moved = False
        for i in range(2):
            prof = self._profiles[i]
            if prof is not None:
                goal = prof.at(t_s)
                if goal != self.goal_rad[i]:
                    self.goal_rad[i] = goal
                    moved = True
        if moved:
            self._write_goals()

    def _write_goals(self) -> None:
        for i in range(2):
            tick = round(rad_to_tick(joint_to_horn_rad(self.joints[i], self.goal_rad[i])))
            tick = min(1023, max(0, tick))
            if tick != self._written[i]:  # a firmware sends only changed goals
                self._write(self.servos[i], ct.ADDR_GOAL_POSITION, tick, 2)
                self._written[i] = tick
