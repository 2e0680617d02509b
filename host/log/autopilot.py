"""An autopilot's own flight log: a PX4 ULog (pyulog) or an ArduPilot DataFlash log (pymavlink).

:func:`read_autopilot_log` extracts the UAV state series identification needs, in the
project's frames (world ENU, body FLU; the conversions of
:mod:`uavarm.host.flightstack.mavlink_frames`), each on its own time base in µs of the
autopilot's boot clock (the ULog's ``timestamp``, DataFlash's ``TimeUS``):

========================  ==========================================  ===========================
series                    PX4 ULog topic                              ArduPilot DataFlash message
========================  ==========================================  ===========================
position, velocity        ``vehicle_local_position`` x y z vx vy vz   ``XKF1`` (core 0) PN PE PD VN
                                                                      VE VD (``NKF1`` before 4.0)
attitude                  ``vehicle_attitude`` q                      ``ATT`` Roll Pitch Yaw (deg)
attitude setpoint         ``vehicle_attitude_setpoint`` q_d (roll_     ``ATT`` DesRoll DesPitch
                          body...), thrust                            DesYaw; ``CTUN`` ThO
position reference        ``vehicle_local_position_setpoint`` (else   ``PSCN``/``PSCE``/``PSCD``
                          ``trajectory_setpoint``) x y z vx vy vz yaw TPN TVN ... (4.1 and later)
========================  ==========================================  ===========================

:func:`uav_state_stream` resamples them onto the position samples and writes them as the
flight log's ``uav_state`` stream, with host time ``t_us = autopilot_us - offset_us`` (the
offset from the daemon's time sync, :mod:`uavarm.host.log.align`). :func:`as_flight_log` makes
an autopilot log look like a flight log (its UAV state only, autopilot time) for ``uavarm log
info`` and ``uavarm log plot``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavarm.host.flightstack.mavlink_frames import euler_ned_to_enu, quat_ned_to_euler_enu
from uavarm.host.log.reader import FlightLog, StreamData
from uavarm.host.log.schema import STREAMS, UAV_STATE, ColumnKind

FloatArray = npt.NDArray[np.float64]
ULOG_MAGIC = b"ULog\x01\x12\x35"
DATAFLASH_HEAD = b"\xa3\x95"
ARMED = 2  # PX4 vehicle_status.arming_state ARMING_STATE_ARMED


class AutopilotLogError(ValueError):
    """A file that is not an autopilot log this project reads, or lacks what is needed."""


@dataclass(frozen=True)
class Series:
    """Samples at ``t_us`` (autopilot boot clock, µs), ``values`` (n, k)."""

    t_us: npt.NDArray[np.int64]
    values: FloatArray

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t_us.shape[0])

    @classmethod
    def empty(cls, k: int) -> Series:
        """No samples of ``k`` columns."""
        return cls(np.zeros(0, dtype=np.int64), np.zeros((0, k)))


@dataclass(frozen=True)
class Topic:
    """One topic or message type of the log: rows and mean rate."""

    name: str
    rows: int
    duration_s: float
    rate_hz: float


@dataclass(frozen=True)
class AutopilotLog:
    """The UAV state of an autopilot log in ENU / FLU (module docstring).

    ``position``: pos_w_m xyz, vel_w_mps xyz; ``attitude``: roll, pitch, yaw (rad);
    ``setpoint``: desired roll, pitch, yaw (rad), thrust (normalized, NaN where not logged);
    ``reference``: ref_pos_w_m xyz, ref_vel_w_mps xyz, ref_yaw_rad (empty when not logged);
    ``armed``: 1 armed, 0 not (empty when not logged).
    """

    path: str
    format: str  # "ulog" or "dataflash"
    autopilot: str  # "px4" or "ardupilot"
    position: Series
    attitude: Series
    setpoint: Series
    reference: Series
    armed: Series
    topics: tuple[Topic, ...] = ()
    params: Mapping[str, float] = field(default_factory=dict)
    info: Mapping[str, str] = field(default_factory=dict)

    @property
    def start_us(self) -> int:
        """The first sample of any series."""
        firsts = [int(s.t_us[0]) for s in (self.position, self.attitude, self.setpoint) if s.n]
        return min(firsts) if firsts else 0

    @property
    def end_us(self) -> int:
        """The last sample of any series."""
        lasts = [int(s.t_us[-1]) for s in (self.position, self.attitude, self.setpoint) if s.n]
        return max(lasts) if lasts else 0


def detect_format(path: str | Path) -> str:
    """Return ``ulog``, ``dataflash`` or ``flight_log`` (a directory) for ``path``.

    Raises
    ------
    AutopilotLogError
        For a file that is neither.
    """
    p = Path(path)
    if p.is_dir():
        return "flight_log"
    try:
        with p.open("rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise AutopilotLogError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_HEAD):
        return "dataflash"
    raise AutopilotLogError(
        f"{p}: not a flight log directory, a PX4 ULog (.ulg) or an ArduPilot DataFlash log (.bin)"
    )


def read_autopilot_log(path: str | Path) -> AutopilotLog:
    """Read a ULog or a DataFlash log (by its first bytes).

    Raises
    ------
    AutopilotLogError
        A file of another kind, or one without position or attitude.
    """
    kind = detect_format(path)
    if kind == "ulog":
        return _read_ulog(Path(path))
    if kind == "dataflash":
        return _read_dataflash(Path(path))
    raise AutopilotLogError(f"{path}: a flight log directory, not an autopilot's log")


# ------------------------------------------------------------------ PX4 ULog (pyulog)


def _col(d: Mapping[str, Any], name: str) -> FloatArray:
    return np.asarray(d[name], dtype=np.float64)


def _euler_from_quats(q: FloatArray) -> FloatArray:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        w, x, y, z = (float(v) for v in q[i])
        out[i] = quat_ned_to_euler_enu((w, x, y, z)) if w or x or y or z else (math.nan,) * 3
    return out


def _ned_rows_to_enu(n: FloatArray, e: FloatArray, d: FloatArray) -> FloatArray:
    return np.column_stack([e, n, -d])


def _yaw_ned_to_enu(yaw_ned: FloatArray) -> FloatArray:
    out: FloatArray = np.angle(np.exp(1j * (math.pi / 2.0 - yaw_ned)))
    return out


def _topics(entries: list[tuple[str, npt.NDArray[Any]]]) -> tuple[Topic, ...]:
    out = []
    for name, t in sorted(entries):
        rows = int(t.shape[0])
        dur = float(t[-1] - t[0]) * 1e-6 if rows > 1 else 0.0
        out.append(Topic(name, rows, dur, (rows - 1) / dur if dur > 0 else 0.0))
    return tuple(out)


def _read_ulog(path: Path) -> AutopilotLog:
    from pyulog import ULog

    try:
        ulog = ULog(str(path))
    except Exception as exc:  # pyulog raises plain exceptions on a broken file
        raise AutopilotLogError(f"{path}: not a readable ULog ({exc})") from None
    data: dict[str, Mapping[str, Any]] = {}
    entries = []
    for d in ulog.data_list:
        entries.append((f"{d.name}" + (f"[{d.multi_id}]" if d.multi_id else ""),
                        np.asarray(d.data["timestamp"])))  # fmt: skip
        if d.multi_id == 0:
            data[d.name] = d.data
    missing = [t for t in ("vehicle_local_position", "vehicle_attitude") if t not in data]
    if missing:
        raise AutopilotLogError(f"{path}: no {', '.join(missing)} in the ULog")
    lp = data["vehicle_local_position"]
    pos = Series(
        np.asarray(lp["timestamp"], dtype=np.int64),
        np.column_stack([
            _ned_rows_to_enu(_col(lp, "x"), _col(lp, "y"), _col(lp, "z")),
            _ned_rows_to_enu(_col(lp, "vx"), _col(lp, "vy"), _col(lp, "vz")),
        ]),
    )  # fmt: skip
    att_d = data["vehicle_attitude"]
    att = Series(
        np.asarray(att_d["timestamp"], dtype=np.int64),
        _euler_from_quats(np.column_stack([_col(att_d, f"q[{i}]") for i in range(4)])),
    )
    sp = Series.empty(4)
    if "vehicle_attitude_setpoint" in data:
        s = data["vehicle_attitude_setpoint"]
        if "q_d[0]" in s:
            e = _euler_from_quats(np.column_stack([_col(s, f"q_d[{i}]") for i in range(4)]))
        else:
            e = np.array([euler_ned_to_enu(r, p, y) for r, p, y in zip(
                _col(s, "roll_body"), _col(s, "pitch_body"), _col(s, "yaw_body"),
                strict=True)])  # fmt: skip
        thrust = _col(s, "thrust") if "thrust" in s else (
            -_col(s, "thrust_body[2]") if "thrust_body[2]" in s else np.full(e.shape[0], math.nan))
        sp = Series(np.asarray(s["timestamp"], dtype=np.int64), np.column_stack([e, thrust]))
    ref = Series.empty(7)
    for topic, names in (
        ("vehicle_local_position_setpoint", ("x", "y", "z", "vx", "vy", "vz", "yaw")),
        ("trajectory_setpoint", ("position[0]", "position[1]", "position[2]", "velocity[0]",
                                 "velocity[1]", "velocity[2]", "yaw")),
    ):  # fmt: skip
        if topic in data and all(n in data[topic] for n in names):
            r = data[topic]
            c = [_col(r, n) for n in names]
            ref = Series(np.asarray(r["timestamp"], dtype=np.int64), np.column_stack([
                _ned_rows_to_enu(c[0], c[1], c[2]), _ned_rows_to_enu(c[3], c[4], c[5]),
                _yaw_ned_to_enu(c[6])]))  # fmt: skip
            break
    armed = Series.empty(1)
    if "vehicle_status" in data and "arming_state" in data["vehicle_status"]:
        st = data["vehicle_status"]
        armed = Series(np.asarray(st["timestamp"], dtype=np.int64),
                       (_col(st, "arming_state") == ARMED).astype(np.float64)[:, None])  # fmt: skip
    info = {k: str(v) for k, v in ulog.msg_info_dict.items() if isinstance(v, str | int)}
    params = {k: float(v) for k, v in ulog.initial_parameters.items()}
    return AutopilotLog(str(path), "ulog", "px4", pos, att, sp, ref, armed, _topics(entries),
                        params, info)  # fmt: skip


# ------------------------------------------------------------------ ArduPilot DataFlash


def _read_dataflash(path: Path) -> AutopilotLog:
    from pymavlink import DFReader

    try:
        reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as exc:  # DFReader raises plain exceptions on a broken file
        raise AutopilotLogError(f"{path}: not a readable DataFlash log ({exc})") from None
    wanted = ("ATT", "XKF1", "NKF1", "CTUN", "PSCN", "PSCE", "PSCD", "PARM", "MODE")
    rows: dict[str, list[dict[str, Any]]] = {k: [] for k in wanted}
    counts: dict[str, list[int]] = {}
    while True:
        m = reader.recv_match(type=list(wanted))
        if m is None:
            break
        kind = m.get_type()
        d = m.to_dict()
        if kind in ("XKF1", "NKF1") and int(d.get("C", 0)) != 0:
            continue
        rows[kind].append(d)
        counts.setdefault(kind, []).append(int(d.get("TimeUS", 0)))
    reader.close()
    kf = rows["XKF1"] or rows["NKF1"]
    if not kf or not rows["ATT"]:
        raise AutopilotLogError(f"{path}: no XKF1 (or NKF1) and ATT messages in the log")

    def arr(rs: list[dict[str, Any]], *names: str) -> FloatArray:
        return np.array([[float(r[n]) for n in names] for r in rs], dtype=np.float64)

    def times(rs: list[dict[str, Any]]) -> npt.NDArray[np.int64]:
        return np.array([int(r["TimeUS"]) for r in rs], dtype=np.int64)

    k = arr(kf, "PN", "PE", "PD", "VN", "VE", "VD")
    kp = _ned_rows_to_enu(k[:, 0], k[:, 1], k[:, 2])
    kv = _ned_rows_to_enu(k[:, 3], k[:, 4], k[:, 5])
    pos = Series(times(kf), np.column_stack([kp, kv]))
    a = np.radians(arr(rows["ATT"], "Roll", "Pitch", "Yaw", "DesRoll", "DesPitch", "DesYaw"))
    t_att = times(rows["ATT"])
    att = Series(t_att, np.array([euler_ned_to_enu(*v) for v in a[:, 0:3]]))
    des = np.array([euler_ned_to_enu(*v) for v in a[:, 3:6]])
    thrust = np.full(des.shape[0], math.nan)
    if rows["CTUN"]:
        thrust = np.interp(t_att, times(rows["CTUN"]), arr(rows["CTUN"], "ThO")[:, 0])
    sp = Series(t_att, np.column_stack([des, thrust]))
    ref = Series.empty(7)
    if rows["PSCN"] and rows["PSCE"] and rows["PSCD"]:
        tn = times(rows["PSCN"])
        n = arr(rows["PSCN"], "TPN", "TVN")
        e = np.column_stack([np.interp(tn, times(rows["PSCE"]), arr(rows["PSCE"], c)[:, 0])
                             for c in ("TPE", "TVE")])  # fmt: skip
        d = np.column_stack([np.interp(tn, times(rows["PSCD"]), arr(rows["PSCD"], c)[:, 0])
                             for c in ("TPD", "TVD")])  # fmt: skip
        yaw = np.interp(tn, t_att, np.unwrap(att.values[:, 2]))
        rp = _ned_rows_to_enu(n[:, 0], e[:, 0], d[:, 0])
        rv = _ned_rows_to_enu(n[:, 1], e[:, 1], d[:, 1])
        ref = Series(tn, np.column_stack([rp, rv, yaw]))
    params = {str(r["Name"]): float(r["Value"]) for r in rows["PARM"]}
    entries = [(name, np.asarray(t)) for name, t in counts.items()]
    return AutopilotLog(str(path), "dataflash", "ardupilot", pos, att, sp, ref,
                        Series.empty(1), _topics(entries), params, {})  # fmt: skip


# ------------------------------------------------------------------ as the project's streams


def _interp(t: FloatArray, series: Series) -> FloatArray:
    ts = series.t_us.astype(np.float64)
    return np.column_stack([np.interp(t, ts, series.values[:, j])
                            for j in range(series.values.shape[1])])  # fmt: skip


def uav_state_rows(log: AutopilotLog, offset_us: float = 0.0) -> dict[str, npt.NDArray[Any]]:
    """Return the ``uav_state`` columns from the log, on its position samples (host time).

    ``t_us = autopilot_us - offset_us``. The attitude is interpolated (yaw unwrapped first)
    onto the position samples; without a logged reference the reference columns are NaN.
    """
    pos = log.position
    t = pos.t_us.astype(np.float64)
    att_values = log.attitude.values.copy()
    att_values[:, 2] = np.unwrap(att_values[:, 2])
    att = _interp(t, Series(log.attitude.t_us, att_values)) if log.attitude.n else np.full(
        (pos.n, 3), math.nan)  # fmt: skip
    att[:, 2] = np.angle(np.exp(1j * att[:, 2]))
    ref = _interp(t, log.reference) if log.reference.n else np.full((pos.n, 7), math.nan)
    cols: dict[str, npt.NDArray[Any]] = {"t_us": np.round(t - offset_us).astype(np.int64)}
    names = UAV_STATE.column_names[1:]
    values = np.column_stack([pos.values, att, ref[:, 0:3], ref[:, 6], ref[:, 3:6]])
    for j, name in enumerate(names):
        cols[name] = values[:, j]
    return cols


def uav_state_stream(log: AutopilotLog, offset_us: float = 0.0) -> StreamData:
    """Return the flight log's ``uav_state`` stream made from an autopilot log (host time)."""
    cols = uav_state_rows(log, offset_us)
    return StreamData(UAV_STATE.name, UAV_STATE.column_names, cols)


def as_flight_log(log: AutopilotLog) -> FlightLog:
    """Return an autopilot log as a flight log: its UAV state (autopilot time), no arm."""
    streams: dict[str, StreamData] = {}
    for name, schema in STREAMS.items():
        if name == UAV_STATE.name:
            streams[name] = uav_state_stream(log)
            continue
        empty = {
            c.name: np.zeros(0, dtype=np.int64 if c.kind is ColumnKind.INT else (
                np.float64 if c.kind is ColumnKind.FLOAT else np.str_))
            for c in schema.columns
        }  # fmt: skip
        streams[name] = StreamData(name, schema.column_names, empty, missing=True)
    meta = {"program": f"{log.autopilot} ({log.format})", "closed": True, **dict(log.info)}
    return FlightLog(Path(log.path), meta, streams, ())


def autopilot_summary_dict(log: AutopilotLog) -> dict[str, Any]:
    """Return what ``uavarm log info --json`` prints for an autopilot log."""

    def series(s: Series) -> dict[str, Any]:
        dur = (int(s.t_us[-1]) - int(s.t_us[0])) * 1e-6 if s.n > 1 else 0.0
        return {"samples": s.n, "duration_s": dur, "rate_hz": (s.n - 1) / dur if dur else 0.0}

    return {
        "path": log.path,
        "format": log.format,
        "autopilot": log.autopilot,
        "info": dict(log.info),
        "start_us": log.start_us,
        "duration_s": (log.end_us - log.start_us) * 1e-6,
        "uav_state": {
            "position": series(log.position),
            "attitude": series(log.attitude),
            "attitude_setpoint": series(log.setpoint),
            "reference": series(log.reference),
        },
        "armed_fraction": float(log.armed.values.mean()) if log.armed.n else None,
        "parameters": len(log.params),
        "topics": {t.name: {"rows": t.rows, "rate_hz": t.rate_hz} for t in log.topics},
    }


def format_autopilot_summary(log: AutopilotLog) -> str:
    """Render an autopilot log's summary as the text ``uavarm log info`` prints."""
    d = autopilot_summary_dict(log)
    kind = "PX4 ULog" if log.format == "ulog" else "ArduPilot DataFlash log"
    about = "".join(
        f", {k} {v}" for k, v in log.info.items() if k in ("sys_name", "ver_hw", "ver_sw")
    )
    armed = d["armed_fraction"]
    armed_text = "not logged" if armed is None else f"{100 * armed:.0f} % of the samples"
    lines = [
        f"log       {log.path}",
        f"format    {kind}{about}",
        f"duration  {d['duration_s']:.3f} s (boot time {log.start_us * 1e-6:.3f} s on)",
        f"armed     {armed_text}",
        f"params    {d['parameters']}",
        "",
        "UAV state (ENU / FLU, as identification takes it)",
        f"{'series':<18} {'samples':>8} {'duration s':>11} {'rate Hz':>9}",
    ]
    for name, s in d["uav_state"].items():
        lines.append(f"{name:<18} {s['samples']:>8} {s['duration_s']:>11.3f} {s['rate_hz']:>9.2f}")
    lines += ["", f"{'topic':<34} {'rows':>8} {'rate Hz':>9}"]
    for t in log.topics:
        lines.append(f"{t.name:<34} {t.rows:>8} {t.rate_hz:>9.2f}")
    return "\n".join(lines)
