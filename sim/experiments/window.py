"""When a scenario's maneuvers happen: the evaluation window and how long to fly.

A maneuver starts at its ``t`` and ends at ``t + duration`` (moves without a duration: the
fastest trapezoid in the ``[sim]`` joint limits from the previous target, the same estimate the
physics-only goal driver uses). Payload events and UAV goals are instantaneous. The firmware
may stretch a move to keep its jerk limit, so the metrics also look at when the servo goals
actually stopped changing (:func:`uavarm.sim.experiments.metrics.motion_end_s`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.sim.flight.goal_driver import make_profile
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.maneuvers import (
    CartesianMove,
    JointMove,
    PayloadEvent,
    RandomExcitation,
    UavGoal,
    inverse_kinematics,
)

# The evaluation window runs this long past the last maneuver's end (issue 8: "plus 3 s").
AFTER_MANEUVER_S = 3.0
# Flights last at least this long past the last maneuver's end, so settling can be measured.
SETTLE_HORIZON_S = 6.0


@dataclass(frozen=True)
class ManeuverTiming:
    """First start and last (planned) end of a scenario's maneuvers, in flight time."""

    start_s: float
    end_s: float


def maneuver_timing(scenario: Scenario) -> ManeuverTiming:
    """Planned start of the first maneuver and end of the last one.

    Raises
    ------
    ValueError
        When the scenario has no maneuver (nothing to evaluate).
    """
    if not scenario.maneuvers:
        raise ValueError(f"scenario {scenario.name!r} has no maneuver to evaluate")
    sim = scenario.sim
    target = list(scenario.start_theta_rad)
    start = math.inf
    end = -math.inf
    for m in sorted(scenario.maneuvers, key=lambda x: x.t_s):
        start = min(start, m.t_s)
        if isinstance(m, PayloadEvent | UavGoal):
            end = max(end, m.t_s)
            continue
        if isinstance(m, RandomExcitation):
            end = max(end, m.until_s + m.max_interval_s + m.max_hold_s)
            continue
        if isinstance(m, CartesianMove):
            try:
                new = list(inverse_kinematics(scenario.arm, m.target_m_m, (target[0], target[1])))
            except ValueError:
                # Unreachable: refused when due (load refuses it first; a scenario built
                # without that check fails its run). It moves nothing.
                end = max(end, m.t_s)
                continue
        else:
            assert isinstance(m, JointMove)
            new = [
                target[0] if m.theta1_rad is None else m.theta1_rad,
                target[1] if m.theta2_rad is None else m.theta2_rad,
            ]
        if m.duration_s is not None:
            dur = m.duration_s
        else:
            dur = max(
                make_profile(
                    m.t_s, a, b, None, sim.joint_max_speed_rad_s, sim.joint_max_accel_rad_s2
                ).duration_s
                for a, b in zip(target, new, strict=True)
            )
        end = max(end, m.t_s + dur)
        target = new
    return ManeuverTiming(start, end)


def flight_duration_s(scenario: Scenario, horizon_s: float = SETTLE_HORIZON_S) -> float:
    """Return the scenario's duration, stretched to ``horizon_s`` past the last maneuver's end."""
    return max(scenario.duration_s, maneuver_timing(scenario).end_s + horizon_s)
