import math

import pytest

from uavarm.host.cycle import AttitudeSetpoint, CorrectionFlags
from uavarm.host.flightstack import (
    CorrectionOutput,
    FlightStackSpecError,
    SimFlightStack,
    apply_correction,
    open_flight_stack,
)


def test_adder_adds_fresh_correction_only() -> None:
    sim = SimFlightStack(max_output_age_us=50_000)
    assert open_flight_stack("sim", sim) is sim
    with pytest.raises(FlightStackSpecError, match="simulator"):
        open_flight_stack("sim")  # nothing would ever feed it
    desired = AttitudeSetpoint(0, 0.1, 0.2, 3.0, 15.0, seq=3)
    sim.submit_setpoint(desired, now_us=100)
    assert sim.poll(110).setpoint == desired and sim.poll(110).setpoint_rx_us == 100
    assert sim.adder(desired, 0) == desired  # nothing published yet
    sim.publish(CorrectionOutput(1000, 0.01, -0.02, 0.5, (0, 0, 0), 2.0, CorrectionFlags.ACTIVE))
    out = sim.adder(desired, 2000)
    assert math.isclose(out.roll_rad, 0.11) and math.isclose(out.pitch_rad, 0.18)
    assert math.isclose(out.yaw_rad, 3.5 - 2 * math.pi)  # wrapped
    assert out.thrust_n == 15.0
    assert sim.adder(desired, 1000 + 50_001) == desired  # the daemon went quiet
    assert sim.mass_parameter_kg(1.5) == 2.0
    sim.close()
    assert sim.adder(desired, 2000) == desired and sim.mass_parameter_kg(1.5) == 1.5


def test_nan_mass_keeps_the_default() -> None:
    sim = SimFlightStack()
    sim.publish(CorrectionOutput(0, 0, 0, 0, (0, 0, 0), math.nan, CorrectionFlags.STALE))
    assert sim.mass_parameter_kg(1.5) == 1.5


def test_apply_correction_wraps_yaw_both_ways() -> None:
    base = AttitudeSetpoint(0, 0, 0, -3.0, 1.0)
    out = CorrectionOutput(0, 0, 0, -0.5, (0, 0, 0), 1.0, CorrectionFlags.ACTIVE)
    assert math.isclose(apply_correction(base, out).yaw_rad, -3.5 + 2 * math.pi)
