"""Reference tracker: smooths position goals into a feasible reference (the MPC tracker's job).

A critically damped second-order filter per axis with speed and acceleration limits; its
input is the goal plus the mirrored-trajectory offset (the thesis's first method, section 8.2,
sends a mirrored trajectory to the tracker, which smooths it out like any other reference).
"""

from __future__ import annotations

import math

from uavarm.sim.control.types import Reference, Vec3
from uavarm.sim.physics.rotation import wrap_pi


class Tracker:
    """Second-order reference filter toward ``goal + offset``.

    Parameters
    ----------
    start_w_m, start_yaw_rad
        Initial reference (the UAV's start pose).
    time_constant_s
        Filter time constant (natural frequency 1/tau, damping 1).
    max_speed_mps, max_accel_mps2
        Limits of the reference's speed and acceleration (per axis).
    """

    def __init__(
        self,
        start_w_m: Vec3,
        start_yaw_rad: float,
        time_constant_s: float,
        max_speed_mps: float,
        max_accel_mps2: float,
    ) -> None:
        self.goal_w_m = start_w_m
        self.goal_yaw_rad = start_yaw_rad
        self.offset_w_m: Vec3 = (0.0, 0.0, 0.0)
        self._pos = list(start_w_m)
        self._vel = [0.0, 0.0, 0.0]
        self._acc = [0.0, 0.0, 0.0]
        self._yaw = start_yaw_rad
        self._w = 1.0 / time_constant_s
        self._vmax = max_speed_mps
        self._amax = max_accel_mps2

    def set_goal(self, pos_w_m: Vec3, yaw_rad: float | None = None) -> None:
        """Set a new position (and yaw) goal."""
        self.goal_w_m = pos_w_m
        if yaw_rad is not None:
            self.goal_yaw_rad = yaw_rad

    def set_offset(self, offset_w_m: Vec3) -> None:
        """Mirrored-trajectory offset added to the goal (world frame)."""
        self.offset_w_m = offset_w_m

    def update(self, dt_s: float) -> Reference:
        """Advance the filter by ``dt_s`` and return the reference."""
        w = self._w
        amax, vmax = self._amax, self._vmax
        pos, vel = self._pos, self._vel
        for i in range(3):
            target = self.goal_w_m[i] + self.offset_w_m[i]
            a = w * w * (target - pos[i]) - 2.0 * w * vel[i]
            # max(-amax, min(amax, a)) and the same for v, as comparisons.
            a = a if a < amax else amax
            a = a if a > -amax else -amax
            v = vel[i] + a * dt_s
            v = v if v < vmax else vmax
            v = v if v > -vmax else -vmax
            self._acc[i] = (v - vel[i]) / dt_s
            vel[i] = v
            pos[i] += v * dt_s
        # Yaw: first order toward the goal along the short way round.
        err = wrap_pi(self.goal_yaw_rad - self._yaw)
        self._yaw = wrap_pi(self._yaw + err * (1.0 - math.exp(-dt_s * w)))
        return self.reference()

    def reference(self) -> Reference:
        """Return the current reference without advancing."""
        return Reference(
            (self._pos[0], self._pos[1], self._pos[2]),
            (self._vel[0], self._vel[1], self._vel[2]),
            (self._acc[0], self._acc[1], self._acc[2]),
            self._yaw,
        )
