"""THE ADDER (thesis section 8.3.1, eq. 55): external Euler-angle corrections on the way in.

It sits between the position controller and the attitude controller: the attitude
controller tracks ``desired + correction``. Corrections come from the compensation path (the
daemon through the flight-stack adapter, or the simulator's 'oracle'). Besides the angles it
adds to the collective thrust: the weight of a payload picked up, fed forward at the pick-up
(``uavarm.host.correct.mass``).
"""

from __future__ import annotations

from uavarm.sim.control.types import AttitudeCommand, Correction
from uavarm.sim.physics.rotation import wrap_pi


class Adder:
    """Holds the current correction and applies it."""

    def __init__(self) -> None:
        self.correction = Correction()

    def set_correction(
        self, roll_rad: float, pitch_rad: float, yaw_rad: float, thrust_n: float = 0.0
    ) -> None:
        """Replace the correction (rad, N); non-finite values are refused."""
        for name, v in (
            ("roll", roll_rad), ("pitch", pitch_rad), ("yaw", yaw_rad), ("thrust", thrust_n)
        ):  # fmt: skip
            if v != v or v in (float("inf"), float("-inf")):
                raise ValueError(f"correction {name} must be finite, got {v!r}")
        self.correction = Correction(roll_rad, pitch_rad, yaw_rad, thrust_n)

    def apply(self, desired: AttitudeCommand) -> AttitudeCommand:
        """Return ``desired`` plus the correction (yaw wrapped)."""
        c = self.correction
        return AttitudeCommand(
            desired.roll_rad + c.roll_rad,
            desired.pitch_rad + c.pitch_rad,
            wrap_pi(desired.yaw_rad + c.yaw_rad),
            desired.thrust_n + c.thrust_n,
        )
