"""The interface every flight-controller profile gives the World, and what all of them share.

A profile is two stages with THE ADDER between them (thesis section 8.3.1, eq. 55):

1. the **position stage** (``position_update``, at ``[controller] rate_hz``): reference and the
   100 Hz state estimate in, a desired attitude (ZYX Euler) and collective thrust (N) out;
2. the World's adder adds the compensation's Euler corrections;
3. the **attitude stage**: ``attitude_update`` (angle loop, at the profile's attitude rate, on
   the attitude the inner loop flies on) turns the corrected command into body-rate setpoints,
   ``rate_update`` (rate loop, at the profile's rate-loop rate, on the gyro) into the thrust and
   body torques the rotors can give (the profile's allocation and saturation included).

``integral_nm`` is the rate loop's integrator as a torque (the physics-only oracle reads it).
"""

from __future__ import annotations

from typing import Protocol

from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3


class FlightController(Protocol):
    """A flight-controller profile (see the module docstring)."""

    profile: str

    @property
    def mass_kg(self) -> float:
        """The mass parameter (kg)."""
        ...

    @property
    def rate_cmd_b(self) -> Vec3:
        """The rate loop's setpoint (rad/s, body)."""
        ...

    def set_mass(self, mass_kg: float) -> None:
        """Set the mass parameter (for PX4 and ArduPilot: their hover thrust)."""
        ...

    def position_update(
        self, dt_s: float, ref: Reference, pos_w_m: Vec3, vel_w_mps: Vec3, attitude_rad: Vec3
    ) -> AttitudeCommand:
        """Run the position stage once; return the desired attitude and thrust."""
        ...

    def attitude_update(self, dt_s: float, cmd: AttitudeCommand, attitude_rad: Vec3) -> None:
        """Run the angle loop once on the corrected command."""
        ...

    def rate_update(self, dt_s: float, rate_b: Vec3) -> tuple[float, Vec3]:
        """Run the rate loop once; return (thrust N, body torques N m) as the rotors give them."""
        ...

    @property
    def integral_nm(self) -> Vec3:
        """The rate loop's integrators as torques (N m)."""
        ...

    def torque_per_rad(self, axis: int) -> float:
        """Proportional torque per radian of attitude offset with the UAV still (N m / rad)."""
        ...


def check_mass(mass_kg: float) -> float:
    """Return ``mass_kg`` if it is a positive finite number (else ValueError)."""
    if not (mass_kg == mass_kg and 0.0 < mass_kg < float("inf")):
        raise ValueError(f"mass parameter must be a positive number, got {mass_kg!r}")
    return mass_kg
