"""The run cache: one JSON summary (and an .npz of error traces) per finished run.

A run's key is a SHA-256 of everything its outcome depends on: the scenario's full content
(every parameter, defaults included, as its ``repr``), the method and its options, the seed,
the flight's duration and mode, the model file's content hash, and the code version (a hash
of the Python sources of the simulator, host and protocol packages and of the native firmware
binary). Change any of them and the run is redone; interrupt a sweep and the finished runs
are found again. Writes are atomic (temporary file + rename), so an interrupted write never
leaves a half file that looks finished.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.paths import checkout_root, package_dir, work_dir

DEFAULT_CACHE_DIR = work_dir() / "build" / "experiments"
# What the outcome of a flight depends on besides its inputs (not the other CLI commands).
CODE_DIRS = ("sim", "host", "protocol")
# Parts of those a flight never imports (the board uploader, the link self-test).
CODE_EXCLUDED = ("host/flash", "host/loopback", "sim/servos/serve.py")
CODE_FILES = ("uavarm/config.py",)
# Of this package only the modules that shape a run's stored summary count; tables, figures
# and documents are made from the summaries and may change without redoing any flight.
EXPERIMENT_DIR = "sim/experiments"
EXPERIMENT_RUN_FILES = ("metrics.py", "window.py", "runs.py", "methods.py")
CACHE_FORMAT = 1


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def _firmware_binary() -> tuple[Path, ...]:
    """Return the native firmware a flight runs, when a checkout has one."""
    root = checkout_root()
    return (root / ".pio" / "build" / "native" / "program",) if root is not None else ()


def _source_dirs(root: Path | None) -> dict[str, Path]:
    """Where the hashed sources are: a tree laid out like the repository, or the packages."""
    names = (*CODE_DIRS, "uavarm")
    if root is not None:
        return {name: root / name for name in names}
    return {name: package_dir(name) for name in CODE_DIRS} | {"uavarm": package_dir("")}


def code_version(root: Path | None = None, extra_files: Iterable[Path] | None = None) -> str:
    """Hash the Python sources a flight runs and ``extra_files`` (those present).

    ``root``: a tree laid out like the repository (None: the sources the packages are
    imported from); ``extra_files`` None: the native firmware binary.

    That is every ``*.py`` under ``CODE_DIRS`` but ``CODE_EXCLUDED`` (of ``sim/experiments``
    only ``EXPERIMENT_RUN_FILES``), the ``CODE_FILES`` and by default the native firmware
    binary.
    """
    dirs = _source_dirs(root)
    h = hashlib.sha256()
    for d in CODE_DIRS:
        base = dirs[d]
        if not base.is_dir():
            continue
        for p in sorted(base.rglob("*.py")):
            if "__pycache__" in p.parts or p.is_symlink():
                continue
            rel = Path(d) / p.relative_to(base)
            if rel.parent.as_posix() == EXPERIMENT_DIR and p.name not in EXPERIMENT_RUN_FILES:
                continue
            if any(
                rel.as_posix() == x or rel.as_posix().startswith(x + "/") for x in CODE_EXCLUDED
            ):
                continue
            h.update(str(rel).encode())
            h.update(p.read_bytes())
    for name in CODE_FILES:
        top, _, rest = name.partition("/")
        f = dirs[top] / rest
        if f.is_file():
            h.update(name.encode())
            h.update(f.read_bytes())
    for f in _firmware_binary() if extra_files is None else extra_files:
        if f.is_file():
            h.update(f.name.encode())
            h.update(file_sha256(f).encode())
    return h.hexdigest()[:16]


def run_key(fields: dict[str, Any]) -> str:
    """Stable key of a run from its describing fields (canonical JSON, SHA-256)."""
    text = json.dumps({"format": CACHE_FORMAT, **fields}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _atomic_write(path: Path, write: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class RunCache:
    """Finished runs under ``root/runs/<key[:2]>/<key>.json`` (+ ``.npz`` traces)."""

    root: Path = DEFAULT_CACHE_DIR

    def _base(self, key: str) -> Path:
        return self.root / "runs" / key[:2] / key

    def has(self, key: str) -> bool:
        """Tell whether the run's summary is stored (and readable)."""
        return self.load(key) is not None

    def load(self, key: str) -> dict[str, Any] | None:
        """Return the stored summary, or None when missing or unreadable (then it is redone)."""
        p = self._base(key).with_suffix(".json")
        try:
            data = json.loads(p.read_text())
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and data.get("key") == key else None

    def save(self, key: str, summary: dict[str, Any], traces: dict[str, np.ndarray]) -> None:
        """Store a finished run: traces first, the summary (the "finished" mark) last."""
        base = self._base(key)
        _atomic_write(base.with_suffix(".npz"), lambda fh: np.savez_compressed(fh, **traces))  # type: ignore[arg-type]
        text = json.dumps({**summary, "key": key}, indent=1, allow_nan=False)
        _atomic_write(base.with_suffix(".json"), lambda fh: fh.write(text.encode()))

    def traces(self, key: str) -> dict[str, np.ndarray] | None:
        """Return a run's error traces (None when missing or unreadable)."""
        p = self._base(key).with_suffix(".npz")
        try:
            with np.load(p) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError):
            return None
