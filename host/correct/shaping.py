"""Clamping, rate limiting and staleness fading of a correction (pure helpers, tiny state).

Every helper is finite-or-zero: a NaN or an infinity in is never a NaN, an infinity or a limit
out (Python's ``min(limit, nan)`` is ``limit``, so a plain ``max(-limit, min(limit, x))`` would
turn a NaN into a full-scale correction). These are the methods' shaping; the safety limit is
the daemon shell's final clamp (``host/daemon/loop.py``).
"""

from __future__ import annotations

import math


def staleness_fade(age_s: float, fade_start_s: float, stale_after_s: float) -> float:
    """Return the output scale for telemetry ``age_s`` old.

    1 up to ``fade_start_s``, falling linearly to 0 at ``stale_after_s`` and beyond; 0 for an
    age that is not a number.
    """
    if not math.isfinite(age_s) or age_s >= stale_after_s:
        return 0.0
    if age_s <= fade_start_s:
        return 1.0
    return (stale_after_s - age_s) / (stale_after_s - fade_start_s)


def clamp_tilt(roll_rad: float, pitch_rad: float, max_tilt_rad: float) -> tuple[float, float]:
    """Scale (roll, pitch) so that their magnitude is at most ``max_tilt_rad``.

    The direction is kept. A pair with a NaN or an infinity in it has no direction to keep:
    it gives (0, 0).
    """
    if not (math.isfinite(roll_rad) and math.isfinite(pitch_rad)):
        return 0.0, 0.0
    mag = math.hypot(roll_rad, pitch_rad)
    if mag <= max_tilt_rad:
        return roll_rad, pitch_rad
    k = max_tilt_rad / mag
    return roll_rad * k, pitch_rad * k


def clamp(x: float, limit: float) -> float:
    """Limit ``x`` to ``[-limit, limit]``; a NaN gives 0 (an infinity the limit of its sign)."""
    if math.isnan(x):
        return 0.0
    return max(-limit, min(limit, x))


class RateLimiter:
    """Moves toward a target by at most ``rate * dt`` per step.

    A target that is not finite counts as 0 (the output ramps down, never toward a limit), and
    a time step that is not finite moves nothing.
    """

    def __init__(self, rate_per_s: float) -> None:
        self.rate_per_s = rate_per_s
        self.value = 0.0

    def step(self, target: float, dt_s: float) -> float:
        """Advance by ``dt_s``; returns the new value."""
        if not math.isfinite(target):
            target = 0.0
        if not math.isfinite(self.value):
            self.value = 0.0
        span = self.rate_per_s * dt_s if math.isfinite(dt_s) and dt_s > 0.0 else 0.0
        self.value += max(-span, min(span, target - self.value))
        return self.value

    def reset(self) -> None:
        """Back to zero."""
        self.value = 0.0
