"""The 'oracle' compensation: corrections computed from the TRUE arm wrench (ground truth).

Labelled oracle because nothing real can see the true wrench: it bounds what a perfect
wrench-based Euler-angle compensation through the adder could do. Each control cycle:

- force: the arm's force on the UAV in the heading frame, divided by the true total mass,
  is the acceleration to cancel; a small-angle tilt cancels it (pitch +x, roll -y; thesis
  eq. 55 with ``q = 1/g``);
- moment: the attitude controller turns an angle offset ``d`` into a torque
  (its proportional path: ``J_nom * bw * d / tau`` for the stiff profile, angle P times rate P
  times the N m per normalized unit for PX4 and ArduPilot); the oracle offsets the angles by the
  part of the arm's moment that the rate loop's integrator does not hold yet (it reads the
  controller's state: an oracle may), so the feedforward fades as the integrator takes over
  instead of fighting it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from uavarm.sim.physics.rotation import mul_mv, rot_zyx
from uavarm.sim.scenario.params import G_MPS2

if TYPE_CHECKING:
    from uavarm.sim.flight.world import World


class OracleCompensation:
    """A ``World.on_control`` hook that sets the adder's correction from the true wrench.

    Parameters
    ----------
    use_moment
        Feed the arm's moment forward too (see the module docstring).
    """

    label = "oracle"

    def __init__(self, use_moment: bool = True) -> None:
        self.use_moment = use_moment

    def __call__(self, world: World) -> None:
        """Compute and set the correction."""
        s = world.true_state()
        w = world.true_wrench()
        r = rot_zyx(s.roll_rad, s.pitch_rad, s.yaw_rad)
        f_w = mul_mv(r, w.force_b_n)
        m = world.physics.total_mass_kg
        c, sn = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        ax_h = (c * f_w[0] + sn * f_w[1]) / m
        ay_h = (-sn * f_w[0] + c * f_w[1]) / m
        pitch = -ax_h / G_MPS2
        roll = ay_h / G_MPS2
        yaw = 0.0
        if self.use_moment:
            moment = w.torque_b_nm
            fc = world.flight_controller
            held = fc.integral_nm
            offs = []
            for i in range(3):
                # The torque still to cancel: the arm's moment minus what the integrator holds.
                missing = -moment[i] - held[i]
                offs.append(missing / fc.torque_per_rad(i))
            roll += offs[0]
            pitch += offs[1]
            yaw += offs[2]
        world.set_correction(roll, pitch, yaw)
