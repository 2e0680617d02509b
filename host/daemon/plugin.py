"""Where the daemon's correction step comes from: ``[correction] factory``, imported by name.

A step is any callable ``step(snapshot: Snapshot) -> Correction`` (the shared types of
:mod:`uavarm.host.cycle`). The daemon's shell, not the step, enforces the hard rules
(:mod:`uavarm.host.daemon.safety`): zero attitude additions while telemetry is stale, zero
and a latched switch-off on a non-finite input or a step that raises or answers non-finite or
absurd numbers, and the one final clamp on everything published.

``[correction] factory = "package.module:function"`` names the function that makes the step;
it defaults to the project's own, :data:`DEFAULT_FACTORY`, which picks a correction method by
``[correction] method`` (default ``feedforward``). The function is called as
``function(options, model_path, arm)``: the ``[correction]`` table without ``factory``, the
model path (None: no ``--model``) and the ``[arm]`` parameters. It is imported by name, so the
daemon has no import of any correction package.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from uavarm.config import ArmParams, ConfigError
from uavarm.host.cycle import CorrectionStep, DescribedStep, StepFactory

DEFAULT_FACTORY = "uavarm.host.correct.step:factory"


def load_step_factory(spec: str) -> StepFactory:
    """Import ``package.module:function``.

    Raises
    ------
    ConfigError
        When the module or the function cannot be found.
    """
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ConfigError(f"[correction] factory: expected 'package.module:function', got {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"[correction] factory: cannot import {module_name}: {exc}") from exc
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(f"[correction] factory: {module_name} has no function {attr}")
    return factory  # type: ignore[no-any-return]


def build_step(
    correction: Mapping[str, Any], model_path: str | None, arm: ArmParams | None = None
) -> CorrectionStep:
    """Make the configured step (the project's factory unless ``factory`` names another).

    Raises
    ------
    ConfigError
        An unusable factory, or whatever the factory refuses (bad keys, a broken model).
    """
    spec = correction.get("factory", DEFAULT_FACTORY)
    if not isinstance(spec, str):
        raise ConfigError(f"[correction] factory: expected text, got {spec!r}")
    options = {k: v for k, v in correction.items() if k != "factory"}
    return load_step_factory(spec)(options, model_path, arm if arm is not None else ArmParams())


def describe_step(step: CorrectionStep) -> tuple[str, ...]:
    """Return what a step says it does (a plug-in that says nothing is named by its type)."""
    if isinstance(step, DescribedStep):
        return step.describe()
    return (f"correction step {type(step).__module__}.{type(step).__qualname__}",)
