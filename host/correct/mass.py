"""The mass parameter of the altitude controller (thesis section 8.4).

The thesis fixed a long altitude settling after attaching the arm by setting the controller's
mass parameter right. Here it follows the payload: from the configuration (UAV + arm + the
payload the daemon is told about), and/or estimated from the measured static vertical force of
the arm (-F_z / g while the arm is still, since the firmware's F_z holds the arm's weight). The
parameter moves only for changes above ``mass_min_change_kg`` and at most at
``mass_rate_kg_s`` so that the thrust never steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.shaping import RateLimiter
from uavarm.host.cycle import Snapshot


@dataclass(frozen=True)
class MassState:
    """The mass parameter now, what it moves toward, and where that came from."""

    mass_kg: float  # NaN: unknown (the flight stack keeps its own)
    target_kg: float
    source: str  # "config", "estimate" or "unknown"
    arm_estimate_kg: float  # NaN until the arm has been still once


class StaticForceEstimator:
    """Mean vertical force over stretches where it stays within a band of its running mean."""

    def __init__(self, static_s: float, band_n: float) -> None:
        self.static_s = static_s
        self.band_n = band_n
        self._mean = math.nan
        self._still_since: float | None = None
        self._still_sum = 0.0
        self._still_n = 0
        self._last_t: float | None = None
        self.estimate_n = math.nan

    def update(self, t_s: float, fz_n: float) -> float:
        """Add one sample; returns the latest static estimate (NaN while none)."""
        if not math.isfinite(fz_n):
            return self.estimate_n
        dt = 0.0 if self._last_t is None else max(t_s - self._last_t, 0.0)
        self._last_t = t_s
        if math.isnan(self._mean):
            self._mean = fz_n
        alpha = min(1.0, dt / (self.static_s / 3.0)) if dt > 0.0 else 0.0
        self._mean += alpha * (fz_n - self._mean)
        if abs(fz_n - self._mean) <= self.band_n:
            if self._still_since is None:
                self._still_since = t_s
                self._still_sum = 0.0
                self._still_n = 0
            self._still_sum += fz_n
            self._still_n += 1
            if t_s - self._still_since >= self.static_s:
                self.estimate_n = self._still_sum / self._still_n
        else:
            self._still_since = None
        return self.estimate_n


class MassUpdater:
    """Mass parameter from configuration and/or the static arm force."""

    def __init__(self, config: CorrectionConfig) -> None:
        self.config = config
        self._static = StaticForceEstimator(config.mass_static_s, config.mass_static_force_n)
        self._limiter = RateLimiter(config.mass_rate_kg_s)
        self._target = math.nan
        self._last_t: float | None = None

    def _config_mass(self, payload_kg: float | None) -> float:
        c = self.config
        payload = payload_kg if payload_kg is not None else c.payload_kg
        return c.uav_mass_kg + c.arm_mass_kg + payload

    def update(self, snapshot: Snapshot) -> MassState:
        """Advance to ``snapshot.now_us``."""
        c = self.config
        t_s = snapshot.now_us * 1e-6
        fz = snapshot.measured.force_b_n[2] if snapshot.measured is not None else math.nan
        static_fz = self._static.update(t_s, fz)
        arm_est = -static_fz / G_MPS2 if math.isfinite(static_fz) else math.nan
        from_config = self._config_mass(snapshot.payload_kg)
        from_estimate = c.uav_mass_kg + arm_est
        if c.mass_source == "config" or (
            c.mass_source == "config+estimate" and not math.isfinite(from_estimate)
        ):
            candidate, source = from_config, "config"
        else:
            candidate, source = from_estimate, "estimate"
        if not math.isfinite(candidate):
            return MassState(math.nan, math.nan, "unknown", arm_est)
        if not math.isfinite(self._target):
            self._target = candidate
            self._limiter.value = candidate  # first value: no ramp from zero
        elif abs(candidate - self._target) > c.mass_min_change_kg:
            self._target = candidate
        dt = 0.0 if self._last_t is None else t_s - self._last_t
        self._last_t = t_s
        mass = self._limiter.step(self._target, dt)
        return MassState(mass, self._target, source, arm_est)
