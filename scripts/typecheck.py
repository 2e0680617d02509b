#!/usr/bin/env python3
"""Type-check the ``uavarm`` package with mypy (``make lint`` runs this).

The import packages map onto the repository's top-level folders (``uavarm.host`` is
``host/``, see pyproject.toml's ``package-dir``); mypy has no such mapping and names modules
after the directories it finds them in. So the package is mirrored, as copies (no links),
into ``build/typecheck/uavarm/`` in the layout Python imports it with, mypy checks the
mirror with the project's settings, and its messages are printed with the repository's own
paths (``host/daemon/loop.py:12: ...``). Unchanged files keep their modification times, so
mypy's incremental cache (beside the mirror) stays valid between runs.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MIRROR = ROOT / "build" / "typecheck"
# Mirror path (under MIRROR) -> source folder, the same mapping as pyproject's package-dir.
PACKAGE_DIRS = {
    "uavarm": "uavarm",
    "uavarm/host": "host",
    "uavarm/sim": "sim",
    "uavarm/protocol": "protocol",
    "uavarm/configs": "configs",
}


def _source_files() -> dict[Path, Path]:
    """Map every mirror file to its source (Python files and typing markers only)."""
    files: dict[Path, Path] = {}
    for mirror_dir, source_dir in PACKAGE_DIRS.items():
        base = ROOT / source_dir
        for src in base.rglob("*"):
            if src.suffix not in (".py", ".pyi") and src.name != "py.typed":
                continue
            if "__pycache__" in src.parts or not src.is_file():
                continue
            rel = src.relative_to(base)
            # A mapped subpackage's folder is mirrored by its own entry, not its parent's.
            if mirror_dir == "uavarm" and rel.parts[0] in ("host", "sim", "protocol", "configs"):
                continue
            files[MIRROR / mirror_dir / rel] = src
    return files


def sync_mirror() -> None:
    """Make the mirror hold exactly the current sources (copies with their mtimes)."""
    wanted = _source_files()
    for target, src in wanted.items():
        st = src.stat()
        if target.is_file():
            tt = target.stat()
            if tt.st_size == st.st_size and tt.st_mtime_ns == st.st_mtime_ns:
                continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, target)
    package_root = MIRROR / "uavarm"
    if package_root.is_dir():
        for path in sorted(package_root.rglob("*"), reverse=True):
            if path.is_file() and path not in wanted:
                path.unlink()
            elif path.is_dir() and not any(path.iterdir()):
                path.rmdir()


def _to_source_path(line: str) -> str:
    """Rewrite a mirror path at the start of a mypy message to the repository's path."""
    m = re.match(r"^(uavarm/[^:]+)(:.*)$", line)
    if not m:
        return line
    path = m.group(1)
    for mirror_dir, source_dir in sorted(PACKAGE_DIRS.items(), key=lambda kv: -len(kv[0])):
        if path.startswith(mirror_dir + "/"):
            return f"{source_dir}/{path[len(mirror_dir) + 1:]}{m.group(2)}"
    return line


def main(argv: list[str]) -> int:
    """Sync the mirror, run mypy on it, print its messages with source paths."""
    sync_mirror()
    cmd = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
           "--cache-dir", str(MIRROR / ".mypy_cache"), *argv, "uavarm"]  # fmt: skip
    result = subprocess.run(cmd, cwd=MIRROR, capture_output=True, text=True)
    for line in (result.stdout + result.stderr).splitlines():
        print(_to_source_path(line))
    return result.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
