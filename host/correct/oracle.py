"""Method ``oracle`` (SIMULATOR ONLY): feed-forward from the simulator's TRUE wrench.

The same tilt and torque offsets as ``feedforward``, but from the ground-truth wrench that only
the simulator can supply (``Snapshot.true_wrench``): the firmware's plan ahead is
anchored on the truth instead of on the measured wrench (no measurement delay or noise), or a
true future (``true_preview``) is used when one is given. It shows what cancelling the arm's
true wrench through the adder achieves; no residual gate (there is nothing to distrust). It is
not a bound in yaw: the true wrench has the arm's reaction to the UAV's own roll and pitch only
as it happens, while ``feedforward`` predicts it from the attitude command
(host/correct/coupling.py). Every output carries ``oracle=True``.
"""

from __future__ import annotations

from dataclasses import replace

from uavarm.host.correct.base import RawCorrection
from uavarm.host.correct.feedforward import FeedforwardCorrector
from uavarm.host.correct.mass import MassState
from uavarm.host.cycle import Snapshot, UavStateEstimate, WrenchPreview, WrenchSample


class OracleCorrector(FeedforwardCorrector):
    """Feed-forward from ground truth (simulator only)."""

    method = "oracle"
    oracle = True
    uses_gate = False

    def _wrench(self, snapshot: Snapshot) -> WrenchSample | None:
        return snapshot.true_wrench

    def _preview(self, snapshot: Snapshot) -> WrenchPreview | None:
        # A true future when the simulator has one; else the plan, anchored on the truth.
        return snapshot.true_preview if snapshot.true_preview is not None else snapshot.preview

    def _level_model(self, snapshot: Snapshot, from_preview: bool) -> bool:
        # The truth already has every term; only the firmware's plan (no true future) lacks one.
        return from_preview and snapshot.true_preview is None

    def _describe(self) -> str:
        return f"SIMULATOR GROUND TRUTH (oracle); {super()._describe()}"

    def _compute(
        self, snapshot: Snapshot, state: UavStateEstimate, mass: MassState
    ) -> RawCorrection:
        if snapshot.true_wrench is None:
            return RawCorrection(ok=False, note="oracle needs the simulator's true wrench")
        raw = super()._compute(snapshot, state, mass)
        note = "; ".join(n for n in ("simulator ground truth (oracle)", raw.note) if n)
        return replace(raw, note=note)
