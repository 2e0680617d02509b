"""Method ``thesis``: Euler-angle adjustment of eq. 55 with the sawtooth of fig. 19.

The identified model (by default the thesis's own forms: eq. 42 shared by x and y, eq. 46)
predicts the acceleration and yaw deviation the arm causes; their mirror images are the
corrections. Eq. 55 in this repository's convention (the thesis's θ is pitch, ψ roll, ϕ yaw)::

    pitch_add = q * ẍ_C,   roll_add = -q * ÿ_C,   yaw_add = ϕ_C,
    ẍ_C = -w(t) ẍ_pred(t + lead),  ÿ_C = -w(t) ÿ_pred(t + lead),  ϕ_C = -ϕ_pred(t + lead)

Positive pitch tilts the thrust toward +x and positive roll toward -y (z-up B), hence the sign
of the roll term. w is the sawtooth weight. q comes from the configuration, else from the model
file (identified from tilt and acceleration: physically 1/g), else 1/g; the thesis's 1/6.35 can
be configured to reproduce its tuning. The prediction is read a lead ahead (attitude time
constant + latency), through WRENCH_PREVIEW when there is one.
"""

from __future__ import annotations

import math

from uavarm.host.correct.base import Corrector, RawCorrection
from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.mass import MassState
from uavarm.host.correct.sawtooth import Sawtooth
from uavarm.host.cycle import Snapshot, UavStateEstimate
from uavarm.host.ident.model import DisturbanceModel
from uavarm.host.ident.modelfile import Q_RANGE_RAD_PER_MPS2


def choose_q(config: CorrectionConfig, model: DisturbanceModel) -> tuple[float, str]:
    """Return the q of eq. 55 and where it came from.

    Raises
    ------
    ValueError
        For a configured q outside the physical band the model file's q must be in too
        (:data:`uavarm.host.ident.modelfile.Q_RANGE_RAD_PER_MPS2`).
    """
    if config.q_rad_per_mps2 is not None:
        lo, hi = Q_RANGE_RAD_PER_MPS2
        q = config.q_rad_per_mps2
        if not lo <= q <= hi:
            raise ValueError(
                f"correction q_rad_per_mps2 = {q:g} is outside {lo:.4f} .. {hi:.4f} rad per "
                "m/s^2 (q = 1/(T/m), about 1/g = 0.102 hovering)"
            )
        return q, "configured"
    if model.q is not None and model.q.q_rad_per_mps2 > 0.0:
        return model.q.q_rad_per_mps2, "identified"
    return 1.0 / G_MPS2, "1/g (no identified q)"


class ThesisCorrector(Corrector):
    """Eq. 55 with the sawtooth weighting."""

    method = "thesis"

    def __init__(self, config: CorrectionConfig, model: DisturbanceModel) -> None:
        super().__init__(config)
        self._attach_tracker(model, config.thesis_model, ("x", "y", "yaw"))
        self.q_rad_per_mps2, self.q_source = choose_q(config, model)
        self.sawtooth = Sawtooth(
            config.sawtooth_s, config.sawtooth_trigger_mps2, config.sawtooth_rearm_s
        )

    def _describe(self) -> str:
        return f"eq. 55 with the sawtooth; q = {self.q_rad_per_mps2:.4f} ({self.q_source})"

    def _compute(
        self, snapshot: Snapshot, state: UavStateEstimate, mass: MassState
    ) -> RawCorrection:
        c = self.config
        tracker = self.tracker
        assert tracker is not None  # set in __init__
        wrench = snapshot.measured
        if wrench is None:
            return RawCorrection(ok=False, note="no wrench")
        tracker.advance(snapshot, state, wrench.as_array())
        horizon, previewed = tracker.horizon(snapshot)
        t_rel = c.lead_s + tracker.time_since_step_s(snapshot.now_us)
        acc_x = horizon["x"].at("acc", t_rel) if "x" in horizon else 0.0
        acc_y = horizon["y"].at("acc", t_rel) if "y" in horizon else 0.0
        w = (
            self.sawtooth.step(snapshot.now_us * 1e-6, math.hypot(acc_x, acc_y))
            if c.sawtooth
            else 1.0
        )
        x_c = -w * acc_x
        y_c = -w * acc_y
        q = self.q_rad_per_mps2
        yaw = -horizon["yaw"].at("ang", t_rel) if "yaw" in horizon else 0.0
        note = f"q = {q:.4f} ({self.q_source}), sawtooth {w:.2f}"
        if not previewed:
            note += "; no preview: wrench held"
        return RawCorrection(roll_rad=-q * y_c, pitch_rad=q * x_c, yaw_rad=yaw, note=note)
