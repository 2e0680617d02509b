"""Physics-only flights: no firmware process, joint goals straight into the servos' registers.

:func:`run_physics_only` builds a :class:`~uavarm.sim.flight.world.World`, adds the
:class:`~uavarm.sim.flight.goal_driver.GoalDriver` (the firmware's stand-in) for the
scenario's joint, Cartesian and random moves, the chosen compensation and a 100 Hz recorder,
runs the scenario and returns a :class:`FlightResult`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavarm.sim.flight.goal_driver import GoalDriver
from uavarm.sim.flight.oracle import OracleCompensation
from uavarm.sim.flight.recorder import ErrorSummary, Recorder, summarize
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.maneuvers import (
    CartesianMove,
    JointMove,
    RandomExcitation,
    inverse_kinematics,
)

# Compensations the physics-only mode implements (the others need the daemon).
PHYSICS_ONLY_COMPENSATIONS = ("none", "oracle")


@dataclass(frozen=True)
class FlightResult:
    """Outcome of one simulated flight."""

    scenario: str
    seed: int
    mode: str
    compensation: str
    duration_s: float
    physics_rate_hz: float
    summary: ErrorSummary
    series: dict[str, np.ndarray]
    wall_s: float
    goal_write_errors: int
    rejected_moves: int
    # One line per refused move or command: when, what, why (the count above is its length
    # wherever the refusals were named).
    rejected: tuple[str, ...] = ()

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.duration_s / self.wall_s if self.wall_s > 0.0 else float("inf")

    def summary_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (no time series)."""
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "mode": self.mode,
            "compensation": self.compensation,
            "duration_s": self.duration_s,
            "physics_rate_hz": self.physics_rate_hz,
            "errors": self.summary.as_dict(),
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
            "goal_write_errors": self.goal_write_errors,
            "rejected_moves": self.rejected_moves,
            "rejected": list(self.rejected),
        }


def joint_moves(scenario: Scenario, seed: int) -> list[JointMove | CartesianMove]:
    """Return the scenario's arm moves, random excitation expanded for ``seed``."""
    moves: list[JointMove | CartesianMove] = []
    for m in scenario.maneuvers:
        if isinstance(m, JointMove | CartesianMove):
            moves.append(m)
        elif isinstance(m, RandomExcitation):
            moves.extend(m.expand(seed))
    return moves


class _RefusalNames:
    """Runs the goal driver and names the moves it refuses (the driver only counts them).

    The driver refuses a Cartesian move whose target has no joint solution inside the
    limits; the inverse kinematics is asked again here, from the goals the driver started
    the move from, to say which move it was.
    """

    def __init__(self, driver: GoalDriver, moves: list[JointMove | CartesianMove]) -> None:
        self.driver = driver
        self.moves = sorted(moves, key=lambda m: m.t_s)  # the driver's order
        self.next = 0
        self.names: list[str] = []

    def __call__(self, world: World) -> None:
        t_s = world.t_s
        goal_rad = (self.driver.goal_rad[0], self.driver.goal_rad[1])
        before = self.driver.rejected_moves
        self.driver.update(t_s)
        due: list[JointMove | CartesianMove] = []
        while self.next < len(self.moves) and self.moves[self.next].t_s <= t_s + 1e-9:
            due.append(self.moves[self.next])
            self.next += 1
        refused = self.driver.rejected_moves - before
        if refused <= 0:
            return
        named = 0
        for move in due:
            if not isinstance(move, CartesianMove):
                continue
            try:
                inverse_kinematics(self.driver.arm, move.target_m_m, goal_rad)
            except ValueError as exc:
                self.names.append(f"cartesian move at t = {move.t_s:g} s refused: {exc}")
                named += 1
        for _ in range(refused - named):
            self.names.append(f"a move at t = {t_s:g} s refused by the goal driver")


def attach_goal_driver(world: World, seed: int) -> GoalDriver:
    """Add the physics-only goal writer to a world (its moves from the world's scenario)."""
    return _attach(world, seed).driver


def _attach(world: World, seed: int) -> _RefusalNames:
    sc = world.scenario
    moves = joint_moves(sc, seed)
    driver = GoalDriver(
        sc.arm,
        world.servos,
        moves,
        sc.start_theta_rad,
        sc.sim.joint_max_speed_rad_s,
        sc.sim.joint_max_accel_rad_s2,
    )
    watch = _RefusalNames(driver, moves)
    div = round(sc.sim.physics_rate_hz / sc.sim.goal_rate_hz)
    world.on_step(div, watch)
    return watch


def run_physics_only(
    scenario: Scenario,
    duration_s: float | None = None,
    seed: int = 0,
    compensation: str = "none",
    eval_from_s: float = 0.0,
    record: bool = True,
) -> FlightResult:
    """Fly a scenario without the firmware process.

    Parameters
    ----------
    scenario
        What to fly.
    duration_s
        Simulated time; the scenario's own duration when None.
    seed
        Seed of the run's random generator (sensor noise, biases, delays, random moves).
    compensation
        ``none`` or ``oracle`` (corrections from the true arm wrench).
    eval_from_s
        Errors are summarised from this time on.
    record
        Keep the 100 Hz time series (the summary needs them; False only for benchmarks,
        where the summary is then empty).

    Raises
    ------
    ValueError
        For a compensation this mode does not implement.
    """
    if compensation not in PHYSICS_ONLY_COMPENSATIONS:
        raise ValueError(
            f"compensation '{compensation}' needs the whole stack; physics-only offers "
            f"{', '.join(PHYSICS_ONLY_COMPENSATIONS)}"
        )
    duration = scenario.duration_s if duration_s is None else duration_s
    if not duration > 0.0:
        raise ValueError("duration must be positive")
    world = World(scenario, seed)
    watch = _attach(world, seed)
    driver = watch.driver
    if compensation == "oracle":
        world.on_control(OracleCompensation())
    recorder = Recorder()
    if record:
        world.on_control(recorder)
    t0 = time.perf_counter()
    world.advance_to(duration)
    wall = time.perf_counter() - t0
    series = recorder.series()
    return FlightResult(
        scenario=scenario.name,
        seed=seed,
        mode="physics-only",
        compensation=compensation,
        duration_s=world.t_s,
        physics_rate_hz=scenario.sim.physics_rate_hz,
        summary=summarize(series, eval_from_s),
        series=series,
        wall_s=wall,
        goal_write_errors=driver.write_errors,
        rejected_moves=driver.rejected_moves,
        rejected=tuple(watch.names),
    )
