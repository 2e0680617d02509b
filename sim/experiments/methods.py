"""Compensation methods of an experiment, and the one seam through which they are built.

Every method of a whole-stack flight comes from
``uavarm.sim.wholestack.compensation.make_step_factory(method, model_path)``, which maps a
method name to the host's correction classes. When that module is not there (yet), only
``none`` (the daemon's zero correction) can fly; the others are reported as unavailable, not
faked.

``none`` is no compensation at all (no mass parameter either: the flight controller keeps the
one its scenario gives it); ``mass_only`` updates only the mass parameter (the altitude-
settling experiment's "mass update" case). It is not one of the :data:`DEFAULT_METHODS` a
comparison flies: its attitude is ``none``'s.

A :class:`MethodSpec` may carry options, part of the run's cache key: ``mass_update``
(False withholds the step's mass parameter) is applied here; any other option goes to
``make_step_factory`` as a keyword argument.
"""

from __future__ import annotations

import importlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from uavarm.host.cycle import Correction, CorrectionStep, Snapshot
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.wholestack.flight import StepFactory

METHODS = ("none", "mass_only", "thesis", "mirrored", "feedforward", "oracle")
# What `uavarm compare` and `uavarm limits` fly unless told otherwise.
DEFAULT_METHODS = ("none", "thesis", "mirrored", "feedforward", "oracle")
NEEDS_MODEL = ("thesis", "mirrored", "feedforward")
# Methods that never read a model: flown without one (a model change does not redo them).
MODEL_FREE = ("none", "mass_only")
COMPENSATION_MODULE = "uavarm.sim.wholestack.compensation"


class MethodUnavailable(RuntimeError):
    """A method cannot be built here (its module is missing or refuses the options)."""


@dataclass(frozen=True)
class MethodSpec:
    """A compensation method and the options it is built with; ``label`` names it in tables."""

    method: str
    options: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def name(self) -> str:
        """The label, or the method name."""
        return self.label or self.method

    def key(self) -> str:
        """Canonical text for cache keys."""
        return json.dumps({"method": self.method, "options": dict(self.options)}, sort_keys=True)


def parse_methods(text: str) -> tuple[MethodSpec, ...]:
    """``"none,thesis"`` -> specs (raises ValueError on an unknown or repeated name)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError("no method given")
    unknown = [n for n in names if n not in METHODS]
    if unknown:
        raise ValueError(f"unknown method {', '.join(unknown)}; methods: {', '.join(METHODS)}")
    if len(set(names)) != len(names):
        raise ValueError("a method is named twice")
    return tuple(MethodSpec(n) for n in names)


class WithoutMassUpdate:
    """A daemon step with its mass parameter withheld (the flight stack keeps its own).

    This is how the altitude-settling experiment switches the mass update off: the step's
    attitude corrections pass unchanged, only ``mass_kg`` becomes NaN ("no mass to set").
    """

    def __init__(self, inner: CorrectionStep) -> None:
        self.inner = inner

    def __call__(self, snapshot: Snapshot) -> Correction:
        """Run the inner step and drop its mass parameter."""
        return replace(self.inner(snapshot), mass_kg=math.nan)


def _without_mass(factory: StepFactory) -> StepFactory:
    def make(world: World, scenario: Scenario) -> CorrectionStep:
        return WithoutMassUpdate(factory(world, scenario))

    return make


def step_factory(spec: MethodSpec, model_path: Path | None) -> StepFactory | None:
    """Return the whole-stack step factory of ``spec`` (None: the flight's default zero step).

    The option ``mass_update`` (default True) is handled here: False withholds the step's
    mass parameter. Other options go to ``make_step_factory`` as keyword arguments.

    Raises
    ------
    MethodUnavailable
        When the compensation module is missing (any method but ``none`` without the mass
        update) or rejects the method or its options.
    """
    options = dict(spec.options)
    mass_update = bool(options.pop("mass_update", True))
    try:
        module = importlib.import_module(COMPENSATION_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name is not None and COMPENSATION_MODULE.startswith(exc.name):
            if spec.method == "none" and not options and (not mass_update or not spec.options):
                return None  # the flight's zero step: no correction, no mass parameter
            raise MethodUnavailable(
                f"method {spec.name}: {COMPENSATION_MODULE} is not available yet "
                "(only 'none' can fly without it)"
            ) from exc
        raise
    make = getattr(module, "make_step_factory", None)
    if not callable(make):
        raise MethodUnavailable(f"{COMPENSATION_MODULE} has no make_step_factory")
    try:
        factory: StepFactory = make(spec.method, model_path, **options)
    except (TypeError, ValueError) as exc:
        raise MethodUnavailable(f"method {spec.name}: {exc}") from exc
    return factory if mass_update else _without_mass(factory)


def availability(specs: tuple[MethodSpec, ...], model_path: Path | None) -> dict[str, str]:
    """Map each method that cannot fly to why (the available ones are left out)."""
    out: dict[str, str] = {}
    for s in specs:
        try:
            step_factory(s, model_path)
        except MethodUnavailable as exc:
            out[s.name] = str(exc)
    return out
