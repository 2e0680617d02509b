"""Generate every protocol artefact from ``protocol/schema.toml``, or check they are current.

The outputs also depend on the runtime sources in ``protocol/runtime/`` (copied or named by
digest), so an edit there is regenerated and checked like a schema edit.

Usage: ``python -m uavarm.protocol.codegen [--check] [--root DIR] [--schema FILE]``.
``--check`` writes nothing and exits 1 listing each stale, missing or extra file.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

from uavarm.paths import work_dir

from .gen_cpp import generate_cpp, generate_params, generate_wire
from .gen_docs import generate_tables, splice
from .gen_python import generate_python
from .gen_vectors import build_vectors, cpp_include, hex_file
from .schema import SchemaError, load_schema

# The checkout the generated files go into (a development tool: it writes the tree).
REPO_ROOT = work_dir()
PY_OUT = "protocol/messages.py"
CPP_OUT = "protocol/generated/cpp/uavarm_protocol.hpp"
WIRE_OUT = "protocol/generated/cpp/uavarm_wire.hpp"
PARAMS_OUT = "protocol/generated/cpp/uavarm_params.hpp"
# The generators' runtime code: real sources the outputs import (Python) or copy (C++).
RUNTIME_PY = "protocol/runtime/prelude.py"
RUNTIME_CPP = "protocol/runtime/wire.hpp"
INC_OUT = "protocol/generated/cpp/uavarm_protocol_vectors.inc"
VECTOR_DIR = "protocol/vectors"
DOC_OUT = "docs/protocol.md"


@dataclass(frozen=True)
class Outputs:
    """Every generated file (path relative to the root -> text) and files to delete."""

    files: dict[str, str]
    extra: tuple[str, ...]  # files in the vector folder that no message produces


def _runtime_source(root: Path, rel: str) -> str:
    path = root / rel
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise SchemaError(f"runtime source missing: {path}") from exc


def digest(text: str) -> str:
    """First 12 hex digits of the SHA-256 of ``text`` (names a runtime source's version)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def render(root: Path, schema_path: Path) -> Outputs:
    """Return what the generator would write under ``root``.

    The outputs depend on the schema and on the runtime sources under ``root``: the C++
    runtime is copied, the Python one is named by its digest, so a runtime edit without
    regenerating leaves the outputs stale.
    """
    schema = load_schema(schema_path)
    vectors = build_vectors(schema)
    prelude = _runtime_source(root, RUNTIME_PY)
    wire = _runtime_source(root, RUNTIME_CPP)
    files = {
        PY_OUT: generate_python(schema, digest(prelude)),
        CPP_OUT: generate_cpp(schema),
        WIRE_OUT: generate_wire(wire),
        PARAMS_OUT: generate_params(schema),
        INC_OUT: cpp_include(schema, vectors),
    }
    for v in vectors:
        files[f"{VECTOR_DIR}/{v.file_name}"] = hex_file(v)
    doc_path = root / DOC_OUT
    if doc_path.exists():
        files[DOC_OUT] = splice(doc_path.read_text(encoding="utf-8"), generate_tables(schema))
    vec_dir = root / VECTOR_DIR
    existing = sorted(p.name for p in vec_dir.glob("*.hex")) if vec_dir.is_dir() else []
    extra = tuple(f"{VECTOR_DIR}/{n}" for n in existing if f"{VECTOR_DIR}/{n}" not in files)
    return Outputs(files, extra)


def stale_files(root: Path, outputs: Outputs) -> list[str]:
    """Files under ``root`` that differ from ``outputs`` (missing, changed or extra)."""
    stale = []
    for rel, text in outputs.files.items():
        path = root / rel
        if not path.exists():
            stale.append(f"{rel} (missing)")
        elif path.read_text(encoding="utf-8") != text:
            stale.append(f"{rel} (differs)")
    stale += [f"{rel} (no longer generated)" for rel in outputs.extra]
    return stale


def write_outputs(root: Path, outputs: Outputs) -> list[str]:
    """Write every changed file, delete extra vectors; return what changed."""
    changed = []
    for rel, text in outputs.files.items():
        path = root / rel
        if path.exists() and path.read_text(encoding="utf-8") == text:
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        changed.append(rel)
    for rel in outputs.extra:
        (root / rel).unlink()
        changed.append(f"{rel} (deleted)")
    return changed


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m uavarm.protocol.codegen", description=__doc__)
    parser.add_argument("--check", action="store_true", help="only report stale files")
    parser.add_argument("--root", type=Path, default=REPO_ROOT, help="repository root")
    parser.add_argument("--schema", type=Path, default=None, help="schema file")
    args = parser.parse_args(argv)
    root: Path = args.root
    schema_path: Path = args.schema or root / "protocol" / "schema.toml"
    try:
        outputs = render(root, schema_path)
    except (SchemaError, ValueError) as exc:
        print(f"codegen: {exc}", file=sys.stderr)
        return 2
    if args.check:
        stale = stale_files(root, outputs)
        if stale:
            print("codegen: generated files are stale; run `make protocol`:", file=sys.stderr)
            for line in stale:
                print(f"  {line}", file=sys.stderr)
            return 1
        print(f"codegen: {len(outputs.files)} generated files are current")
        return 0
    changed = write_outputs(root, outputs)
    for rel in changed:
        print(f"codegen: wrote {rel}")
    if not changed:
        print("codegen: everything current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
