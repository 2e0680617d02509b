"""The ``stiff`` profile: the MRS-style SE(3) position controller and the stiff attitude loop.

This is the simulator's first flight controller (``position.py``, ``attitude.py``), kept as it
was for comparison: angle P with 0.09 s (roll, pitch) and 0.25 s (yaw) time constants, a rate
PI of ``J_nom 25 rad/s`` with ``2/s`` integral, torques clamped to the rotors' limits around
hover. Far stiffer than a stock autopilot (its yaw rate P is 7 times PX4's default on this
airframe, docs/autopilots.md). It flies on the true attitude and an unbiased gyro, as it did.
"""

from __future__ import annotations

from uavarm.sim.control.attitude import AttitudeController
from uavarm.sim.control.position import PositionController
from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3
from uavarm.sim.scenario.params import ControllerParams


class StiffFlightController:
    """Today's controllers behind the profile interface (see :mod:`uavarm.sim.control.base`).

    Parameters
    ----------
    params
        The ``[controller]`` gains.
    inertia_kgm2
        The nominal inertia the attitude loop is tuned for.
    torque_limits_nm
        The rotors' torque limits around hover.
    mass_kg
        Initial mass parameter.
    """

    profile = "stiff"

    def __init__(
        self,
        params: ControllerParams,
        inertia_kgm2: Vec3,
        torque_limits_nm: Vec3,
        mass_kg: float,
    ) -> None:
        self.position = PositionController(params, mass_kg)
        self.attitude = AttitudeController(params, inertia_kgm2, torque_limits_nm)
        self._cmd: AttitudeCommand | None = None
        self._attitude_rad: Vec3 = (0.0, 0.0, 0.0)

    @property
    def mass_kg(self) -> float:
        """The mass parameter."""
        return self.position.mass_kg

    @property
    def rate_cmd_b(self) -> Vec3:
        """The rate loop's setpoint."""
        return self.attitude.rate_cmd_b

    @property
    def integral_nm(self) -> Vec3:
        """The rate integrators (N m)."""
        return self.attitude.integral_nm

    def torque_per_rad(self, axis: int) -> float:
        """Proportional torque per radian of attitude offset with the UAV still (N m / rad)."""
        p = self.attitude.p
        tau = p.yaw_time_constant_s if axis == 2 else p.attitude_time_constant_s
        return self.attitude.j[axis] * p.rate_bandwidth_rad_s / tau

    def set_mass(self, mass_kg: float) -> None:
        """Change the mass parameter."""
        self.position.set_mass(mass_kg)

    def position_update(
        self, dt_s: float, ref: Reference, pos_w_m: Vec3, vel_w_mps: Vec3, attitude_rad: Vec3
    ) -> AttitudeCommand:
        """Run the SE(3) controller's cycle."""
        return self.position.update(dt_s, ref, pos_w_m, vel_w_mps, attitude_rad)

    def attitude_update(self, dt_s: float, cmd: AttitudeCommand, attitude_rad: Vec3) -> None:
        """Hold the command and attitude for the combined attitude/rate step."""
        self._cmd = cmd
        self._attitude_rad = attitude_rad

    def rate_update(self, dt_s: float, rate_b: Vec3) -> tuple[float, Vec3]:
        """Angle P and rate PI in one step (as the stiff loop always ran); thrust as commanded."""
        cmd = self._cmd
        if cmd is None:
            raise RuntimeError("stiff profile: rate_update before attitude_update")
        torque = self.attitude.update(dt_s, cmd, self._attitude_rad, rate_b)
        return cmd.thrust_n, torque
