"""Choosing a correction method by name."""

from __future__ import annotations

from uavarm.config import ArmParams
from uavarm.host.correct.base import Corrector
from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.feedforward import FeedforwardCorrector
from uavarm.host.correct.mirrored import MirroredCorrector
from uavarm.host.correct.none import MassOnlyCorrector, NoneCorrector
from uavarm.host.correct.oracle import OracleCorrector
from uavarm.host.correct.thesis import ThesisCorrector
from uavarm.host.ident.model import DisturbanceModel

METHODS = ("none", "mass_only", "thesis", "feedforward", "mirrored", "oracle")
NEEDS_MODEL = ("thesis", "mirrored")


def make_corrector(
    method: str,
    config: CorrectionConfig | None = None,
    model: DisturbanceModel | None = None,
    arm: ArmParams | None = None,
) -> Corrector:
    """Build the corrector of ``method``; ``arm`` fills masses the config leaves open.

    Raises
    ------
    ValueError
        For an unknown method, or a model-based method without a model.
    """
    cfg = (config or CorrectionConfig()).with_arm(arm or ArmParams())
    if method not in METHODS:
        raise ValueError(f"unknown correction method {method!r}; methods: {', '.join(METHODS)}")
    if method in NEEDS_MODEL and model is None:
        raise ValueError(f"correction method {method} needs an identified model (uavarm identify)")
    if method == "none":
        return NoneCorrector(cfg)
    if method == "mass_only":
        return MassOnlyCorrector(cfg)
    if method == "feedforward":
        return FeedforwardCorrector(cfg, model)
    if method == "oracle":
        return OracleCorrector(cfg, model)
    assert model is not None
    if method == "thesis":
        return ThesisCorrector(cfg, model)
    return MirroredCorrector(cfg, model)
