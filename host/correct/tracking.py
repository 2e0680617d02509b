"""The model side of a correction: the deviation predictor and the residual check.

Both are stepped at the model's sample period from whatever rate the daemon calls at.

Episodes: the deviation predictor starts from zero (eq. 54) and the wrench enters relative to
the baseline the UAV had settled with. Once the arm has been still for ``reset_quiet_s`` the
predictor restarts from the current wrench, so that model error never accumulates across
manoeuvres.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

import numpy as np

from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.gate import QuietBaseline, RunningRms
from uavarm.host.cycle import PREVIEW_HORIZON_S, Snapshot, UavStateEstimate, WrenchPreview
from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.model import DisturbanceModel
from uavarm.host.predict import AxisHorizon, MeasuredSample, OneStepResidual, StreamingPredictor

# More missed steps than this is a gap: start over instead of replaying.
_MAX_CATCH_UP = 5
# The residual counts toward the quiet baseline once the wrench, or the firmware's plan, has
# been still this long (the UAV's answer to the last move has then died down), and the
# baseline remembers this long.
_BASELINE_QUIET_S = 0.5
_BASELINE_TAU_S = 5.0


class QuietDetector:
    """How long the wrench has stayed within a band of its running mean."""

    def __init__(self, force_n: float, torque_nm: float, tau_s: float = 1.0) -> None:
        self.band = np.array([force_n] * 3 + [torque_nm] * 3)
        self.tau_s = tau_s
        self._mean: FloatArray | None = None
        self._quiet_since: float | None = None
        self._last_t: float | None = None

    def update(self, t_s: float, wrench_b: FloatArray) -> float:
        """Add one sample; returns the seconds the wrench has been quiet (0 when moving)."""
        if self._mean is None or self._last_t is None:
            self._mean = wrench_b.copy()
        else:
            alpha = min(1.0, max(t_s - self._last_t, 0.0) / self.tau_s)
            self._mean += alpha * (wrench_b - self._mean)
        self._last_t = t_s
        if bool(np.all(np.abs(wrench_b - self._mean) <= self.band)):
            if self._quiet_since is None:
                self._quiet_since = t_s
            return t_s - self._quiet_since
        self._quiet_since = None
        return 0.0


class ModelTracker:
    """Predictor + residual for one correction method."""

    def __init__(
        self, model: DisturbanceModel, config: CorrectionConfig, thesis: bool, axes: tuple[str, ...]
    ) -> None:
        self.config = config
        self.ts_s = model.ts_s
        self.ts_us = round(model.ts_s * 1e6)
        self.steps = max(2, math.ceil(self._horizon_s() / model.ts_s) + 2)
        self.predictor = StreamingPredictor(model, axes, self.steps, thesis=thesis)
        self.residual = OneStepResidual(model, axes, thesis=thesis)
        self._quiet = QuietDetector(config.quiet_force_n, config.quiet_torque_nm)
        self._next_us: int | None = None
        self.last_step_us = 0
        lead_steps = max(0, round(config.lead_s / model.ts_s))
        self._applied: deque[tuple[float, float]] = deque(
            [(0.0, 0.0)] * (lead_steps + 1), maxlen=lead_steps + 1
        )
        self._torque_eq: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._ratio = {a: RunningRms(config.residual_tau_s) for a in axes}
        self._abs = {a: RunningRms(config.residual_tau_s) for a in axes}
        self._baseline = {
            a: QuietBaseline(_BASELINE_TAU_S, config.residual_baseline_max) for a in axes
        }
        self.ratios: dict[str, float] = {}
        self._still_since_s: float | None = None
        self._flat_cache: tuple[WrenchPreview, FloatArray, bool] | None = None

    def rebaseline(self, wrench_b: FloatArray) -> None:
        """Start the predictor and the residual over from ``wrench_b`` (its running RMS stays).

        For a change of the wrench that moved nothing: the firmware's payload was corrected
        (an estimate adopted, ``m3_kg`` set), so the wrench steps while the UAV, which had
        carried that payload all along, does not answer it.
        """
        self.predictor.reset(wrench_b.tolist())
        self.residual.reset()
        self._quiet = QuietDetector(self.config.quiet_force_n, self.config.quiet_torque_nm)

    def _horizon_s(self) -> float:
        c = self.config
        lead = max(c.lead_s, c.mirrored_lead_s if c.mirrored_lead_s is not None else 0.0)
        return max(lead, PREVIEW_HORIZON_S)

    def record_applied(
        self,
        roll_rad: float,
        pitch_rad: float,
        mass_kg: float,
        torque_eq_b_nm: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Remember the tilt just sent: its thrust acts like a force on the UAV a lead later.

        ``torque_eq_b_nm`` is the torque the attitude loop adds for the offsets that meet the
        arm's torque (the torque feed-forward): it enters with the arm's torque, at once.
        """
        m = mass_kg if math.isfinite(mass_kg) else 0.0
        self._applied.append((m * G_MPS2 * math.tan(pitch_rad), -m * G_MPS2 * math.tan(roll_rad)))
        self._torque_eq = torque_eq_b_nm

    def advance(
        self, snapshot: Snapshot, state: UavStateEstimate, wrench_b: FloatArray
    ) -> None:
        """Run the model steps due by ``snapshot.now_us`` with the latest wrench and state."""
        now = snapshot.now_us
        if self._next_us is None or now - self._next_us > _MAX_CATCH_UP * self.ts_us:
            self.predictor.reset(wrench_b.tolist())
            self.residual.reset()
            self._next_us = now
        if self._plan_still(snapshot):
            if self._still_since_s is None:
                self._still_since_s = now * 1e-6
        else:
            self._still_since_s = None
        while self._next_us <= now:
            still_s = 0.0 if self._still_since_s is None else now * 1e-6 - self._still_since_s
            self._step(self._next_us * 1e-6, state, wrench_b, still_s)
            self.last_step_us = self._next_us
            self._next_us += self.ts_us

    def _plan_still(self, snapshot: Snapshot) -> bool:
        """Tell whether the firmware's plan holds the arm still (a flat, fresh preview).

        The measured wrench is not enough: a UAV shaken by very noisy state estimates shakes
        the arm on its servos, so the wrench never looks quiet although nothing is commanded.
        """
        p = snapshot.preview
        if p is None or snapshot.now_us - p.received_us > self.config.preview_max_age_s * 1e6:
            return False
        # A preview's flatness is worked out once: the same object comes every cycle until the
        # next WRENCH_PREVIEW (keyed by identity, and by the band, which a reset replaces).
        band = self._quiet.band
        cached = self._flat_cache
        if cached is not None and cached[0] is p and cached[1] is band:
            return cached[2]
        flat = bool(np.all(np.abs(p.wrench_b - p.wrench_b[0]) <= band))
        self._flat_cache = (p, band, flat)
        return flat

    def _step(
        self, t_s: float, state: UavStateEstimate, wrench_b: FloatArray, still_s: float = 0.0
    ) -> None:
        c = self.config
        quiet_s = self._quiet.update(t_s, wrench_b)
        if quiet_s >= c.reset_quiet_s:
            self.predictor.reset(wrench_b.tolist())
        self.predictor.update(wrench_b)
        fx_eq, fy_eq = self._applied[0]
        total = wrench_b.copy()
        total[0] += fx_eq
        total[1] += fy_eq
        total[3:6] += self._torque_eq
        r = self.residual.push(
            MeasuredSample(
                state.pos_w_m,
                state.vel_w_mps,
                state.roll_rad,
                state.pitch_rad,
                state.yaw_rad,
                state.ref_pos_w_m,
                state.ref_vel_w_mps,
                state.ref_yaw_rad,
                total,
            )
        )
        if r is None:
            return
        for a, ratio in r.normalised.items():
            base = self._baseline[a]
            if max(quiet_s, still_s) >= _BASELINE_QUIET_S:
                base.add(self.ts_s, ratio)
            floor = c.residual_floor_radps if a == "yaw" else c.residual_floor_mps2
            rel = self._ratio[a].update(t_s, ratio) / (c.residual_ratio_bound * base.factor)
            absolute = self._abs[a].update(t_s, r.residual[a]) / floor
            self.ratios[f"model {a}"] = min(rel, absolute)

    def horizon(self, snapshot: Snapshot) -> tuple[Mapping[str, AxisHorizon], bool]:
        """Predict the deviation over the horizon after the latest step (and: was it previewed?).

        Without a usable preview the latest wrench is held.
        """
        p = snapshot.preview
        future = None
        if p is not None and snapshot.now_us - p.received_us <= self.config.preview_max_age_s * 1e6:
            future = p.resample(self.last_step_us + self.ts_us, self.ts_us, self.steps - 1)
        return self.predictor.horizon(future), future is not None

    def time_since_step_s(self, now_us: int) -> float:
        """Seconds from the latest model step to ``now_us`` (horizon times count from the step)."""
        return (now_us - self.last_step_us) * 1e-6
