"""Method ``mirrored`` (thesis section 8.2): the mirrored predicted deviation as a reference offset.

The model predicts the position deviation the arm causes (eq. 53 from the zero state of eq.
54, by default with the selected structures, whose position feedback keeps it bounded); its
mirror image, rotated from H into W, is added to the position reference, read a lead ahead
through WRENCH_PREVIEW. z joins when the model has an altitude axis; an axis whose model has
no position term is left out (its prediction is unbounded). The thesis found this did
not help behind its MPC tracker, which smoothed the small, short offset away.
"""

from __future__ import annotations

from uavarm.host.correct.base import Corrector, RawCorrection
from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import heading_to_world
from uavarm.host.correct.mass import MassState
from uavarm.host.cycle import Snapshot, UavStateEstimate
from uavarm.host.ident.model import AxisModel, DisturbanceModel


class MirroredCorrector(Corrector):
    """Position-reference offset = minus the predicted deviation."""

    method = "mirrored"

    def __init__(self, config: CorrectionConfig, model: DisturbanceModel) -> None:
        super().__init__(config)
        form = config.mirrored_model
        axes = tuple(a for a in ("x", "y", "z") if _has_position_term(model, form, a))
        # An axis model without a position term predicts a deviation that grows without
        # bound under a standing force or torque (the UAV's position loop is not in it):
        # mirrored, that became a 20 cm reference offset. Such axes are left alone.
        dropped = [
            a
            for a in ("x", "y", "z")
            if a not in axes and _axis_model(model, form, a) is not None
        ]
        self._note = (
            f"{', '.join(dropped)}: no position term in the {form} model, not mirrored"
            if dropped
            else ""
        )
        if "x" not in axes and "y" not in axes:
            raise ValueError(
                f"mirrored method needs an x or y model with a position term ({form} form)"
            )
        self._attach_tracker(model, form, axes)
        self.lead_s = (
            config.mirrored_lead_s if config.mirrored_lead_s is not None else config.lead_s
        )

    def _compute(
        self, snapshot: Snapshot, state: UavStateEstimate, mass: MassState
    ) -> RawCorrection:
        tracker = self.tracker
        assert tracker is not None  # set in __init__
        wrench = snapshot.measured
        if wrench is None:
            return RawCorrection(ok=False, note="no wrench")
        tracker.advance(snapshot, state, wrench.as_array())
        horizon, previewed = tracker.horizon(snapshot)
        t_rel = self.lead_s + tracker.time_since_step_s(snapshot.now_us)
        dx = horizon["x"].at("pos", t_rel) if "x" in horizon else 0.0
        dy = horizon["y"].at("pos", t_rel) if "y" in horizon else 0.0
        dz = horizon["z"].at("pos", t_rel) if "z" in horizon else 0.0
        ox, oy = heading_to_world(-dx, -dy, state.yaw_rad)
        held = "" if previewed else "no preview: wrench held"
        note = "; ".join(n for n in (self._note, held) if n)
        return RawCorrection(offset_w_m=(ox, oy, -dz), note=note)


def _axis_model(model: DisturbanceModel, form: str, axis: str) -> AxisModel | None:
    return model.thesis_axis(axis) if form == "thesis" else model.axes.get(axis)


def _has_position_term(model: DisturbanceModel, form: str, axis: str) -> bool:
    m = _axis_model(model, form, axis)
    return m is not None and "pos_err" in m.structure.feedback
