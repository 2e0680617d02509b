"""Flight logs to identification data: aligned numpy arrays on a uniform time grid.

The imperative part (reading the directory) is :func:`load_dataset`; everything after the read
is pure. A log is read with the flight-log reader of ``uavarm.host.log``; the UAV state and the
arm wrench (measured by default) are cleaned (non-finite rows and rows that go back in time are
dropped and counted), cut at gaps, and linearly interpolated onto ``t = k * ts`` inside the
intervals where both streams have data. Each such interval is a :class:`Segment`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.errors import LogDataError
from uavarm.host.log import FlightLog, LogReadError, StreamData, read_log
from uavarm.host.log.schema import WRENCH_SOURCE_MEASURED, WRENCH_SOURCE_PLANNED

_XYZ = ("x", "y", "z")
STATE_POS = tuple(f"pos_w_m_{a}" for a in _XYZ)
STATE_VEL = tuple(f"vel_w_mps_{a}" for a in _XYZ)
STATE_ATT = ("roll_rad", "pitch_rad", "yaw_rad")
STATE_REF_POS = tuple(f"ref_pos_w_m_{a}" for a in _XYZ)
STATE_REF_VEL = tuple(f"ref_vel_w_mps_{a}" for a in _XYZ)
STATE_COLUMNS = (*STATE_POS, *STATE_VEL, *STATE_ATT, *STATE_REF_POS, "ref_yaw_rad", *STATE_REF_VEL)
WRENCH_COLUMNS = (
    *(f"force_b_n_{a}" for a in _XYZ),
    *(f"torque_b_nm_{a}" for a in _XYZ),
)
# Files whose bytes identify the data a model came from.
HASHED_FILES = ("meta.json", "uav_state.csv", "wrench.csv")


@dataclass(frozen=True)
class Segment:
    """One gap-free stretch of a flight on the uniform grid (``n`` samples, ``ts`` apart).

    World frame W is ENU (z up), body frame B is x forward, y left, z up. Angles are unwrapped
    (continuous) so that derivatives are meaningful; ``t_s`` counts from the log's first UAV
    state sample.
    """

    t_s: FloatArray  # (n,)
    pos_w_m: FloatArray  # (n, 3)
    vel_w_mps: FloatArray  # (n, 3)
    att_rad: FloatArray  # (n, 3): roll, pitch, yaw (yaw unwrapped)
    ref_pos_w_m: FloatArray  # (n, 3)
    ref_vel_w_mps: FloatArray  # (n, 3)
    ref_yaw_rad: FloatArray  # (n,) unwrapped
    wrench_b: FloatArray  # (n, 6): force_b_n xyz, torque_b_nm xyz (arm on UAV, about B's origin)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class LogSource:
    """Where a dataset's samples came from: enough to find and verify the log later."""

    path: str
    sha256: str
    samples: int
    duration_s: float
    segments: int
    flight: Mapping[str, Any]
    notes: tuple[str, ...]


@dataclass(frozen=True)
class IdentDataset:
    """Segments of one or more logs on the same grid."""

    ts_s: float
    wrench_source: str
    segments: tuple[Segment, ...]
    sources: tuple[LogSource, ...]

    @property
    def samples(self) -> int:
        """Total samples over all segments."""
        return sum(s.n for s in self.segments)


@dataclass(frozen=True)
class LoadOptions:
    """How logs are cleaned and resampled."""

    ts_s: float = 0.01
    wrench_source: str = "measured"  # or "planned"
    min_samples: int = 500
    max_gap_s: float = 0.1
    max_bad_fraction: float = 0.02
    # Excitation: some horizontal arm force or yaw torque must vary at least this much.
    min_force_std_n: float = 0.02
    min_torque_std_nm: float = 0.002


def content_hash(directory: Path) -> str:
    """SHA-256 over the names and bytes of the files identification reads."""
    h = hashlib.sha256()
    for name in HASHED_FILES:
        path = directory / name
        h.update(name.encode())
        h.update(b"\0")
        if path.exists():
            h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


@dataclass(frozen=True)
class _Cleaned:
    t_s: FloatArray
    values: FloatArray
    dropped_nonfinite: int
    dropped_backwards: int


def _clean(t_us: FloatArray, values: FloatArray) -> _Cleaned:
    """Drop rows with a non-finite value and rows whose time does not increase."""
    finite = np.isfinite(values).all(axis=1) & np.isfinite(t_us)
    t = t_us[finite]
    v = values[finite]
    # Keep a row only if its time is past every earlier kept time (clock steps backwards).
    keep = np.ones(t.shape[0], dtype=bool)
    if t.shape[0] > 1:
        running_max = np.maximum.accumulate(t)
        keep[1:] = t[1:] > running_max[:-1]
    return _Cleaned(
        t[keep] * 1e-6,
        v[keep],
        int((~finite).sum()),
        int((~keep).sum()),
    )


def _intervals(t_s: FloatArray, max_gap_s: float) -> list[tuple[float, float]]:
    """Spans of ``t_s`` without a gap longer than ``max_gap_s``."""
    if t_s.shape[0] < 2:
        return []
    breaks = np.flatnonzero(np.diff(t_s) > max_gap_s)
    starts = np.concatenate(([0], breaks + 1))
    ends = np.concatenate((breaks, [t_s.shape[0] - 1]))
    return [(float(t_s[a]), float(t_s[b])) for a, b in zip(starts, ends, strict=True) if b > a]


def _intersect(
    a: list[tuple[float, float]], b: list[tuple[float, float]]
) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for a0, a1 in a:
        for b0, b1 in b:
            lo, hi = max(a0, b0), min(a1, b1)
            if hi > lo:
                out.append((lo, hi))
    return sorted(out)


def _interp_columns(t_grid: FloatArray, t_s: FloatArray, values: FloatArray) -> FloatArray:
    return np.column_stack(
        [np.interp(t_grid, t_s, values[:, j]) for j in range(values.shape[1])]
    ).reshape(t_grid.shape[0], values.shape[1])


def _require(stream: StreamData, columns: Sequence[str], where: str) -> FloatArray:
    if stream.missing:
        raise LogDataError(f"{where}: missing file {stream.name}.csv")
    missing = [c for c in columns if c not in stream.columns]
    if missing:
        raise LogDataError(f"{where}: {stream.name}.csv lacks column(s) {', '.join(missing)}")
    return stream.matrix(*columns)


def segments_from_log(log: FlightLog, options: LoadOptions) -> tuple[list[Segment], list[str]]:
    """Cut one read log into resampled segments; returns them and the notes (counted problems).

    Raises
    ------
    LogDataError
        On a missing stream or column, too many bad rows, too few samples, or no excitation.
    """
    where = str(log.path)
    notes = list(log.problems)
    state = log["uav_state"]
    wrench = log["wrench"]
    state_values = _require(state, STATE_COLUMNS, where)
    wrench_all = _require(wrench, ("source", *WRENCH_COLUMNS), where)
    if options.wrench_source not in ("measured", "planned"):
        raise ValueError(
            f"wrench_source must be 'measured' or 'planned', not {options.wrench_source}"
        )
    code = WRENCH_SOURCE_MEASURED if options.wrench_source == "measured" else WRENCH_SOURCE_PLANNED
    rows = wrench_all[:, 0] == code
    wrench_values = wrench_all[rows, 1:]
    if state_values.shape[0] == 0:
        raise LogDataError(f"{where}: uav_state.csv holds no rows")
    if wrench_values.shape[0] == 0:
        raise LogDataError(f"{where}: wrench.csv holds no {options.wrench_source} rows")

    t0_us = float(state["t_us"][0])
    cleaned: dict[str, _Cleaned] = {}
    for name, t_us, values in (
        ("uav_state", state["t_us"].astype(np.float64) - t0_us, state_values),
        ("wrench", wrench["t_us"][rows].astype(np.float64) - t0_us, wrench_values),
    ):
        c = _clean(t_us, values)
        total = values.shape[0]
        bad = c.dropped_nonfinite + c.dropped_backwards
        if c.dropped_nonfinite:
            notes.append(f"{name}: {c.dropped_nonfinite} row(s) with NaN/inf dropped")
        if c.dropped_backwards:
            notes.append(f"{name}: {c.dropped_backwards} row(s) going back in time dropped")
        if bad > options.max_bad_fraction * total:
            raise LogDataError(
                f"{where}: {name}.csv has {bad} bad row(s) of {total} (NaN/inf or time going "
                f"back), more than {100.0 * options.max_bad_fraction:.0f} %"
            )
        cleaned[name] = c

    st, wr = cleaned["uav_state"], cleaned["wrench"]
    # Unwrap yaw and the yaw reference on the raw samples, before any interpolation.
    st_values = st.values.copy()
    yaw_col = STATE_COLUMNS.index("yaw_rad")
    ref_yaw_col = STATE_COLUMNS.index("ref_yaw_rad")
    st_values[:, yaw_col] = np.unwrap(st_values[:, yaw_col])
    st_values[:, ref_yaw_col] = np.unwrap(st_values[:, ref_yaw_col])

    spans = _intersect(_intervals(st.t_s, options.max_gap_s), _intervals(wr.t_s, options.max_gap_s))
    ts = options.ts_s
    segments: list[Segment] = []
    short = 0
    for lo, hi in spans:
        k0 = math.ceil(lo / ts - 1e-9)
        k1 = math.floor(hi / ts + 1e-9)
        if k1 - k0 + 1 < options.min_samples:
            short += 1
            continue
        grid = np.arange(k0, k1 + 1, dtype=np.float64) * ts
        s = _interp_columns(grid, st.t_s, st_values)
        w = _interp_columns(grid, wr.t_s, wr.values)
        segments.append(
            Segment(
                t_s=grid,
                pos_w_m=s[:, 0:3].copy(),
                vel_w_mps=s[:, 3:6].copy(),
                att_rad=s[:, 6:9].copy(),
                ref_pos_w_m=s[:, 9:12].copy(),
                ref_vel_w_mps=s[:, 13:16].copy(),
                ref_yaw_rad=s[:, 12].copy(),
                wrench_b=w,
            )
        )
    if len(spans) > 1:
        notes.append(f"{len(spans)} gap-free stretches (gaps > {options.max_gap_s} s split them)")
    if short:
        notes.append(f"{short} stretch(es) shorter than {options.min_samples} samples skipped")
    if not segments:
        longest = max((hi - lo for lo, hi in spans), default=0.0)
        raise LogDataError(
            f"{where}: too short: no stretch of at least {options.min_samples} samples "
            f"({options.min_samples * ts:.1f} s at ts = {ts} s) with both UAV state and "
            f"{options.wrench_source} wrench; the longest is {longest:.2f} s"
        )
    _check_excitation(segments, options, where)
    return segments, notes


def _check_excitation(segments: Sequence[Segment], options: LoadOptions, where: str) -> None:
    wrench = np.concatenate([s.wrench_b for s in segments], axis=0)
    std = wrench.std(axis=0)
    force_xy = float(max(std[0], std[1]))
    torque_z = float(std[5])
    if force_xy < options.min_force_std_n and torque_z < options.min_torque_std_nm:
        raise LogDataError(
            f"{where}: no excitation: the arm's horizontal force varies by {force_xy:.4f} N "
            f"(std; need {options.min_force_std_n} N) and its yaw torque by {torque_z:.5f} N m "
            f"(need {options.min_torque_std_nm} N m); move the arm during the flight"
        )


def load_dataset(
    paths: Sequence[str | Path],
    options: LoadOptions | None = None,
    uav_logs: Sequence[str | Path | None] | None = None,
) -> IdentDataset:
    """Read flight log directories into one dataset.

    ``uav_logs`` (one per path, None for none): an autopilot's own log of the same flight
    (PX4 ULog, ArduPilot DataFlash) whose state estimate replaces the flight log's
    ``uav_state``, aligned by the daemon's time sync
    (:func:`uavarm.host.ident.autopilot_side.with_autopilot_state`).

    Raises
    ------
    LogDataError
        When any log is unreadable, incomplete, too short or unexcited (the message names it).
    """
    opts = options or LoadOptions()
    if not opts.ts_s > 0.0:
        raise ValueError("ts_s must be positive")
    if not paths:
        raise LogDataError("no flight log given")
    if uav_logs is not None and len(uav_logs) != len(paths):
        raise LogDataError(
            f"{len(uav_logs)} autopilot log(s) for {len(paths)} flight log(s): give one each"
        )
    segments: list[Segment] = []
    sources: list[LogSource] = []
    for i, p in enumerate(paths):
        directory = Path(p)
        try:
            log = read_log(directory)
        except LogReadError as exc:
            raise LogDataError(str(exc)) from exc
        uav_note = ""
        uav_path = uav_logs[i] if uav_logs is not None else None
        if uav_path is not None:
            from uavarm.host.ident.autopilot_side import load_autopilot_log, with_autopilot_state

            log, uav_note = with_autopilot_state(log, load_autopilot_log(uav_path))
        segs, notes = segments_from_log(log, opts)
        if uav_note:
            notes.insert(0, uav_note)
        segments.extend(segs)
        flight = log.meta.get("flight", {})
        sources.append(
            LogSource(
                path=str(directory.resolve()),
                sha256=content_hash(directory),
                samples=sum(s.n for s in segs),
                duration_s=sum(s.n for s in segs) * opts.ts_s,
                segments=len(segs),
                flight=dict(flight) if isinstance(flight, Mapping) else {},
                notes=tuple(notes),
            )
        )
    return IdentDataset(opts.ts_s, opts.wrench_source, tuple(segments), tuple(sources))
