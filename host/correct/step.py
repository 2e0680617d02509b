"""The project's correction-step factory: a correction method from the daemon's ``[correction]``.

The daemon's ``[correction] factory`` key defaults to ``"uavarm.host.correct.step:factory"``
(it names it as text and imports it; the daemon has no import of this package). The table's
``method`` key picks the method (default ``feedforward``); every other key is a
:class:`~uavarm.host.correct.config.CorrectionConfig` field. A corrector is its own correction
step: it takes the cycle's :class:`~uavarm.host.cycle.Snapshot` and answers a
:class:`~uavarm.host.cycle.Correction`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uavarm.config import ArmParams, ConfigError
from uavarm.host.correct.base import Corrector
from uavarm.host.correct.config import correction_config_from_table
from uavarm.host.correct.factory import METHODS, make_corrector
from uavarm.host.ident.model import DisturbanceModel
from uavarm.host.ident.modelfile import load_model

DEFAULT_METHOD = "feedforward"
SIMULATOR_ONLY = ("oracle",)


def build_corrector(
    method: str,
    options: Mapping[str, Any],
    model_path: str | Path | None,
    arm: ArmParams | None = None,
) -> Corrector:
    """Make the corrector of ``method`` from ``[correction]`` keys and a model file.

    A model file given is read and checked whatever the method, so that a broken one is
    refused at start even by a method that would not use it.

    Raises
    ------
    ConfigError
        A bad key or value, an unknown method, a missing, empty, truncated or invalid model
        file, or a model-based method without a model (one line each).
    """
    try:
        config = correction_config_from_table(options)
    except ValueError as exc:
        text = str(exc).removeprefix("correction: ").removeprefix("correction.")
        raise ConfigError(f"[correction] {text}") from exc
    model: DisturbanceModel | None = None
    if model_path is not None:
        try:
            model = load_model(model_path)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"model {exc}") from exc
    try:
        return make_corrector(method, config, model, arm)
    except ValueError as exc:
        raise ConfigError(f"[correction] {str(exc).removeprefix('correction ')}") from exc


def factory(
    options: Mapping[str, Any], model_path: str | None, arm: ArmParams | None = None
) -> Corrector:
    """Build the daemon's correction step: ``method`` (default feedforward) and its settings.

    ``oracle`` is refused: it needs the simulator's ground truth.

    Raises
    ------
    ConfigError
        As :func:`build_corrector`, and for a ``method`` that is not text or is simulator-only.
    """
    table = dict(options)
    method = table.pop("method", DEFAULT_METHOD)
    if not isinstance(method, str):
        raise ConfigError(f"[correction] method: expected text, got {method!r}")
    if method in SIMULATOR_ONLY:
        usable = ", ".join(m for m in METHODS if m not in SIMULATOR_ONLY)
        raise ConfigError(
            f"[correction] method {method!r} exists only in the simulator "
            f"(uavarm sim --compensation {method}); methods: {usable}"
        )
    return build_corrector(method, table, model_path, arm)
