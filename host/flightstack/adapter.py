"""The seam between the daemon and a flight stack."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from uavarm.host.flightstack.types import CorrectionOutput, FlightStackInput


@dataclass
class AdapterStats:
    """Traffic counters of one adapter (mutable: the adapter updates it)."""

    inputs: int = 0
    outputs: int = 0
    send_errors: int = 0
    rejects: dict[str, int] = field(default_factory=dict)
    # What the daemon should log once (a foreign sender, a new peer); it takes them each cycle.
    notices: list[str] = field(default_factory=list)

    def reject(self, reason: str) -> None:
        """Count one dropped input."""
        self.rejects[reason] = self.rejects.get(reason, 0) + 1

    def notice(self, text: str) -> None:
        """Leave a line for the daemon's event log (bounded: the oldest go first)."""
        self.notices.append(text)
        del self.notices[:-32]

    def take_notices(self) -> list[str]:
        """Return the notices and forget them."""
        out = list(self.notices)
        self.notices.clear()
        return out


class FlightStackAdapter(Protocol):
    """A flight stack as the daemon sees it: non-blocking, no threads required."""

    @property
    def name(self) -> str:
        """Short description for logs, e.g. ``udp://127.0.0.1:14650``."""
        ...

    @property
    def stats(self) -> AdapterStats:
        """Traffic counters."""
        ...

    def poll(self, now_us: int) -> FlightStackInput:
        """Take in whatever arrived; return the latest of each input."""
        ...

    def publish(self, out: CorrectionOutput) -> None:
        """Hand one cycle's correction to the flight stack (never blocks)."""
        ...

    def close(self) -> None:
        """Release sockets; idempotent."""
        ...
