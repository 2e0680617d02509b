"""The timed maneuver list of a scenario.

Joint and Cartesian arm targets, payload events, UAV position goals, and random excitation
for identification.

Joint angles follow the thesis (eq. 3): joint 2 at pi (180 deg) hangs straight down, smaller
angles swing the end-effector toward +x_M (at joint 1 = 0). Cartesian targets are
end-effector positions in frame M, resolved with the simulator's own inverse kinematics
(thesis eq. 5-6) when the move starts. The arm reaches only the lower half of the sphere of
radius ``l2_m`` about joint 2; :func:`reach_problems` says why a target is not on it (the
firmware would refuse the move), with the distance and the nearest point that is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from uavarm.config import ArmParams, JointParams
from uavarm.host.arm.kinematics import IkError, inverse_kinematics_m
from uavarm.sim.physics.rotation import Vec3

#: How far off the reach sphere (and above its equator) the firmware still takes a Cartesian
#: target: the default of its inverse kinematics (firmware/core/arm/kinematics.hpp).
REACH_TOLERANCE_M = 1.0e-3


@dataclass(frozen=True)
class JointMove:
    """Move the joints to targets (None = keep); ``duration_s`` None = speed/accel limits."""

    t_s: float
    theta1_rad: float | None
    theta2_rad: float | None
    duration_s: float | None = None


@dataclass(frozen=True)
class CartesianMove:
    """Move the end-effector to a point of frame M."""

    t_s: float
    target_m_m: Vec3
    duration_s: float | None = None


@dataclass(frozen=True)
class PayloadEvent:
    """Attach a payload of ``mass_kg`` (picked up at rest) or release it (``mass_kg = 0``).

    ``told_kg`` is the mass the firmware is told (None: the true one, unless the scenario's
    ``payload_error`` says otherwise).
    """

    t_s: float
    mass_kg: float
    radius_m: float = 0.0
    told_kg: float | None = None


@dataclass(frozen=True)
class UavGoal:
    """New position goal (world) and yaw for the tracker."""

    t_s: float
    pos_w_m: Vec3
    yaw_rad: float | None = None


@dataclass(frozen=True)
class RandomExcitation:
    """Random joint moves between ``t_s`` and ``until_s`` (identification flights).

    Each move picks targets uniformly in the ranges (joint radians) and a duration uniformly
    in ``[min_interval_s, max_interval_s]``; the next move starts when it ends (plus a hold
    uniformly in ``[0, max_hold_s]``). ``seed`` is combined with the run's seed.
    """

    t_s: float
    until_s: float
    theta1_range_rad: tuple[float, float] | None
    theta2_range_rad: tuple[float, float] | None
    min_interval_s: float = 0.5
    max_interval_s: float = 2.0
    max_hold_s: float = 0.5
    seed: int = 0

    def expand(self, run_seed: int) -> list[JointMove]:
        """Return the deterministic list of joint moves for a run seed."""
        rng = np.random.default_rng([run_seed, self.seed, 0x5EED])
        moves: list[JointMove] = []
        t = self.t_s
        while t < self.until_s:
            dur = float(rng.uniform(self.min_interval_s, self.max_interval_s))
            th1 = (
                None
                if self.theta1_range_rad is None
                else float(rng.uniform(*self.theta1_range_rad))
            )
            th2 = (
                None
                if self.theta2_range_rad is None
                else float(rng.uniform(*self.theta2_range_rad))
            )
            moves.append(JointMove(t, th1, th2, dur))
            t += dur + float(rng.uniform(0.0, self.max_hold_s))
        return moves


Maneuver = JointMove | CartesianMove | PayloadEvent | UavGoal | RandomExcitation


def inverse_kinematics(
    arm: ArmParams, target_m_m: Vec3, current_rad: tuple[float, float]
) -> tuple[float, float]:
    """Joint angles reaching ``target_m_m`` (direction only: the link length is fixed).

    Of the two solutions (thesis eq. 5-6: ``(atan2(y, x), acos(z/l))`` and the one with
    joint 1 turned by pi and joint 2 mirrored about pi) the one inside the joint limits and
    closest to the current angles is returned.

    Raises
    ------
    ValueError
        If the target is the origin or no solution is inside the limits.
    """
    x, y, z = target_m_m
    r = math.sqrt(x * x + y * y + z * z)
    if r == 0.0:
        raise ValueError("Cartesian target at the joint: no direction")
    th2a = math.acos(max(-1.0, min(1.0, z / r)))
    th1a = current_rad[0] if math.hypot(x, y) < 1e-9 else math.atan2(y, x)
    candidates = [(th1a, th2a), (_wrap(th1a + math.pi), 2.0 * math.pi - th2a)]
    inside = [c for c in candidates if _within(arm.joint1, c[0]) and _within(arm.joint2, c[1])]
    if not inside:
        raise ValueError(f"Cartesian target {target_m_m} is outside the joint limits")
    return min(inside, key=lambda c: abs(c[0] - current_rad[0]) + abs(c[1] - current_rad[1]))


def joint_limit_problems(arm: ArmParams, maneuver: Maneuver) -> list[str]:
    """Describe every joint target or random range of ``maneuver`` beyond the joint limits.

    Parameters
    ----------
    arm
        The arm whose joint limits apply (``[arm] joint1`` / ``joint2``).
    maneuver
        Any maneuver; only joint moves and random excitation name joint angles.

    Returns
    -------
    list of str
        One sentence per problem (empty when every angle is reachable), for example
        ``joint 1 target 300 deg is beyond its limit 150 deg (limits -150 to 150 deg)``.
    """
    joints = (arm.joint1, arm.joint2)
    problems: list[str] = []
    if isinstance(maneuver, JointMove):
        for k, target_rad in enumerate((maneuver.theta1_rad, maneuver.theta2_rad)):
            if target_rad is not None and not _within(joints[k], target_rad):
                problems.append(
                    f"joint {k + 1} target {_deg(target_rad)} deg is beyond its limit "
                    f"{_deg(_nearest_limit_rad(joints[k], target_rad))} deg "
                    f"({_limits_deg(joints[k])})"
                )
    elif isinstance(maneuver, RandomExcitation):
        ranges = (maneuver.theta1_range_rad, maneuver.theta2_range_rad)
        for k, range_rad in enumerate(ranges):
            if range_rad is None:
                continue
            lo_rad, hi_rad = range_rad
            if not (_within(joints[k], lo_rad) and _within(joints[k], hi_rad)):
                problems.append(
                    f"joint {k + 1} range {_deg(lo_rad)} to {_deg(hi_rad)} deg goes beyond "
                    f"its {_limits_deg(joints[k])}"
                )
    return problems


def nearest_reachable_m(arm: ArmParams, target_m_m: Vec3) -> Vec3:
    """Return the reachable point nearest ``target_m_m`` (frame M, metres).

    Reachable: the end-effector position (eq. 3) of joint angles inside both joints' limits
    and not above the joint-2 plane, a part of the sphere of radius ``l2_m`` (with the default
    limits a cap reaching 56.25 deg from straight down). A target below the plane whose
    direction is reachable is moved along it onto the sphere; any other is found by a search
    over the joint angles, a coarse grid and then a fine one around its best point (to well
    under 0.1 mm).
    """
    x, y, z = target_m_m
    radius_m = math.sqrt(x * x + y * y + z * z)
    if radius_m > 0.0 and z <= 0.0:
        k = arm.l2_m / radius_m
        radial = (x * k, y * k, z * k)
        try:
            ik = inverse_kinematics_m(arm, radial, REACH_TOLERANCE_M)
            if any(sol.within_limits for sol in ik.solutions):
                return radial
        except IkError:
            pass
    target = np.asarray(target_m_m, dtype=np.float64)
    lo2 = max(arm.joint2.min_rad, 0.5 * math.pi)
    hi2 = min(arm.joint2.max_rad, 1.5 * math.pi)
    lo1, hi1 = arm.joint1.min_rad, arm.joint1.max_rad
    t1 = np.linspace(lo1, hi1, 361)
    t2 = np.linspace(lo2, hi2, 181)
    best = _nearest_on_grid(arm, target, t1, t2)
    d1 = (hi1 - lo1) / 360.0
    d2 = (hi2 - lo2) / 180.0
    fine1 = np.linspace(max(lo1, best[0] - d1), min(hi1, best[0] + d1), 81)
    fine2 = np.linspace(max(lo2, best[1] - d2), min(hi2, best[1] + d2), 81)
    a1, a2 = _nearest_on_grid(arm, target, fine1, fine2)
    s2 = math.sin(a2)
    return (arm.l2_m * math.cos(a1) * s2, arm.l2_m * math.sin(a1) * s2, arm.l2_m * math.cos(a2))


def _nearest_on_grid(
    arm: ArmParams, target: npt.NDArray[np.float64], t1: npt.NDArray[np.float64],
    t2: npt.NDArray[np.float64],
) -> tuple[float, float]:
    g1, g2 = np.meshgrid(t1, t2, indexing="ij")
    s2 = np.sin(g2)
    d = (
        (arm.l2_m * np.cos(g1) * s2 - target[0]) ** 2
        + (arm.l2_m * np.sin(g1) * s2 - target[1]) ** 2
        + (arm.l2_m * np.cos(g2) - target[2]) ** 2
    )
    k = np.unravel_index(int(np.argmin(d)), d.shape)
    return float(g1[k]), float(g2[k])


def reach_problems(arm: ArmParams, maneuver: Maneuver) -> list[str]:
    """Describe why the Cartesian target of ``maneuver`` is one the firmware would refuse.

    The firmware takes a target within :data:`REACH_TOLERANCE_M` of the sphere of radius
    ``l2_m`` about joint 2 and not above its equator, with an inverse-kinematics solution
    inside the joint limits (the same check as :func:`uavarm.host.arm.kinematics.
    inverse_kinematics_m`, the firmware's twin). Such a move is refused at scenario load, not
    projected: a scenario flies the points it names or none.

    Parameters
    ----------
    arm
        The arm whose link length and joint limits apply.
    maneuver
        Any maneuver; only Cartesian moves name a point.

    Returns
    -------
    list of str
        One sentence (empty when the target is reachable), for example ``target (0, 0.18,
        -0.17) m is 0.2476 m from joint 2, 2.4 mm inside the reach sphere (l2_m = 0.25 m,
        +-1 mm): nearest reachable point (0, 0.1818, -0.1717) m``.
    """
    if not isinstance(maneuver, CartesianMove):
        return []
    target = maneuver.target_m_m
    try:
        result = inverse_kinematics_m(arm, target, REACH_TOLERANCE_M)
    except IkError as exc:
        x, y, z = target
        radius_m = math.sqrt(x * x + y * y + z * z)
        nearest = _point(nearest_reachable_m(arm, target))
        tolerance = f"+-{REACH_TOLERANCE_M * 1e3:g} mm"
        if exc.status == "off_sphere":
            off_mm = (radius_m - arm.l2_m) * 1e3
            where = "outside" if off_mm > 0.0 else "inside"
            return [
                f"target {_point(target)} m is {radius_m:.4f} m from joint 2, "
                f"{abs(off_mm):.1f} mm {where} the reach sphere (l2_m = {arm.l2_m:g} m, "
                f"{tolerance}): nearest reachable point {nearest} m"
            ]
        if exc.status == "upper_hemisphere":
            return [
                f"target {_point(target)} m is {z * 1e3:.1f} mm above the joint-2 plane; the "
                f"arm reaches only below it ({tolerance}): nearest reachable point {nearest} m"
            ]
        return [f"target {_point(target)} m: {exc}"]
    if not any(s.within_limits for s in result.solutions):
        nearest = _point(nearest_reachable_m(arm, target))
        return [
            f"target {_point(target)} m is on the reach sphere but neither joint solution is "
            f"inside the joint limits (joint 1 {_limits_deg(arm.joint1)}, joint 2 "
            f"{_limits_deg(arm.joint2)}): nearest reachable point {nearest} m"
        ]
    return []


def _point(p: Vec3) -> str:
    """Format a point in metres to 4 significant digits (rounded to the micrometre first)."""
    return "(" + ", ".join(f"{round(v, 6) + 0.0:.4g}" for v in p) + ")"


def _nearest_limit_rad(joint: JointParams, angle_rad: float) -> float:
    return joint.max_rad if angle_rad > joint.max_rad else joint.min_rad


def _limits_deg(joint: JointParams) -> str:
    return f"limits {_deg(joint.min_rad)} to {_deg(joint.max_rad)} deg"


def _deg(angle_rad: float) -> str:
    return f"{math.degrees(angle_rad):.6g}"


def _wrap(a: float) -> float:
    return math.remainder(a, 2.0 * math.pi)


def _within(joint: JointParams, angle_rad: float) -> bool:
    return joint.min_rad - 1e-9 <= angle_rad <= joint.max_rad + 1e-9
