"""What a flight log holds: per-stream rows, duration and rate, and an events digest (pure)."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from uavarm.host.log.reader import FlightLog, StreamData


@dataclass(frozen=True)
class StreamSummary:
    """One stream's size and timing."""

    name: str
    rows: int
    samples: int  # distinct t_us values (preview has several rows per message)
    duration_s: float
    rate_hz: float
    bad_rows: int
    truncated: bool
    missing: bool


@dataclass(frozen=True)
class EventDigest:
    """Counts per event kind, and the first and last events."""

    counts: tuple[tuple[str, int], ...]
    first: tuple[tuple[int, str, str], ...]
    last: tuple[tuple[int, str, str], ...]


@dataclass(frozen=True)
class LogSummary:
    """A flight log in numbers."""

    path: str
    closed_cleanly: bool
    t0_us: int | None
    duration_s: float
    streams: tuple[StreamSummary, ...]
    events: EventDigest
    problems: tuple[str, ...]


def summarize_stream(data: StreamData) -> StreamSummary:
    """Rows, duration and mean sample rate of one stream."""
    t = data["t_us"]
    rows = len(data)
    samples = int(np.unique(t).size) if rows else 0
    duration_s = float(t.max() - t.min()) * 1e-6 if rows else 0.0
    rate_hz = (samples - 1) / duration_s if samples > 1 and duration_s > 0.0 else 0.0
    return StreamSummary(
        data.name, rows, samples, duration_s, rate_hz, data.bad_rows, data.truncated, data.missing
    )


def summarize(log: FlightLog, keep_events: int = 5) -> LogSummary:
    """Summarise a whole log; ``keep_events`` first and last events are listed."""
    streams = tuple(summarize_stream(s) for s in log.streams.values())
    starts = [int(s["t_us"].min()) for s in log.streams.values() if len(s)]
    ends = [int(s["t_us"].max()) for s in log.streams.values() if len(s)]
    t0 = min(starts) if starts else None
    duration_s = (max(ends) - min(starts)) * 1e-6 if starts else 0.0
    ev = log["events"]
    rows = [
        (int(t), str(k), str(x)) for t, k, x in zip(ev["t_us"], ev["kind"], ev["text"], strict=True)
    ]
    counts = tuple(sorted(Counter(k for _, k, _ in rows).items()))
    digest = EventDigest(
        counts,
        tuple(rows[:keep_events]),
        tuple(rows[keep_events:][-keep_events:]),
    )
    return LogSummary(
        str(log.path), log.closed_cleanly, t0, duration_s, streams, digest, log.problems
    )


def summary_dict(summary: LogSummary) -> dict[str, Any]:
    """Return the summary as JSON-ready data (what ``uavarm log info --json`` prints)."""

    def events(rows: tuple[tuple[int, str, str], ...]) -> list[dict[str, Any]]:
        return [{"t_us": t, "kind": kind, "text": text} for t, kind, text in rows]

    return {
        "path": summary.path,
        "closed_cleanly": summary.closed_cleanly,
        "t0_us": summary.t0_us,
        "duration_s": summary.duration_s,
        "streams": {
            s.name: {k: v for k, v in asdict(s).items() if k != "name"} for s in summary.streams
        },
        "events": {
            "counts": dict(summary.events.counts),
            "first": events(summary.events.first),
            "last": events(summary.events.last),
        },
        "problems": list(summary.problems),
    }


def format_summary(summary: LogSummary) -> str:
    """Render the summary as the text ``uavarm log info`` prints."""
    lines = [
        f"log       {summary.path}",
        f"closed    {'yes' if summary.closed_cleanly else 'NO (writer did not close it)'}",
        f"duration  {summary.duration_s:.3f} s",
        "",
        f"{'stream':<12} {'rows':>8} {'samples':>8} {'duration s':>11} {'rate Hz':>9}  notes",
    ]
    for s in summary.streams:
        notes = []
        if s.missing:
            notes.append("missing")
        if s.bad_rows:
            notes.append(f"{s.bad_rows} bad rows")
        if s.truncated:
            notes.append("last row cut")
        lines.append(
            f"{s.name:<12} {s.rows:>8} {s.samples:>8} {s.duration_s:>11.3f} {s.rate_hz:>9.2f}  "
            + ", ".join(notes)
        )
    lines.append("")
    if summary.events.counts:
        lines.append("events    " + ", ".join(f"{k} x{n}" for k, n in summary.events.counts))
        t0 = summary.t0_us or 0
        for t, kind, text in summary.events.first + summary.events.last:
            lines.append(f"  {(t - t0) * 1e-6:10.3f} s  {kind:<12} {text}")
    else:
        lines.append("events    none")
    if summary.problems:
        lines.append("")
        lines.extend(f"problem   {p}" for p in summary.problems)
    return "\n".join(lines)
