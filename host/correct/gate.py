"""Switching corrections off when predictions stop matching measurements.

Two checks feed :class:`ResidualGate`:

- the model's one-step residual per axis (:class:`uavarm.host.predict.OneStepResidual`),
  normalised by its held-out RMS: trips when the running RMS ratio exceeds
  ``residual_ratio_bound`` and the running absolute RMS exceeds the floor;
  the bound scales with the residual the same model leaves while the arm is quiet, or its
  plan still (:class:`QuietBaseline`), so noisier state estimates than the identification
  flights had do not read as model error;
- the WRENCH_PREVIEW check (:class:`PreviewCheck`): the wrench the firmware previewed for
  now, from a preview received at least the lead time ago, against the wrench it measures now.
  Across a payload change it re-baselines instead of counting the change as a contradiction:
  only a preview computed for the payload schedule the wrench was (the same ``payload_rev``:
  a pick-up announced ahead is in it, an estimate adopted since is not) is compared, and not
  within one preview step of the change (a preview interpolates between its samples, the
  wrench steps).

A trip latches the gate off (with the reason) until every check has stayed below 70 % of its
bound for ``residual_recover_s``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uavarm.host.cycle import PayloadInfo, WrenchPreview, WrenchSample


@dataclass(frozen=True)
class GateState:
    """Whether corrections may be on, and why not."""

    on: bool
    reason: str


class RunningRms:
    """Exponentially weighted RMS with time constant ``tau_s``, starting from zero.

    From zero, not from the first value: a single odd sample (the first preview compared was
    computed before the firmware got its parameters, say) must not trip the gate on its own,
    while a lasting error of twice the bound still trips it within a tenth of ``tau_s``.
    """

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.mean_sq = 0.0
        self._last_t: float | None = None

    def update(self, t_s: float, value: float) -> float:
        """Add one value; returns the running RMS."""
        if not math.isfinite(value):
            return math.sqrt(self.mean_sq)
        if self._last_t is not None:
            alpha = min(1.0, max(t_s - self._last_t, 0.0) / self.tau_s)
            self.mean_sq += alpha * (value * value - self.mean_sq)
        self._last_t = t_s
        return math.sqrt(self.mean_sq)


class QuietBaseline:
    """Mean square of the normalised model residual while the arm is quiet, as a bound factor.

    With the arm still, the residual is what the state estimate's noise and the UAV's other
    disturbances leave: nothing the arm model can be blamed for. Its RMS relative to the
    held-out figure (1 for the identification flights' noise) scales the bound, between 1 and
    ``max_factor``, so that a noisier UAV does not switch a correct model off, while an arm
    model that fails during the arm's moves still trips. An expanding mean up to ``tau_s``
    worth of samples, then an exponential one with that time constant.
    """

    def __init__(self, tau_s: float, max_factor: float) -> None:
        self.tau_s = tau_s
        self.max_factor = max_factor
        self.mean_sq = 0.0
        self.count = 0

    def add(self, dt_s: float, value: float) -> None:
        """Add one normalised residual sampled while the arm was quiet."""
        if not math.isfinite(value):
            return
        self.count += 1
        k = max(1.0 / self.count, min(1.0, dt_s / self.tau_s))
        self.mean_sq += k * (value * value - self.mean_sq)

    @property
    def factor(self) -> float:
        """The bound's factor: the quiet RMS, at least 1 and at most ``max_factor``."""
        return min(max(1.0, math.sqrt(self.mean_sq)), self.max_factor)


class ResidualGate:
    """Latching switch-off on residual ratios (each check: value / bound, trips above 1)."""

    def __init__(self, recover_s: float) -> None:
        self.recover_s = recover_s
        self._on = True
        self._reason = ""
        self._calm_since: float | None = None

    def update(self, t_s: float, ratios: Mapping[str, float]) -> GateState:
        """Feed this cycle's ratios (check name -> value / bound)."""
        worst_name, worst = "", 0.0
        for name, r in ratios.items():
            if math.isfinite(r) and r > worst:
                worst_name, worst = name, r
        if self._on:
            if worst > 1.0:
                self._on = False
                self._reason = f"residual bound exceeded: {worst_name} at {worst:.1f}x its bound"
                self._calm_since = None
        elif worst < 0.7:
            if self._calm_since is None:
                self._calm_since = t_s
            if t_s - self._calm_since >= self.recover_s:
                self._on = True
                self._reason = ""
        else:
            self._calm_since = None
        return GateState(self._on, self._reason)


class PreviewCheck:
    """Measured wrench against the value a preview received ``lead_s`` earlier promised.

    A standing offset between plan and measurement (the servos sag under the arm's weight, the
    arm model's masses are a little off) says nothing against the plan's course, which is
    what the corrections take from it: offsets are learnt over ``offset_tau_s`` and the check
    scores what is left. Only an offset that stays within ``bounds`` (force N, torque N m) is
    learnt, so a sudden contradiction (the arm blocked) keeps counting until it goes away.
    """

    def __init__(
        self,
        lead_s: float,
        tau_s: float,
        keep: int = 16,
        offset_tau_s: float | None = None,
        bounds: tuple[float, float] = (math.inf, math.inf),
    ) -> None:
        self.lead_us = int(lead_s * 1e6)
        self._previews: deque[WrenchPreview] = deque(maxlen=keep)
        self._force = RunningRms(tau_s)
        self._torque = RunningRms(tau_s)
        self.force_rms_n = 0.0
        self.torque_rms_nm = 0.0
        self.offset_tau_s = offset_tau_s
        self.bounds = bounds
        self.offset = np.zeros(6)
        self._offset_t_us: int | None = None
        # Host times of payload changes (announced ahead, or seen taking effect), the newest
        # last, and the payload changes count of the last wrench compared.
        self.changes_us: deque[int] = deque(maxlen=8)
        self._changes_seen: int | None = None
        self.skipped_near_change = 0

    def _learn(self, t_us: int, err: np.ndarray) -> None:
        tau = self.offset_tau_s
        if tau is None:
            return
        dt = 0.0 if self._offset_t_us is None else max(t_us - self._offset_t_us, 0) * 1e-6
        self._offset_t_us = t_us
        a = min(1.0, dt / tau)
        for part, bound in ((slice(0, 3), self.bounds[0]), (slice(3, 6), self.bounds[1])):
            if float(np.linalg.norm(err[part])) < bound:
                self.offset[part] += a * err[part]

    def add(self, preview: WrenchPreview | None) -> None:
        """Remember a preview (the same object twice is kept once)."""
        if preview is not None and (not self._previews or self._previews[-1] is not preview):
            self._previews.append(preview)

    def _note_change(self, t_us: int | None) -> None:
        if t_us is not None and t_us not in self.changes_us:
            self.changes_us.append(t_us)

    def _near_change(self, t_us: int) -> bool:
        step = self._previews[-1].step_us if self._previews else 10_000
        return any(abs(t_us - c) <= step for c in self.changes_us)

    def update(self, measured: WrenchSample, payload: PayloadInfo | None = None) -> bool:
        """Compare; returns False when no old-enough preview of the same payload covers it.

        ``payload`` (the latest PAYLOAD) names the changes ahead and the latest one; a change
        of ``measured.payload.changes`` is noted at the sample's time when PAYLOAD has not
        named it (yet).
        """
        t = measured.t_us
        if payload is not None:
            self._note_change(payload.next_event_us if payload.events_pending else None)
            self._note_change(payload.last_change_us)
        mp = measured.payload
        if mp is not None:
            changed = self._changes_seen is not None and mp.changes != self._changes_seen
            if changed and (not self.changes_us or abs(self.changes_us[-1] - t) > 100_000):
                self._note_change(t)
            self._changes_seen = mp.changes
        if self._near_change(t):
            self.skipped_near_change += 1
            return False
        rev = mp.rev if mp is not None else None
        for p in reversed(self._previews):
            if rev is not None and p.payload_rev is not None and p.payload_rev != rev:
                continue  # computed for another payload schedule
            if p.received_us <= t - self.lead_us and p.covers(t):
                err = measured.as_array() - p.at(t) - self.offset
                self._learn(t, err)
                ts = t * 1e-6
                self.force_rms_n = self._force.update(ts, float(np.linalg.norm(err[:3])))
                self.torque_rms_nm = self._torque.update(ts, float(np.linalg.norm(err[3:])))
                return True
        return False
