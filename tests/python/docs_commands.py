"""The commands the README and the docs show, as a reader would copy them (pure).

A command is a line of a fenced code block that starts with ``uavarm``, ``.venv/bin/...``
(uavarm, pio, python) or ``make`` (a leading ``$ `` prompt is dropped; in a block with
prompts, only the prompted lines are commands, the rest is their output), and every
backticked ``.venv/bin/...`` span in a table row of the README. A trailing ``# comment`` is
not part of the command.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
_COMMAND = re.compile(r"^((?:\.venv/bin/)?(?:uavarm|pio|python)\b.*|make\s.*)$")
_TABLE_SPAN = re.compile(r"`(\.venv/bin/[^`]+)`")


@dataclass(frozen=True)
class DocCommand:
    """One command as written, where it is written, and the output lines shown below it."""

    path: str  # relative to the repository
    line: int
    text: str
    shown_output: tuple[str, ...] = ()


def _strip_comment(text: str) -> str:
    return re.sub(r"\s+#.*$", "", text).strip()


def _fence_commands(path: str, start: int, lines: list[str]) -> list[DocCommand]:
    prompted = any(ln.startswith("$ ") for ln in lines)
    found: list[DocCommand] = []
    for i, raw in enumerate(lines):
        text = raw.strip()
        if prompted:
            if not text.startswith("$ "):
                continue
            text = text[2:]
        if not _COMMAND.match(text):
            continue
        output: list[str] = []
        if prompted:
            for nxt in lines[i + 1 :]:
                if nxt.startswith("$ "):
                    break
                output.append(nxt.rstrip())
        found.append(DocCommand(path, start + i, _strip_comment(text), tuple(output)))
    return found


def commands_in(path: Path, root: Path = REPO) -> list[DocCommand]:
    """Return the commands of one Markdown file, in order (paths relative to ``root``)."""
    rel = str(path.relative_to(root))
    lines = path.read_text().splitlines()
    found: list[DocCommand] = []
    fence_start: int | None = None
    for n, line in enumerate(lines, 1):
        if line.startswith("```"):
            if fence_start is None:
                fence_start = n
            else:
                found += _fence_commands(rel, fence_start + 1, lines[fence_start:n - 1])
                fence_start = None
            continue
        if fence_start is None and line.startswith("|") and path.name == "README.md":
            # README tables show commands in backticks; in prose, backticks name things.
            found += [DocCommand(rel, n, span) for span in _TABLE_SPAN.findall(line)]
    return found


def documented_commands() -> list[DocCommand]:
    """Every command of the README and of docs/*.md."""
    files = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    return [c for f in files for c in commands_in(f)]
