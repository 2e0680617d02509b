"""Method ``none``: no attitude or reference correction; the mass parameter still updates."""

from __future__ import annotations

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
    """Zero corrections (the baseline of every comparison)."""

    method = "none"
    uses_gate = False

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
        return CorrectionStatus.DISABLED, "compensation off (method none)"
