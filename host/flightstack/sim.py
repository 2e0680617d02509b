"""In-process flight stack for the simulator: both ends of the adder in one object.

The simulator's control pipeline calls :meth:`SimFlightStack.submit_setpoint` and
:meth:`SimFlightStack.submit_state` with what its position controller produced, and
:meth:`SimFlightStack.adder` to get the attitude the attitude controller should track. The
daemon sees the same object through :class:`~uavarm.host.flightstack.adapter.FlightStackAdapter`.
"""

from __future__ import annotations

import math

from uavarm.host.cycle import AttitudeSetpoint, UavStateEstimate
from uavarm.host.flightstack.adapter import AdapterStats
from uavarm.host.flightstack.types import CorrectionOutput, FlightStackInput, apply_correction


class SimFlightStack:
    """The simulator's adder and the daemon's flight-stack adapter.

    Parameters
    ----------
    max_output_age_us
        The adder ignores a correction older than this (the daemon stopped publishing).
    """

    def __init__(self, max_output_age_us: int = 50_000) -> None:
        self._max_output_age_us = max_output_age_us
        self._input = FlightStackInput()
        self._output: CorrectionOutput | None = None
        self._stats = AdapterStats()
        self._closed = False

    # -- simulator side ----------------------------------------------------------------------
    def submit_setpoint(self, setpoint: AttitudeSetpoint, now_us: int) -> None:
        """Take the desired attitude and thrust from the simulated position controller."""
        self._input = FlightStackInput(setpoint, now_us, self._input.state, self._input.state_rx_us)
        self._stats.inputs += 1

    def submit_state(self, state: UavStateEstimate, now_us: int) -> None:
        """Take the (noisy, delayed) UAV state estimate and the tracker reference."""
        sp, sp_rx = self._input.setpoint, self._input.setpoint_rx_us
        self._input = FlightStackInput(sp, sp_rx, state, now_us)
        self._stats.inputs += 1

    def latest_output(self) -> CorrectionOutput | None:
        """Return the last correction the daemon published, or None."""
        return self._output

    def adder(self, desired: AttitudeSetpoint, now_us: int) -> AttitudeSetpoint:
        """Return the attitude controller's input: ``desired`` plus the current correction.

        A missing or old correction (older than ``max_output_age_us``) adds nothing.
        """
        out = self._output
        if out is None or now_us - out.t_us > self._max_output_age_us:
            return desired
        return apply_correction(desired, out)

    def mass_parameter_kg(self, default_kg: float) -> float:
        """Return the mass the altitude controller should use: the daemon's, else ``default_kg``."""
        out = self._output
        if out is None or math.isnan(out.mass_kg):
            return default_kg
        return out.mass_kg

    # -- daemon side -------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """Adapter description."""
        return "sim"

    @property
    def stats(self) -> AdapterStats:
        """Traffic counters."""
        return self._stats

    def poll(self, now_us: int) -> FlightStackInput:
        """Return the latest inputs (nothing to read: the simulator pushes them)."""
        return self._input

    def publish(self, out: CorrectionOutput) -> None:
        """Store the correction for the adder."""
        if self._closed:
            return
        self._output = out
        self._stats.outputs += 1

    def close(self) -> None:
        """Stop accepting corrections; the adder then passes the desired attitude through."""
        self._closed = True
        self._output = None
