"""Build the flight controller of a scenario's ``[controller] profile``."""

from __future__ import annotations

from uavarm.sim.control.base import FlightController
from uavarm.sim.scenario.params import PROFILES, ControllerParams, UavParams, rotor_torque_limits


def make_flight_controller(
    params: ControllerParams, uav: UavParams, mass_kg: float, hover_thrust_n: float
) -> FlightController:
    """Return the profile's controller (position stage at ``rate_hz``, inner loops at theirs).

    Raises
    ------
    ValueError
        For an unknown profile.
    """
    if params.profile == "stiff":
        from uavarm.sim.control.stiff import StiffFlightController

        limits = rotor_torque_limits(uav, hover_thrust_n)
        return StiffFlightController(params, uav.inertia_kgm2, limits, mass_kg)
    if params.profile == "px4":
        from uavarm.sim.control.px4 import Px4FlightController

        return Px4FlightController(
            params.px4, uav, mass_kg, 1.0 / params.rate_hz, 1.0 / params.inner_rate_hz
        )
    if params.profile == "ardupilot":
        from uavarm.sim.control.ardupilot import ArduPilotFlightController

        return ArduPilotFlightController(
            params.ardupilot, uav, mass_kg, 1.0 / params.rate_hz, 1.0 / params.inner_rate_hz
        )
    raise ValueError(f"unknown controller profile {params.profile!r}; profiles: {PROFILES}")
