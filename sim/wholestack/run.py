"""One flight as ``uavarm sim`` flies it, from typed options: the whole stack or physics-only.

The command line (``uavarm/commands/sim.py``) checks the user's input and turns it into a
:class:`FlightOptions`; :func:`run_flight` flies with them and returns the
:class:`~uavarm.sim.flight.physics_only.FlightResult`. Nothing here parses or prints: a caller
that wants progress passes :attr:`FlightOptions.progress`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from uavarm.host.cycle import CorrectionStep
from uavarm.sim.flight.physics_only import FlightResult, run_physics_only
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import (
    Scenario,
    with_payload_error,
    with_payload_source,
    with_profile,
)
from uavarm.sim.wholestack.compensation import make_step_factory
from uavarm.sim.wholestack.flight import StepFactory, fly

MODES = ("whole-stack", "physics-only")
MAVLINK_MODES = ("proxy", "hold")


@dataclass(frozen=True)
class FlightOptions:
    """How to fly a scenario.

    Attributes
    ----------
    compensation
        The method: ``none``, ``thesis``, ``feedforward``, ``mirrored`` or ``oracle``
        (physics-only: ``none`` and ``oracle``).
    mode
        ``whole-stack`` (native firmware + daemon + world in lockstep) or ``physics-only``
        (joint goals straight into the virtual servos).
    duration_s
        Simulated seconds; None: the scenario's own duration.
    seed
        Seed of every random draw of the flight.
    eval_from_s
        The error summary covers the flight from this time on.
    model_path
        Identified model file for ``thesis``, ``mirrored`` and ``feedforward``.
    log_dir
        Whole stack: where the daemon writes its flight log (None: no log).
    profile
        Flight-controller profile to fly with (None: the scenario's own).
    flight_stack
        Whole stack: ``sim`` (the in-process adder) or ``mavlink`` (MAVLink over loopback UDP).
    mavlink_mode
        With ``mavlink``: ``proxy`` or ``hold`` (see :func:`uavarm.sim.wholestack.flight.fly`).
    tlog
        With ``mavlink``: record the vehicle's MAVLink traffic here.
    progress
        Whole stack: called at every control cycle of the world with the simulated time (s).
    payload_error
        Tell the firmware ``1 + payload_error`` of every true payload (None: as the scenario
        says; :func:`~uavarm.sim.scenario.config.with_payload_error`).
    payload_source
        The firmware's ``payload_source`` (None: the scenario's ``[sim] payload_source``).
    """

    compensation: str = "none"
    mode: str = "whole-stack"
    duration_s: float | None = None
    seed: int = 0
    eval_from_s: float = 0.0
    model_path: Path | None = None
    log_dir: Path | None = None
    profile: str | None = None
    flight_stack: str = "sim"
    mavlink_mode: str = "proxy"
    tlog: Path | None = None
    progress: Callable[[float], None] | None = None
    payload_error: float | None = None
    payload_source: str | None = None

    def scenario(self, base: Scenario) -> Scenario:
        """Return ``base`` as these options fly it (:attr:`profile`, the payload options).

        Raises
        ------
        uavarm.config.ConfigError
            When the scenario cannot fly with that profile, or a payload option is bad.
        """
        flown = base if self.profile is None else with_profile(base, self.profile)
        flown = with_payload_error(flown, self.payload_error)
        return with_payload_source(flown, self.payload_source)

    def flight_duration_s(self, base: Scenario) -> float:
        """Return the simulated seconds the flight lasts."""
        return base.duration_s if self.duration_s is None else self.duration_s


def _with_progress(factory: StepFactory, progress: Callable[[float], None]) -> StepFactory:
    """Wrap a step factory so that the world it is built for reports its simulated time."""

    def observed(world: World, scenario: Scenario) -> CorrectionStep:
        world.on_control(lambda w: progress(w.t_s))
        return factory(world, scenario)

    return observed


def run_flight(base: Scenario, options: FlightOptions) -> FlightResult:
    """Fly ``base`` as ``options`` say and return the outcome.

    Raises
    ------
    ValueError
        For an unknown mode, a compensation the mode does not offer, a model-based method
        without a model, or a bad duration.
    uavarm.config.ConfigError
        When the scenario cannot fly with :attr:`FlightOptions.profile`.
    FileNotFoundError
        Whole stack: the native firmware is not built.
    """
    if options.mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, not {options.mode!r}")
    scenario = options.scenario(base)
    if options.mode == "physics-only":
        return run_physics_only(
            scenario, options.duration_s, options.seed, options.compensation,
            options.eval_from_s,
        )  # fmt: skip
    factory = make_step_factory(options.compensation, options.model_path)
    if options.progress is not None:
        factory = _with_progress(factory, options.progress)
    return fly(
        scenario, duration_s=options.duration_s, seed=options.seed,
        compensation=options.compensation, eval_from_s=options.eval_from_s,
        step_factory=factory, log_dir=options.log_dir, flight_stack=options.flight_stack,
        mavlink_mode=options.mavlink_mode, tlog=options.tlog,
    )  # fmt: skip
