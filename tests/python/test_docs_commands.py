"""Every command the README and the docs show runs as written (issue 16).

Each documented command (tests/python/docs_commands.py finds them) has one entry in
``RECIPES`` saying how it is checked:

- ``Run``: run as written, in a scratch directory holding a copy of configs/ (placeholders
  such as ``PORT`` or ``[--json]`` are replaced by what a reader would type), expecting the
  documented exit code and, where the docs show it, the documented output line;
- ``WithDaemon``: the same, against a running ``uavarm daemon`` on the native firmware and
  virtual servos (the arm commands reach the daemon through its default control socket);
- ``NoBoard``: needs the board; run in the form that stops on its own (``--once``...), it
  must end in one clear line, no traceback;
- ``Covered``: a named test runs it (that file must mention where it comes from);
- ``Slow``: minutes of simulation or the whole test suite; run only with
  ``UAVARM_DOCS_SLOW=1`` (``make docs-commands``).

A command in the docs without an entry, or an entry no document shows, fails the test: the
docs cannot drift from what is checked.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from docs_commands import REPO, DocCommand, commands_in, documented_commands
from sil_rig import firmware, model, needs_native

__all__ = ["firmware", "model"]  # fixtures, used by name

UAVARM = REPO / ".venv" / "bin" / "uavarm"
SLOW = os.environ.get("UAVARM_DOCS_SLOW") == "1"


@dataclass(frozen=True)
class Run:
    """Run the command; ``replace`` maps placeholders to what a reader types."""

    replace: tuple[tuple[str, str], ...] = ()
    exit_code: int = 0
    # What it needs first: "native" (the SIL build), "model", "flight_log", "bad_toml",
    # "daemon_toml".
    needs: tuple[str, ...] = ()
    server: str | None = None  # it runs until stopped: wait for this on stdout, then stop
    stop_after_s: float | None = None  # it runs until stopped: SIGTERM after this long
    in_repo: bool = False  # run in the checkout itself (it reads platformio.ini there)


@dataclass(frozen=True)
class WithDaemon:
    """Run against a running daemon (SIL firmware, virtual servos, default socket)."""

    replace: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class NoBoard:
    """Needs the board: run ``as_run`` (stops by itself); one clear line, no traceback."""

    as_run: str
    exit_codes: tuple[int, ...] = (1, 2)


@dataclass(frozen=True)
class Covered:
    """Run by the named test."""

    test_file: str


@dataclass(frozen=True)
class Slow:
    """Minutes long: run only with UAVARM_DOCS_SLOW=1, in order with its chain."""

    replace: tuple[tuple[str, str], ...] = ()
    in_repo: bool = False  # run in the repository itself (make targets)
    chain: str = ""  # commands of one chain share a scratch directory
    why: str = ""


Recipe = Run | WithDaemon | NoBoard | Covered | Slow

_LOG = "flight-logs/flight-20261213-150000"

RECIPES: dict[str, Recipe] = {
    # README
    "make demo": Slow(in_repo=True, why="the main job: minutes of whole-stack flights"),
    "make test": Covered(".ci/run"),
    ".venv/bin/pio run -e opencm904": Run(in_repo=True),
    ".venv/bin/uavarm flash": NoBoard(".venv/bin/uavarm flash --port /dev/uavarm-no-board"),
    ".venv/bin/uavarm daemon --port auto --model model.json --flight-stack udp://127.0.0.1:PORT":
        Covered("tests/python/test_daemon_readme.py"),
    ".venv/bin/uavarm arm torque on": WithDaemon(),
    ".venv/bin/uavarm arm move --joints 0.5 2.6 --duration 1.5": WithDaemon(),
    ".venv/bin/uavarm monitor --port auto": NoBoard(
        ".venv/bin/uavarm monitor --port auto --once --wait 0.5"),
    ".venv/bin/uavarm loopback --sil --count 10000 --garbage 0.001": Run(needs=("native",)),
    ".venv/bin/uavarm sim --config configs/thesis_x_swing.toml --compensation none": Run(
        needs=("native",)),
    ".venv/bin/uavarm identify LOG_DIR... --out model.json": Slow(
        replace=(("LOG_DIR...", "ident/s11 ident/s12"),), chain="identification",
        why="the structure search takes a minute or more"),
    ".venv/bin/uavarm compare": Slow(why="every method on every default scenario"),
    ".venv/bin/uavarm limits --out docs/results.md": Slow(
        why="306 flights; writes docs/results.md in the scratch directory"),
    ".venv/bin/uavarm arm ik --point 0.15 0 -0.2 --json": Run(),
    ".venv/bin/uavarm bench": Slow(why="benchmarks take minutes"),
    ".venv/bin/uavarm sim servos --pty": Run(server=r"/dev/pts/"),
    # docs/cli.md
    "uavarm sim --config configs/thesis_x_swing.toml --compensation thesis --model model.jsn":
        Run(exit_code=2),
    "uavarm identify logs/flight-1 --out /proc/nope/model.json": Run(exit_code=2),
    "uavarm sim --config bad.toml": Run(exit_code=2, needs=("bad_toml",)),
    "uavarm daemon --port /dev/ttyACM0 --model model.json --print-config > daemon.toml": Run(
        needs=("model",)),
    "uavarm daemon --config daemon.toml": Run(needs=("model", "daemon_toml"), stop_after_s=2.0),
    "uavarm limits --out docs/results.md": Slow(why="as in the README"),
    # docs/daemon.md
    "uavarm daemon --port auto --model model.json --flight-stack udp://127.0.0.1:14650":
        Covered("tests/python/test_daemon_startup.py"),
    "uavarm daemon --model model.json": Covered("tests/python/test_daemon_startup.py"),
    "uavarm daemon --config /etc/uavarm/daemon.toml": Covered(
        "tests/python/test_daemon_startup.py"),
    "uavarm monitor --port auto": NoBoard("uavarm monitor --port auto --once --wait 0.5"),
    f"uavarm log info {_LOG}": Run(needs=("flight_log",)),
    f"uavarm log plot {_LOG} --out flight.png": Run(needs=("flight_log",)),
    "uavarm arm torque on": WithDaemon(),
    "uavarm arm move --joints 0.5 2.6 --duration 1.5": WithDaemon(),
    "uavarm arm move --joints 30 150 --deg --speed 45": WithDaemon(),
    "uavarm arm move --point 0.15 0 -0.2 --branch nearest": WithDaemon(),
    "uavarm arm stop [--freeze]": WithDaemon(replace=(("[--freeze]", "--freeze"),)),
    "uavarm arm clear-faults [FAULT...]": WithDaemon(replace=(("[FAULT...]", ""),)),
    "uavarm arm torque off": WithDaemon(),
    "uavarm arm status [--json]": WithDaemon(replace=(("[--json]", "--json"),)),
    # docs/flight-stack.md, docs/identification.md: the MAVLink adapter (issue 19)
    "uavarm daemon --model model.json --flight-stack \"mavlink:///dev/ttyUSB0:921600?user=udpout:"
    "127.0.0.1:14541&thrust_n=60\"": NoBoard(
        "uavarm daemon --model model.json --flight-stack \"mavlink:///dev/ttyUSB0:921600?user="
        "udpout:127.0.0.1:14541&thrust_n=60\""),
    "uavarm daemon --model model.json --flight-stack \"mavlink://udpin:127.0.0.1:14540?user="
    "udpout:127.0.0.1:14541\"": Covered("tests/python/test_mavlink_adapter.py"),
    "uavarm identify --uav-only --uav-log ../shared/px4-logs/px4-quad-sample.ulg": Covered(
        "tests/python/test_ulog_reader.py"),
    "uavarm identify flight-logs/flight-20270101-120000 --uav-log 12_00_00.ulg --out model.json":
        NoBoard("uavarm identify flight-logs/flight-20270101-120000 --uav-log 12_00_00.ulg "
                "--out model.json"),
    "uavarm compare --seeds 4 --json --model model.json": Slow(why="every method, four seeds"),
    "uavarm compare --seeds 4 --json --model model.json --flight-stack mavlink": Slow(
        why="every method, four seeds, over MAVLink"),
    # docs/identification.md: one chain, in order
    ".venv/bin/uavarm sim --config configs/ident_random_both.toml --compensation none --seed 11"
    " --log-dir ident/s11": Slow(chain="identification", why="a 60 s flight"),
    ".venv/bin/uavarm sim --config configs/ident_random_both.toml --compensation none --seed 12"
    " --log-dir ident/s12": Slow(chain="identification", why="a 60 s flight"),
    ".venv/bin/uavarm identify ident/s11 ident/s12 --out model.json": Slow(
        chain="identification", why="the structure search takes a minute or more"),
    ".venv/bin/python scripts/feedforward_check.py --methods none,feedforward,oracle,thesis"
    " --model model.json": Slow(chain="identification", in_repo=False,
                                why="whole-stack flights of every method"),
    # docs/performance.md: the identify row (issue 22), one chain
    ".venv/bin/uavarm sim --config configs/ident_random_both.toml --compensation none --seed 11"
    " --log-dir perf/s11": Slow(chain="performance", why="a 60 s flight"),
    ".venv/bin/python -m cProfile -o identify.prof -m uavarm identify perf/s11 --out model.json":
        Slow(chain="performance", why="needs the flight before it"),
    ".venv/bin/uavarm bench --only identify": Slow(why="flies its own 60 s log first"),
    # docs/performance.md: the sim row (issue 22)
    ".venv/bin/python -m cProfile -o sim.prof bench/sim_speed.py --duration 20": Run(
        replace=((" bench/", f" {REPO}/bench/"),)),
    ".venv/bin/python bench/sim_speed.py --duration 20": Run(
        replace=((" bench/", f" {REPO}/bench/"),)),
    ".venv/bin/uavarm bench --only sim --json": Run(),
    # docs/performance.md: the loopback rows (issue 22)
    ".venv/bin/uavarm loopback --sil --count 10000": Run(needs=("native",)),
    ".venv/bin/uavarm bench --only loopback --json": Slow(
        why="two 10 000-command loopbacks and a pty baseline"),
    # docs/performance.md: the host row (issue 22)
    ".venv/bin/uavarm bench --only host --json": Run(),
    ".venv/bin/python bench/host_cycle.py": Run(replace=((" bench/", f" {REPO}/bench/"),)),
}  # fmt: skip

DOCUMENTED = documented_commands()


def _argv(text: str, replace: tuple[tuple[str, str], ...]) -> str:
    for old, new in replace:
        text = text.replace(old, new)
    # `.venv/bin/X` is the repository's venv; a bare `uavarm` is the same program.
    text = text.replace(".venv/bin/", f"{REPO / '.venv' / 'bin'}/")
    if text.startswith("uavarm "):
        text = f"{UAVARM} {text[len('uavarm '):]}"
    if text.startswith(f"{REPO / '.venv' / 'bin' / 'python'} scripts/"):
        text = text.replace(" scripts/", f" {REPO / 'scripts'}/", 1)
    return text


def _check_clean(result: subprocess.CompletedProcess[str], cmd: DocCommand) -> None:
    out = result.stdout + result.stderr
    assert "Traceback" not in out, f"{cmd.path}:{cmd.line}: {cmd.text}\n{out}"


@dataclass
class Scratch:
    """A scratch directory the way a reader's checkout looks: configs/ beside them."""

    root: Path
    made: set[str] = field(default_factory=set)

    def run(self, shell: str, timeout_s: float = 300.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run(shell, shell=True, cwd=self.root, capture_output=True, text=True,
                              timeout=timeout_s, env=dict(os.environ))  # fmt: skip


@pytest.fixture
def scratch(tmp_path: Path) -> Scratch:
    root = tmp_path / "reader"  # apart from what fixtures write into tmp_path
    shutil.copytree(REPO / "configs", root / "configs")
    return Scratch(root)


def test_every_documented_command_has_a_recipe_and_every_recipe_a_document() -> None:
    shown = {c.text for c in DOCUMENTED}
    missing = [f"{c.path}:{c.line}: {c.text}" for c in DOCUMENTED if c.text not in RECIPES]
    assert not missing, "documented commands nobody checks:\n" + "\n".join(missing)
    stale = sorted(set(RECIPES) - shown)
    assert not stale, f"recipes for commands no document shows: {stale}"


def test_covered_commands_are_run_by_the_named_test() -> None:
    for cmd in DOCUMENTED:
        recipe = RECIPES[cmd.text]
        if isinstance(recipe, Covered):
            text = (REPO / recipe.test_file).read_text()
            assert "make test" in text or Path(cmd.path).stem in text, (cmd, recipe)


def _prepare(scratch: Scratch, needs: tuple[str, ...], request: pytest.FixtureRequest) -> None:
    if "bad_toml" in needs:
        (scratch.root / "bad.toml").write_text('[arm]\nm3_kg = "heavy"\n')
    if "model" in needs:
        shutil.copy(request.getfixturevalue("model"), scratch.root / "model.json")
    if "daemon_toml" in needs:
        made = scratch.run(f"{UAVARM} daemon --port /dev/ttyACM0 --model model.json "
                           "--print-config > daemon.toml")  # fmt: skip
        assert made.returncode == 0, made.stderr
    if "flight_log" in needs:
        flown = scratch.run(f"{UAVARM} sim --config configs/thesis_x_swing.toml "
                            f"--compensation none --duration 3 --log-dir {_LOG} -q")  # fmt: skip
        assert flown.returncode == 0, flown.stderr


def _run_until_stopped(scratch: Scratch, shell: str, recipe: Run) -> tuple[int, str]:
    proc = subprocess.Popen(shell, shell=True, cwd=scratch.root, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    assert proc.stdout is not None
    try:
        if recipe.server is not None:
            first = proc.stdout.readline()
            assert recipe.server in first, first
        else:
            time.sleep(recipe.stop_after_s or 0.0)
            assert proc.poll() is None, proc.communicate()
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    return proc.returncode, out + err


FAST = [c for c in DOCUMENTED if isinstance(RECIPES.get(c.text), Run | NoBoard)]


@pytest.mark.parametrize("cmd", FAST, ids=[f"{c.path}:{c.line}" for c in FAST])
def test_documented_command_runs(
    cmd: DocCommand, scratch: Scratch, request: pytest.FixtureRequest
) -> None:
    recipe = RECIPES[cmd.text]
    if isinstance(recipe, NoBoard):
        result = scratch.run(_argv(recipe.as_run, ()), timeout_s=120)
        _check_clean(result, cmd)
        assert result.returncode in recipe.exit_codes, result
        assert len(result.stderr.strip().splitlines()) >= 1
        return
    assert isinstance(recipe, Run)
    if {"native", "flight_log"} & set(recipe.needs) and needs_native.args[0]:
        pytest.skip(needs_native.kwargs["reason"])
    _prepare(scratch, recipe.needs, request)
    if recipe.in_repo:
        scratch = Scratch(REPO)
    shell = _argv(cmd.text, recipe.replace)
    if recipe.server is not None or recipe.stop_after_s is not None:
        code, out = _run_until_stopped(scratch, shell, recipe)
        assert "Traceback" not in out, out
        assert code in (0, -signal.SIGTERM), out
        return
    result = scratch.run(shell)
    _check_clean(result, cmd)
    assert result.returncode == recipe.exit_code, f"{cmd.text}\n{result.stdout}{result.stderr}"
    if cmd.shown_output:  # the docs show what it prints: it must print that
        printed = (result.stdout + result.stderr).strip().splitlines()
        assert printed == list(cmd.shown_output), (printed, cmd.shown_output)


@pytest.fixture
def running_daemon(tmp_path: Path, firmware: Path, model: Path) -> Iterator[None]:
    """``uavarm daemon`` on the SIL firmware, its control socket the default one."""
    daemon = subprocess.Popen(
        [str(UAVARM), "daemon", "--port", str(firmware), "--model", str(model),
         "--log-dir", str(tmp_path / "logs"), "--flight-stack", "udp://127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    socket_path = Path(os.environ["RUNTIME_DIRECTORY"]) / "control.sock"
    deadline = time.monotonic() + 60
    while not socket_path.exists():
        assert daemon.poll() is None and time.monotonic() < deadline, daemon.communicate()
        time.sleep(0.05)
    try:
        yield
    finally:
        daemon.terminate()
        _, err = daemon.communicate(timeout=30)
        assert daemon.returncode == 0, err


@needs_native
def test_documented_arm_commands_run_against_a_daemon(
    running_daemon: None, scratch: Scratch
) -> None:
    cmds = [c for c in DOCUMENTED if isinstance(RECIPES[c.text], WithDaemon)]
    status = _argv("uavarm arm status --json", ())
    deadline = time.monotonic() + 60
    while '"up"' not in scratch.run(status).stdout:
        assert time.monotonic() < deadline, "the daemon's link never came up"
        time.sleep(0.2)
    # Virtual servos answering late on a loaded machine latch NO_REPLY at start-up.
    assert scratch.run(_argv("uavarm arm clear-faults", ())).returncode == 0
    for cmd in cmds:
        recipe = RECIPES[cmd.text]
        assert isinstance(recipe, WithDaemon)
        result = scratch.run(_argv(cmd.text, recipe.replace), timeout_s=60)
        _check_clean(result, cmd)
        assert result.returncode == 0, f"{cmd.path}:{cmd.line}: {cmd.text}\n{result.stderr}"


SLOW_CMDS = [c for c in DOCUMENTED if isinstance(RECIPES.get(c.text), Slow)]


@pytest.mark.skipif(not SLOW, reason="minutes long: make docs-commands (UAVARM_DOCS_SLOW=1)")
def test_slow_documented_commands_run(tmp_path: Path) -> None:
    chains: dict[str, Scratch] = {}
    for cmd in SLOW_CMDS:
        recipe = RECIPES[cmd.text]
        assert isinstance(recipe, Slow)
        if recipe.in_repo:
            where = Scratch(REPO)
        else:
            key = recipe.chain or f"{cmd.path}:{cmd.line}"
            if key not in chains:
                root = tmp_path / f"chain{len(chains)}"
                shutil.copytree(REPO / "configs", root / "configs")
                chains[key] = Scratch(root)
            where = chains[key]
        result = where.run(_argv(cmd.text, recipe.replace), timeout_s=3600)
        _check_clean(result, cmd)
        assert result.returncode == 0, f"{cmd.path}:{cmd.line}: {cmd.text}\n{result.stderr}"


def test_the_extraction_reads_prompts_comments_and_tables(tmp_path: Path) -> None:
    doc = tmp_path / "x.md"
    doc.write_text("intro `uavarm not-a-command`\n"
                   "```\n$ uavarm sim --config a.toml   # why\nuavarm sim: a.toml: bad\n"
                   "$ make demo\n```\n"
                   "```\nuavarm arm fk --theta 0 3\nnot a command\n```\n")  # fmt: skip
    found = commands_in(doc, root=tmp_path)
    assert [(c.line, c.text, c.shown_output) for c in found] == [
        (3, "uavarm sim --config a.toml", ("uavarm sim: a.toml: bad",)),
        (5, "make demo", ()),
        (8, "uavarm arm fk --theta 0 3", ()),
    ]
