"""Link statistics: a frozen snapshot, and the rolling round-trip window behind it."""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from uavarm.protocol.framing import DecoderStats

REJECT_REASONS = (
    "oversize",
    "too_short",
    "bad_crc",
    "wrong_version",
    "unknown_id",
    "bad_length",
    "cobs_error",
)


@dataclass(frozen=True)
class RttPercentiles:
    """Round-trip times in µs over the recent window (heartbeats and commands)."""

    samples: int
    p50_us: float
    p90_us: float
    p99_us: float
    max_us: float


class RttWindow:
    """The last ``size`` round-trip times."""

    def __init__(self, size: int = 1000) -> None:
        self._values: deque[int] = deque(maxlen=size)

    def add(self, rtt_us: int) -> None:
        """Add one round trip."""
        self._values.append(rtt_us)

    def percentiles(self) -> RttPercentiles | None:
        """Return the percentiles, or None before any sample."""
        if not self._values:
            return None
        v = np.fromiter(self._values, dtype=np.float64)
        p50, p90, p99 = np.percentile(v, (50.0, 90.0, 99.0))
        return RttPercentiles(v.size, float(p50), float(p90), float(p99), float(v.max()))


def add_decoder_stats(a: Mapping[str, int], b: DecoderStats) -> dict[str, int]:
    """Sum decoder counters across connections (a new connection gets a fresh decoder)."""
    out = dict(a)
    for name in (*REJECT_REASONS, "frames_ok", "resyncs", "bytes_in"):
        out[name] = out.get(name, 0) + int(getattr(b, name))
    return out


@dataclass(frozen=True)
class LinkStats:
    """Everything counted by one :class:`~uavarm.host.link.session.Link`, kept across reconnects."""

    state: str
    port: str | None
    frames_in: int
    frames_out: int
    bytes_in: int
    bytes_out: int
    rejects: Mapping[str, int]  # per decoder reject reason
    resyncs: int
    ignored_frames: int  # valid frames that made no sense now (telemetry before the handshake)
    commands: int
    retries: int  # copies resent: after a timeout, or at once (fast_resends)
    acks: int
    nacks: int
    nack_codes: Mapping[str, int]
    command_timeouts: int
    commands_lost: int
    late_answers: int
    heartbeats: int
    time_sync_samples: int
    time_sync_rejected: int
    handshakes: int
    reconnects: int  # the link came up again after having been up
    link_downs: int
    reboots: int  # firmware restarts detected
    open_failures: int
    tx_dropped_bytes: int
    rtt: RttPercentiles | None
    clock_offset_us: float | None  # host - firmware
    clock_drift_ppm: float | None
    clock_uncertainty_us: float | None
    last_rx_age_us: int | None
    down_reasons: Mapping[str, int] = field(default_factory=dict)
    # Copies resent at once because the firmware answered a frame written after them.
    fast_resends: int = 0

    @property
    def rejected(self) -> int:
        """All frames the decoder dropped."""
        return sum(self.rejects.values())
