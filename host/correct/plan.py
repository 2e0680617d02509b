"""The firmware's plan at any time, also a little in the past (for an arm that lags its plan).

Each WRENCH_PREVIEW covers from about its arrival to some 320 ms ahead. The servos follow the
planned trajectory some tens of milliseconds late, so the wrench the UAV feels at t is the
plan's at t - lag, which may lie before the newest preview's first sample: the previews kept
here answer for it (the newest one that covers the time).
"""

from __future__ import annotations

from collections import deque

from uavarm.host.cycle import WrenchPreview
from uavarm.host.ident.arrays import FloatArray


class PlanHistory:
    """Recent previews; :meth:`at` reads the newest one covering a time."""

    def __init__(self, keep: int = 64) -> None:
        self._previews: deque[WrenchPreview] = deque(maxlen=keep)

    def add(self, preview: WrenchPreview) -> None:
        """Remember a preview (the same one twice, or an older one, is ignored)."""
        if self._previews:
            last = self._previews[-1]
            if preview is last or preview.received_us < last.received_us:
                return
            if preview.t0_us < last.t0_us:  # a replan starting earlier: older ones are void
                self._previews.clear()
        self._previews.append(preview)

    def clear(self) -> None:
        """Forget every preview."""
        self._previews.clear()

    def at(self, t_us: float) -> FloatArray | None:
        """Planned wrench at ``t_us``: the newest covering preview, held past the newest's end.

        None before the oldest preview kept, or when none is kept.
        """
        if not self._previews:
            return None
        newest = self._previews[-1]
        if t_us >= newest.t0_us:
            return newest.at(t_us)
        for p in reversed(self._previews):
            if p.t0_us <= t_us <= p.end_us:
                return p.at(t_us)
        return None
