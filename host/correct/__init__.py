"""Corrections of the UAV's attitude reference (thesis section 8) and its mass parameter.

Every method is a small class with the same interface, ``step(snapshot) -> Correction`` (the
shared types of :mod:`uavarm.host.cycle`; a corrector is also callable, so it is the daemon's
correction step as it is), called once per 100 Hz cycle: ``none``, ``thesis`` (eq. 55 +
sawtooth), ``feedforward`` (tilt and yaw cancelling the arm's wrench through WRENCH_PREVIEW),
``mirrored`` (section 8.2) and ``oracle`` (simulator only). :mod:`.step` is the daemon's
factory (``[correction] method = ...``).
"""

from uavarm.host.correct.base import Corrector, RawCorrection
from uavarm.host.correct.config import CorrectionConfig, correction_config_from_table
from uavarm.host.correct.factory import METHODS, NEEDS_MODEL, make_corrector
from uavarm.host.correct.feedforward import (
    FeedforwardCorrector,
    YawInversion,
    yaw_gain_from_model,
    yaw_inversion,
)
from uavarm.host.correct.frames import G_MPS2, tilt_for_force
from uavarm.host.correct.mirrored import MirroredCorrector
from uavarm.host.correct.none import NoneCorrector
from uavarm.host.correct.oracle import OracleCorrector
from uavarm.host.correct.sawtooth import Sawtooth, sawtooth_weight
from uavarm.host.correct.step import build_corrector, factory
from uavarm.host.correct.thesis import ThesisCorrector

__all__ = [
    "G_MPS2",
    "METHODS",
    "NEEDS_MODEL",
    "CorrectionConfig",
    "Corrector",
    "FeedforwardCorrector",
    "MirroredCorrector",
    "NoneCorrector",
    "OracleCorrector",
    "RawCorrection",
    "Sawtooth",
    "ThesisCorrector",
    "YawInversion",
    "build_corrector",
    "correction_config_from_table",
    "factory",
    "make_corrector",
    "sawtooth_weight",
    "tilt_for_force",
    "yaw_gain_from_model",
    "yaw_inversion",
]
