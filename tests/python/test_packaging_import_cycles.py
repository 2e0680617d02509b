"""No import circle between the project's Python modules (issue 21).

Every module of the packages pyproject.toml maps (``uavarm``, ``uavarm.host``, ``uavarm.sim``,
``uavarm.protocol``, ``uavarm.configs``) is read with ``ast``; its imports, at module level and
inside functions and classes alike (a late import is still a dependency), but not those under
``if TYPE_CHECKING:``, are resolved to the project's modules, relative ones included. An
import of a module is an edge to that module; ``from package import name`` is an edge to the
submodule ``package.name`` when there is one, else to the package. The graph must have no
cycle.

The parent packages a module's import runs (their ``__init__``) are not edges: re-exporting
submodules from a package is how the packages present themselves, and a cycle through them
only shows two packages using each other.
"""

from __future__ import annotations

import ast
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Source:
    """One module: its name, file, and whether it is a package's ``__init__``."""

    name: str
    path: Path
    is_package: bool


def project_modules(repo: Path = REPO) -> dict[str, Source]:
    """Map each module name to its source, through pyproject.toml's package-dir."""
    table = tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"]
    package_dir: dict[str, str] = table["package-dir"]
    # A folder mapped by its own entry is not also part of its parent's (uavarm.host is host/).
    mapped = {repo / folder for folder in package_dir.values()}
    modules: dict[str, Source] = {}
    for package, folder in package_dir.items():
        base = repo / folder
        for path in sorted(base.rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            rel = path.relative_to(base)
            if any(base / part in mapped for part in _prefixes(rel.parts[:-1])):
                continue
            parts = [*package.split("."), *rel.with_suffix("").parts]
            is_package = parts[-1] == "__init__"
            if is_package:
                parts.pop()
            name = ".".join(parts)
            modules[name] = Source(name, path, is_package)
    return modules


def _prefixes(parts: tuple[str, ...]) -> Iterator[Path]:
    for i in range(1, len(parts) + 1):
        yield Path(*parts[:i])


def _is_type_checking(test: ast.expr) -> bool:
    if isinstance(test, ast.Name):
        return test.id == "TYPE_CHECKING"
    return isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"


def _imports(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement, skipping the bodies of ``if TYPE_CHECKING:``."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for other in node.orelse:
                yield from _imports_in(other)
            continue
        yield from _imports_in(node)


def _imports_in(node: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    if isinstance(node, ast.Import | ast.ImportFrom):
        yield node
    yield from _imports(node)


def _known(name: str, modules: dict[str, Source]) -> str | None:
    """The project module ``name`` names, or its nearest enclosing one (None: not ours)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def dependencies(source: Source, modules: dict[str, Source]) -> set[str]:
    """Return the project modules ``source`` imports (see the module docstring)."""
    tree = ast.parse(source.path.read_text(), str(source.path))
    package = source.name if source.is_package else source.name.rpartition(".")[0]
    found: set[str] = set()
    for node in _imports(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            if node.level:
                up = package.split(".")
                up = up[: len(up) - (node.level - 1)]
                base = ".".join([*up, node.module] if node.module else up)
            else:
                base = node.module or ""
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                for alias in node.names
            ]
        for target in targets:
            known = _known(target, modules)
            if known is not None and known != source.name:
                found.add(known)
    return found


def import_graph(repo: Path = REPO) -> dict[str, set[str]]:
    """Return each project module's imports of project modules."""
    modules = project_modules(repo)
    return {name: dependencies(src, modules) for name, src in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Return the strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_the_modules_are_found_through_package_dir() -> None:
    modules = project_modules()
    assert modules["uavarm.host.daemon.loop"].path == REPO / "host" / "daemon" / "loop.py"
    assert modules["uavarm.sim"].is_package
    assert modules["uavarm.cli"].path == REPO / "uavarm" / "cli.py"
    assert not any(name.startswith(("uavarm.uavarm", "uavarm.tests")) for name in modules)


def test_imports_resolve_relative_late_and_type_checking_ones(tmp_path: Path) -> None:
    (tmp_path / "pyproject.toml").write_text(
        '[tool.setuptools]\npackage-dir = { "uavarm" = "uavarm", "uavarm.sim" = "sim" }\n'
    )
    (tmp_path / "uavarm").mkdir()
    (tmp_path / "uavarm" / "__init__.py").write_text("")
    (tmp_path / "uavarm" / "cli.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from uavarm.sim import world\n"
        "def run():\n    from uavarm.sim.world import World\n"
    )
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "__init__.py").write_text("")
    (tmp_path / "sim" / "world.py").write_text("from . import physics\nimport numpy\n")
    (tmp_path / "sim" / "physics.py").write_text(
        "from .world import World\nfrom uavarm import cli\n"
    )
    graph = import_graph(tmp_path)
    assert graph["uavarm.cli"] == {"uavarm.sim.world"}
    assert graph["uavarm.sim.world"] == {"uavarm.sim.physics"}
    assert graph["uavarm.sim.physics"] == {"uavarm.sim.world", "uavarm.cli"}
    assert cycles(graph) == [["uavarm.cli", "uavarm.sim.physics", "uavarm.sim.world"]]


def test_no_module_imports_itself_around_a_circle() -> None:
    assert cycles(import_graph()) == []
