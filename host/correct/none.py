"""Methods ``none`` and ``mass_only``: no attitude or reference correction.

``none`` is no compensation at all: no tilt, no yaw, no offset and no mass parameter (NaN:
the flight stack keeps the one it was configured with), the baseline of every comparison.
``mass_only`` adds only the mass parameter of the altitude controller (thesis section 8.4,
:mod:`uavarm.host.correct.mass`): the comparison of the altitude after a pick-up with and
without it.
"""

from __future__ import annotations

from typing import ClassVar

from uavarm.host.correct.base import Corrector, RawCorrection
from uavarm.host.correct.gate import GateState
from uavarm.host.correct.mass import MassState
from uavarm.host.cycle import (
    CorrectionStatus,
    Snapshot,
    UavStateEstimate,
    WrenchSample,
)


class NoneCorrector(Corrector):
    """Zero corrections and no mass parameter (the baseline of every comparison)."""

    method = "none"
    uses_gate = False
    publishes_mass = False
    _what: ClassVar[str] = "compensation off (method none)"

    def _compute(
        self, snapshot: Snapshot, state: UavStateEstimate, mass: MassState
    ) -> RawCorrection:
        return RawCorrection(note="compensation off")

    def _status(
        self,
        source: WrenchSample | None,
        raw: RawCorrection,
        gate: GateState,
        fade: float,
        wrench_age_s: float,
        state_age_s: float,
    ) -> tuple[CorrectionStatus, str]:
        return CorrectionStatus.DISABLED, self._what


class MassOnlyCorrector(NoneCorrector):
    """Zero attitude and reference corrections; the mass parameter follows the payload."""

    method = "mass_only"
    publishes_mass = True
    _what = "attitude compensation off, mass parameter only (method mass_only)"

    def _describe(self) -> str:
        return "no attitude or reference correction; the mass parameter follows the payload"
