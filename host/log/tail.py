"""Following a flight log while its writer appends to it (``uavarm monitor --log``)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

from uavarm.host.log.schema import STREAMS, ColumnKind, StreamSchema


@dataclass
class _Follow:
    schema: StreamSchema
    path: Path
    offset: int = 0
    partial: str = ""
    header_seen: bool = False
    rows: int = 0
    bad_rows: int = 0
    latest: dict[str, str] | None = None


@dataclass(frozen=True)
class TailUpdate:
    """What appeared since the previous poll."""

    new_rows: dict[str, int] = field(default_factory=dict)
    events: tuple[tuple[str, str, str], ...] = ()  # (t_us, kind, text) as written


def _well_formed(schema: StreamSchema, row: list[str]) -> bool:
    """Tell whether ``row`` has the stream's columns, numbers where numbers belong."""
    if len(row) != len(schema.columns):
        return False
    for column, text in zip(schema.columns, row, strict=True):
        if column.kind is ColumnKind.TEXT:
            continue
        try:
            float(text)  # INT columns too: what float() refuses is no number
        except ValueError:
            return False
    return True


class LogTail:
    """Reads the rows appended to a flight log's streams since the last :meth:`poll`.

    Only whole lines are taken; a line still being written is kept for the next poll.
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._follow = {
            name: _Follow(s, self.directory / s.file_name) for name, s in STREAMS.items()
        }

    def latest(self, stream: str) -> dict[str, str] | None:
        """Return the newest row of ``stream`` as column name -> text, or None."""
        return self._follow[stream].latest

    def rows(self, stream: str) -> int:
        """Rows of ``stream`` read so far."""
        return self._follow[stream].rows

    def poll(self) -> TailUpdate:
        """Read whatever was appended."""
        new_rows: dict[str, int] = {}
        events: list[tuple[str, str, str]] = []
        for name, f in self._follow.items():
            try:
                with f.path.open("rb") as fh:
                    fh.seek(f.offset)
                    data = fh.read()
            except FileNotFoundError:
                continue
            if not data:
                continue
            f.offset += len(data)
            text = f.partial + data.decode(errors="replace")
            cut = text.rfind("\n") + 1
            f.partial = text[cut:]
            count = 0
            for row in csv.reader(io.StringIO(text[:cut])):
                if not f.header_seen:
                    f.header_seen = True
                    continue
                if not _well_formed(f.schema, row):
                    f.bad_rows += 1
                    continue
                f.latest = dict(zip(f.schema.column_names, row, strict=True))
                count += 1
                if name == "events":
                    events.append((row[0], row[1], row[2]))
            f.rows += count
            if count:
                new_rows[name] = count
        return TailUpdate(new_rows, tuple(events))
