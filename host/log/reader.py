"""Reading a flight log back into numpy arrays, one frozen :class:`StreamData` per stream.

A log written by a process that crashed is still readable: an unterminated last line is
dropped and reported, rows that do not parse are counted and skipped, a missing stream file
reads as an empty stream with a note in :attr:`FlightLog.problems`.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavarm.host.log.schema import STREAMS, ColumnKind, StreamSchema
from uavarm.host.log.writer import META_FILE


class LogReadError(ValueError):
    """The path is not a readable flight log."""


@dataclass(frozen=True)
class StreamData:
    """One stream's rows as column arrays (int64, float64, or str for text columns)."""

    name: str
    columns: tuple[str, ...]
    arrays: Mapping[str, npt.NDArray[Any]]
    bad_rows: int = 0
    truncated: bool = False
    missing: bool = False

    def __getitem__(self, column: str) -> npt.NDArray[Any]:
        try:
            return self.arrays[column]
        except KeyError:
            raise KeyError(
                f"stream {self.name} has no column {column!r}; columns: {', '.join(self.columns)}"
            ) from None

    def __len__(self) -> int:
        return int(self.arrays[self.columns[0]].shape[0]) if self.columns else 0

    def matrix(self, *columns: str) -> npt.NDArray[np.float64]:
        """Columns stacked as an ``(rows, len(columns))`` float64 array."""
        return np.column_stack([self[c].astype(np.float64) for c in columns]).reshape(
            len(self), len(columns)
        )


@dataclass(frozen=True)
class FlightLog:
    """A flight log directory, read."""

    path: Path
    meta: Mapping[str, Any]
    streams: Mapping[str, StreamData]
    problems: tuple[str, ...]

    def __getitem__(self, stream: str) -> StreamData:
        try:
            return self.streams[stream]
        except KeyError:
            raise KeyError(f"no stream {stream!r}; streams: {', '.join(self.streams)}") from None

    @property
    def closed_cleanly(self) -> bool:
        """True when the writer closed the log (False after a crash)."""
        return bool(self.meta.get("closed"))


def _empty(schema: StreamSchema, missing: bool) -> StreamData:
    return StreamData(
        schema.name,
        schema.column_names,
        {c.name: _to_array([], c.kind) for c in schema.columns},
        missing=missing,
    )


def _to_array(values: list[Any], kind: ColumnKind) -> npt.NDArray[Any]:
    if kind is ColumnKind.INT:
        return np.asarray(values, dtype=np.int64)
    if kind is ColumnKind.FLOAT:
        return np.asarray(values, dtype=np.float64)
    return np.asarray(values, dtype=np.str_)


def _parse_cell(text: str, kind: ColumnKind) -> Any:
    if kind is ColumnKind.INT:
        return int(text)
    if kind is ColumnKind.FLOAT:
        return float(text)
    return text


def read_stream(path: Path, schema: StreamSchema) -> tuple[StreamData, list[str]]:
    """Read one stream file; returns the data and any problems found (never raises on rows)."""
    problems: list[str] = []
    if not path.exists():
        return _empty(schema, missing=True), [] if schema.optional else [
            f"{schema.file_name}: missing"
        ]
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise LogReadError(f"{path}: cannot be read ({exc.strerror})") from exc
    truncated = bool(text) and not text.endswith("\n")
    if truncated:
        text = text[: text.rfind("\n") + 1]
        problems.append(f"{schema.file_name}: unterminated last row dropped (writer died)")
    rows = csv.reader(io.StringIO(text))
    header = next(rows, None)
    if header is None:
        problems.append(f"{schema.file_name}: empty (no header row)")
        return _empty(schema, missing=False), problems
    if tuple(header) != schema.column_names:
        raise LogReadError(
            f"{path}: header {','.join(header)} does not match the {schema.name} stream "
            f"({','.join(schema.column_names)}); written by another log format version?"
        )
    kinds = [c.kind for c in schema.columns]
    cols: list[list[Any]] = [[] for _ in kinds]
    bad = 0
    for row in rows:
        if len(row) != len(kinds):
            bad += 1
            continue
        try:
            parsed = [_parse_cell(cell, kind) for cell, kind in zip(row, kinds, strict=True)]
        except ValueError:
            bad += 1
            continue
        for col, value in zip(cols, parsed, strict=True):
            col.append(value)
    if bad:
        problems.append(f"{schema.file_name}: {bad} bad row(s) skipped")
    arrays = {c.name: _to_array(v, c.kind) for c, v in zip(schema.columns, cols, strict=True)}
    return (
        StreamData(schema.name, schema.column_names, arrays, bad_rows=bad, truncated=truncated),
        problems,
    )


def read_log(path: str | Path) -> FlightLog:
    """Read a flight log directory.

    Raises
    ------
    LogReadError
        When ``path`` is not a directory holding ``meta.json`` or a stream's header does not
        match this version's columns.
    """
    directory = Path(path)
    if not directory.is_dir():
        raise LogReadError(f"{directory}: not a flight log directory")
    meta_path = directory / META_FILE
    problems: list[str] = []
    if not meta_path.exists():
        raise LogReadError(f"{directory}: no {META_FILE}; not a flight log")
    meta: Mapping[str, Any] = {}
    try:
        content = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        problems.append(f"{META_FILE}: unreadable ({exc})")
    except OSError as exc:
        raise LogReadError(f"{meta_path}: cannot be read ({exc.strerror})") from exc
    else:
        if isinstance(content, dict):
            meta = content
        else:
            problems.append(f"{META_FILE}: not a JSON object")
    if not meta.get("closed"):
        problems.append("log was not closed (the writer stopped without closing it)")
    streams: dict[str, StreamData] = {}
    for name, schema in STREAMS.items():
        data, stream_problems = read_stream(directory / schema.file_name, schema)
        streams[name] = data
        problems.extend(stream_problems)
    return FlightLog(directory, meta, streams, tuple(problems))


def check_log_dir(path: str | Path) -> Path:
    """Check that ``path`` looks like a flight log, reading only what a live log has already.

    For a log still being written (``uavarm monitor --log``): the directory must hold a
    ``meta.json`` that is a JSON object, and every stream file present must start with this
    version's header (a stream not yet written is fine).

    Raises
    ------
    LogReadError
        When it does not; the message names the file and what is wrong.
    """
    directory = Path(path)
    if not directory.is_dir():
        raise LogReadError(f"{directory}: not a flight log directory")
    meta_path = directory / META_FILE
    try:
        content = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise LogReadError(f"{directory}: no {META_FILE}; not a flight log") from None
    except (OSError, ValueError) as exc:
        raise LogReadError(f"{meta_path}: not a flight log's {META_FILE} ({exc})") from None
    if not isinstance(content, dict):
        raise LogReadError(f"{meta_path}: not a flight log's {META_FILE} (not a JSON object)")
    for schema in STREAMS.values():
        stream = directory / schema.file_name
        try:
            with stream.open(errors="replace") as fh:
                first = fh.readline()
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise LogReadError(f"{stream}: cannot be read ({exc.strerror})") from None
        if not first.endswith("\n"):
            continue  # the header is still being written
        header = next(csv.reader([first]), [])
        if tuple(header) != schema.column_names:
            raise LogReadError(
                f"{stream}: header does not match the {schema.name} stream; not a flight log "
                "of this version"
            )
    return directory
