"""Method ``thesis``: Euler-angle adjustment of eq. 55 with the sawtooth of fig. 19.

The identified model predicts the acceleration and yaw deviation the arm causes (eq. 53 from
the zero state of eq. 54, through WRENCH_PREVIEW when there is one); their mirror images are
the corrections. Eq. 55 in this repository's convention (the thesis's θ is pitch, ψ roll, ϕ
yaw)::

    pitch_add = q * ẍ_C,   roll_add = -q * ÿ_C,   yaw_add = ϕ_C,
    ẍ_C = -w(t) ẍ_pred(t + lead),  ÿ_C = -w(t) ÿ_pred(t + lead),  ϕ_C = -ϕ_pred(t + yaw_lead)

Positive pitch tilts the thrust toward +x and positive roll toward -y (z-up B), hence the sign
of the roll term. w is the sawtooth weight: a tooth from 1 to 0 over ``sawtooth_s`` from the
start of every arm motion (:mod:`uavarm.host.correct.sawtooth`). q comes from the
configuration, else from the model file (identified from tilt and acceleration: physically
1/g), else 1/g; the thesis's 1/6.35 can be configured to reproduce its tuning.

The accelerations are read ``lead_s`` ahead (the attitude loop's response time + latency), the
yaw deviation ``yaw_tau_s + latency_s`` ahead: the yaw reference reaches the UAV through the
slower yaw loop. The model is the identification's selected structure of each axis by default
(``thesis_model = "selected"``); the thesis's own forms (eq. 42 shared by x and y, eq. 46) are
``thesis_model = "thesis"``. docs/identification.md says why: on this flight stack eq. 42 cannot
follow the transient an arm torque causes, and predicts a tenth of the acceleration.
"""

from __future__ import annotations

import math

from uavarm.host.correct.base import Corrector, RawCorrection
from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.mass import MassState
from uavarm.host.correct.sawtooth import MotionOnset, Sawtooth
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
        self._onset = MotionOnset()

    def _describe(self) -> str:
        teeth = (
            f"a {self.config.sawtooth_s:g} s tooth per arm motion"
            if self.config.sawtooth_onset == "motion"
            else "teeth from the predicted acceleration"
        )
        return (
            f"eq. 55 with the sawtooth ({teeth}); q = {self.q_rad_per_mps2:.4f} "
            f"({self.q_source}); {self.config.thesis_model} model"
        )

    def _weight(self, snapshot: Snapshot, magnitude: float) -> float:
        """Return the sawtooth weight: a tooth per arm motion, else from the prediction.

        The motions come from the firmware's JOINT_STATE; without one (or with
        ``sawtooth_onset = "prediction"``) the predicted acceleration's ``magnitude`` starts
        the teeth.
        """
        t_s = snapshot.now_us * 1e-6
        if self.config.sawtooth_onset == "motion" and snapshot.joint is not None:
            if self._onset.update(snapshot.joint):
                self.sawtooth.start(t_s)
            return self.sawtooth.weight(t_s)
        return self.sawtooth.step(t_s, magnitude)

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
        since_step_s = tracker.time_since_step_s(snapshot.now_us)
        t_rel = c.lead_s + since_step_s
        acc_x = horizon["x"].at("acc", t_rel) if "x" in horizon else 0.0
        acc_y = horizon["y"].at("acc", t_rel) if "y" in horizon else 0.0
        w = self._weight(snapshot, math.hypot(acc_x, acc_y)) if c.sawtooth else 1.0
        x_c = -w * acc_x
        y_c = -w * acc_y
        q = self.q_rad_per_mps2
        t_yaw = c.yaw_tau_s + c.latency_s + since_step_s
        yaw = -horizon["yaw"].at("ang", t_yaw) if "yaw" in horizon else 0.0
        note = f"q = {q:.4f} ({self.q_source}), sawtooth {w:.2f}"
        if not previewed:
            note += "; no preview: wrench held"
        return RawCorrection(roll_rad=-q * y_c, pitch_rad=q * x_c, yaw_rad=yaw, note=note)
