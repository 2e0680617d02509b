"""Append-only flight log writer: one CSV per stream, flushed at least every 100 ms.

Rows are buffered in memory and written with one ``os.write`` per flush, so a process that
dies loses only the rows appended since the last flush (at most ``flush_interval_s``, as long
as someone calls :meth:`FlightLogWriter.maybe_flush` at least that often: every append does,
the daemon loop does every cycle, and :meth:`FlightLogWriter.start_flush_thread` does it for
owners without a loop). Whole rows only reach the file, so a crash never leaves half a row
unless the operating system itself stops mid-write.

A flight log says where the UAV flew and what its arm did: files are created mode 0640 and
directories (the flight's and any missing parent) 0750, readable by the daemon's user and
group only (the umask can only take more away).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from uavarm.host.log.format import format_row, header_line
from uavarm.host.log.schema import LOG_FORMAT_VERSION, STREAMS, StreamSchema

META_FILE = "meta.json"
FILE_MODE = 0o640
DIR_MODE = 0o750


def new_flight_dir(base: str | Path, wall_time: dt.datetime | None = None) -> Path:
    """Pick a fresh ``flight-YYYYmmdd-HHMMSS[-n]`` directory name under ``base`` (not created)."""
    when = wall_time or dt.datetime.now(dt.UTC)
    stem = f"flight-{when:%Y%m%d-%H%M%S}"
    base_path = Path(base)
    candidate = base_path / stem
    n = 2
    while candidate.exists():
        candidate = base_path / f"{stem}-{n}"
        n += 1
    return candidate


def _write_json_atomic(path: Path, content: Mapping[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    data = (json.dumps(content, indent=2, sort_keys=True) + "\n").encode()
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, FILE_MODE)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
    finally:
        os.close(fd)
    os.replace(tmp, path)


def _make_dirs(directory: Path) -> None:
    """Create ``directory`` (it must not exist) and its missing parents, mode 0750."""
    missing = [p for p in (directory, *directory.parents) if not p.exists()]
    for p in reversed(missing[1:]):
        p.mkdir(DIR_MODE, exist_ok=True)
    directory.mkdir(DIR_MODE, exist_ok=False)


class _StreamFile:
    """One open CSV file and its pending lines."""

    def __init__(self, schema: StreamSchema, path: Path) -> None:
        self.schema = schema
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, FILE_MODE)
        self.pending: list[str] = [header_line(schema)]
        self.rows = 0

    def write_pending(self) -> None:
        if not self.pending:
            return
        data = "".join(self.pending).encode()
        self.pending.clear()
        view = memoryview(data)
        while view:  # a regular file may take a short write
            n = os.write(self.fd, view)
            view = view[n:]


class FlightLogWriter:
    """Writes one flight's log directory.

    Parameters
    ----------
    directory
        The flight directory; created, and must not exist yet (a log is never overwritten).
    meta
        JSON-serialisable facts about the flight (port, firmware, schema hash, model, config);
        stored in ``meta.json`` under ``"flight"``.
    flush_interval_s
        Longest time rows stay in memory.
    flush_rows
        Flush earlier once this many rows are pending.
    clock
        Monotonic seconds, for the flush timer (injectable for tests and lockstep simulation).
    fsync
        Also ``fsync`` on every flush (survives power loss, costs disk latency).
    """

    def __init__(
        self,
        directory: str | Path,
        *,
        meta: Mapping[str, Any] | None = None,
        flush_interval_s: float = 0.1,
        flush_rows: int = 512,
        clock: Callable[[], float] = time.monotonic,
        fsync: bool = False,
    ) -> None:
        if flush_interval_s <= 0.0 or flush_rows < 1:
            raise ValueError("flush_interval_s must be > 0 and flush_rows >= 1")
        self.directory = Path(directory)
        _make_dirs(self.directory)
        self._flush_interval_s = flush_interval_s
        self._flush_rows = flush_rows
        self._clock = clock
        self._fsync = fsync
        self._lock = threading.Lock()
        self._pending_rows = 0
        self._last_flush = clock()
        self._closed = False
        self._flush_thread: threading.Thread | None = None
        self._stop_thread = threading.Event()
        self._meta: dict[str, Any] = {
            "format": "uavarm-flight-log",
            "version": LOG_FORMAT_VERSION,
            "created_utc": dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds"),
            "time_base": "t_us: host time in microseconds",
            "streams": {
                s.name: {"file": s.file_name, "columns": list(s.column_names), "doc": s.doc}
                for s in STREAMS.values()
            },
            "flight": dict(meta or {}),
            "closed": None,
        }
        self._files = {
            name: _StreamFile(s, self.directory / s.file_name) for name, s in STREAMS.items()
        }
        _write_json_atomic(self.directory / META_FILE, self._meta)
        self.flush()

    # -- writing -----------------------------------------------------------------------------
    def append(self, stream: str, values: Sequence[object]) -> None:
        """Append one row to ``stream`` (values in column order); may flush.

        Raises
        ------
        KeyError
            For an unknown stream name.
        ValueError
            When the row does not fit the stream's columns, or the log is closed.
        """
        f = self._files[stream]
        line = format_row(f.schema, values)
        with self._lock:
            if self._closed:
                raise ValueError(f"flight log {self.directory} is closed")
            f.pending.append(line)
            f.rows += 1
            self._pending_rows += 1
            due = self._pending_rows >= self._flush_rows
        if due:
            self.flush()
        else:
            self.maybe_flush()

    def event(self, t_us: int, kind: str, text: str) -> None:
        """Append one row to ``events``."""
        self.append("events", (t_us, kind, text))

    def maybe_flush(self) -> bool:
        """Flush when the oldest pending row may be ``flush_interval_s`` old; True if flushed."""
        if self._clock() - self._last_flush >= self._flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Write every pending row to the files now."""
        with self._lock:
            for f in self._files.values():
                f.write_pending()
                if self._fsync:
                    os.fsync(f.fd)
            self._pending_rows = 0
            self._last_flush = self._clock()

    # -- bookkeeping -------------------------------------------------------------------------
    def rows(self, stream: str) -> int:
        """Rows appended to ``stream`` so far."""
        return self._files[stream].rows

    def update_meta(self, **flight: Any) -> None:
        """Add or replace keys of the flight metadata (rewrites ``meta.json`` atomically)."""
        with self._lock:
            self._meta["flight"].update(flight)
            _write_json_atomic(self.directory / META_FILE, self._meta)

    def start_flush_thread(self) -> None:
        """Flush from a daemon thread for owners that do not call :meth:`maybe_flush` themselves."""
        if self._flush_thread is not None:
            return

        def run() -> None:
            while not self._stop_thread.wait(self._flush_interval_s / 2.0):
                self.maybe_flush()

        self._flush_thread = threading.Thread(target=run, name="flight-log-flush", daemon=True)
        self._flush_thread.start()

    def close(self, reason: str = "closed") -> None:
        """Flush, record the row counts in ``meta.json`` and close the files (idempotent)."""
        if self._closed:
            return
        self._stop_thread.set()
        if self._flush_thread is not None:
            self._flush_thread.join()
        self.flush()
        with self._lock:
            self._closed = True
            for f in self._files.values():
                os.fsync(f.fd)
                os.close(f.fd)
            self._meta["closed"] = {
                "utc": dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds"),
                "reason": reason,
                "rows": {name: f.rows for name, f in self._files.items()},
            }
            _write_json_atomic(self.directory / META_FILE, self._meta)

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close("exception" if exc_type is not None else "closed")
