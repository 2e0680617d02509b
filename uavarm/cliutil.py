"""What every ``uavarm`` subcommand shares: exit codes, bad input, -v/-q, --json, progress.

See docs/cli.md for the conventions; this module implements them, with the TOML output of
``--print-config``.

Bad input ends in one line on stderr, ``uavarm <command>: <what is wrong>``, and exit code 2,
never a traceback. A command raises :class:`UsageError` (or :class:`uavarm.config.ConfigError`)
and :func:`run_guarded` turns it into that line; it does the same for an ``OSError`` about a
path the user gave (a missing file, a directory where a file belongs, no permission). Output
paths are checked with :func:`check_output_file` / :func:`check_output_dir` before a command
starts its work, so a long run never fails at its end on an unwritable path, and nothing is
created or overwritten by the check itself.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavarm.config import ConfigError

# Re-exported: the commands take the exit codes from here with the rest of the CLI helpers.
from uavarm.exitcodes import EXIT_FAILED as EXIT_FAILED
from uavarm.exitcodes import EXIT_OK as EXIT_OK
from uavarm.exitcodes import EXIT_REFUSED as EXIT_REFUSED
from uavarm.exitcodes import EXIT_UNAVAILABLE as EXIT_UNAVAILABLE
from uavarm.exitcodes import EXIT_USAGE as EXIT_USAGE

# OSError kinds that, about a path the user gave, are input errors rather than bugs.
_PATH_ERRORS = (PermissionError, IsADirectoryError, NotADirectoryError, FileNotFoundError,
                FileExistsError)  # fmt: skip


# A parser, or an argument group of one: where an option is added.
Options = argparse._ActionsContainer


class UsageError(ValueError):
    """Bad input to a command: the message names the flag or file and what is wrong."""


# ----------------------------------------------------------------------------- exit codes


def _reason(exc: OSError) -> str:
    text = exc.strerror or str(exc)
    return text[:1].lower() + text[1:]


def _as_paths(value: object) -> list[Path]:
    if isinstance(value, (str, Path)):
        return [Path(value)] if str(value) else []
    if isinstance(value, (list, tuple)):
        return [Path(v) for v in value if isinstance(v, (str, Path)) and str(v)]
    return []


def _related(a: Path, b: Path) -> bool:
    """Tell whether ``a`` is ``b``, inside it, or one of its parent directories."""
    return a == b or b in a.parents or a in b.parents


def flag_names(parser: argparse.ArgumentParser | None) -> dict[str, str]:
    """Map each destination of ``parser`` (and its sub-parsers) to its longest option string."""
    names: dict[str, str] = {}
    if parser is None:
        return names
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                names.update(flag_names(sub))
        elif action.option_strings:
            names[action.dest] = max(action.option_strings, key=len)
    return names


def path_error_message(
    exc: OSError, args: argparse.Namespace | None, flags: Mapping[str, str]
) -> str | None:
    """Describe an OSError about a path the user gave, or return None when it is not one.

    The path is the user's when the error's file name is one of the path-like values in
    ``args``, lies inside one, or is a parent directory of one (a directory that could not be
    created for it). Errors about any other path are bugs or missing parts and stay visible.
    """
    if args is None or not (isinstance(exc, _PATH_ERRORS) or exc.errno == errno.EROFS):
        return None
    named = [Path(os.path.abspath(os.fsdecode(f))) for f in (exc.filename, exc.filename2)
             if isinstance(f, (str, bytes, os.PathLike)) and f]  # fmt: skip
    for dest, value in vars(args).items():
        for given in _as_paths(value):
            absolute = Path(os.path.abspath(given))
            for f in named:
                if _related(f, absolute):
                    flag = flags.get(dest)
                    where = f"{flag} {given}" if flag else str(given)
                    detail = "" if f == absolute else f" ({f})"
                    return f"{where}: {_reason(exc)}{detail}"
    return None


def run_guarded(
    command: str,
    run: Callable[[], int],
    args: argparse.Namespace | None = None,
    parser: argparse.ArgumentParser | None = None,
) -> int:
    """Run a command; bad input becomes one line on stderr and exit code 2.

    Handled: :class:`UsageError`, :class:`uavarm.config.ConfigError`, and an ``OSError``
    about a path in ``args`` (see :func:`path_error_message`). Every other exception
    propagates with its traceback: it is a bug, not the user's mistake.

    Parameters
    ----------
    command
        The words after ``uavarm`` that name the command (``"sim servos"``).
    run
        The command's work; returns its exit code.
    args, parser
        The parsed arguments and their parser, to tell the user's paths and name their flags.
    """
    try:
        return int(run())
    except (UsageError, ConfigError) as exc:
        print(f"uavarm {command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        message = path_error_message(exc, args, flag_names(parser))
        if message is None:
            raise
        print(f"uavarm {command}: {message}", file=sys.stderr)
        return EXIT_USAGE


# ----------------------------------------------------------------------------- input checks


def _label(flag: str | None, path: Path) -> str:
    return f"{flag} {path}" if flag else str(path)


def check_input_file(path: str | Path, flag: str | None = None) -> Path:
    """Return ``path`` when it is an existing, readable regular file; else raise UsageError."""
    p = Path(path)
    where = _label(flag, p)
    if not p.exists():
        raise UsageError(f"{where}: file not found")
    if p.is_dir():
        raise UsageError(f"{where}: is a directory, not a file")
    if not p.is_file():
        raise UsageError(f"{where}: not a regular file")
    if not os.access(p, os.R_OK):
        raise UsageError(f"{where}: not readable (permission denied)")
    return p


def check_model_file(path: str | Path, flag: str = "--model") -> Path:
    """Return ``path`` when it holds a valid identified model (``uavarm identify``).

    The whole file is read and validated, so a run that needs it cannot fail on it later.
    """
    from uavarm.host.ident import ModelFileError, load_model

    p = check_input_file(path, flag)
    try:
        load_model(p)
    except ModelFileError as exc:
        reason = str(exc).removeprefix(f"{p}: ")
        raise UsageError(f"{flag} {p}: {reason}") from None
    return p


# ----------------------------------------------------------------------------- output checks


def _nearest_existing(p: Path) -> Path:
    for candidate in (p, *p.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(p.anchor or ".")


def _probe_writable(directory: Path, where: str) -> None:
    """Raise UsageError unless a file can be created in ``directory``.

    The probe is an unnamed temporary file (``O_TMPFILE`` where the file system has it, else
    a named one removed at once): nothing is left behind. Asking the file system is the only
    reliable test: permission bits do not bind root, and /proc or a read-only mount refuse
    what ``os.access`` allows.
    """
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        why = _reason(exc)
        raise UsageError(f"{where}: {directory} does not accept new files ({why})") from None


def check_output_file(
    path: str | Path,
    flag: str | None = None,
    *,
    suffixes: Sequence[str] = (),
    create_parents: bool = False,
) -> Path:
    """Check that the file ``path`` can be written, before any work; create nothing.

    Parameters
    ----------
    path
        The file the command will write (an existing regular file is replaced).
    flag
        The option that named it, for the message.
    suffixes
        Allowed file name endings (``".png"``); empty: any.
    create_parents
        The command creates missing parent directories; otherwise the parent must exist.

    Raises
    ------
    UsageError
        When the path is a directory or not a regular file, has the wrong ending, or its
        directory is missing (unless ``create_parents``) or refuses new files.
    """
    p = Path(path)
    where = _label(flag, p)
    if p.is_dir():
        raise UsageError(f"{where}: is a directory (a file name is needed)")
    if p.exists() and not p.is_file():
        raise UsageError(f"{where}: exists and is not a regular file")
    if suffixes and p.suffix.lower() not in suffixes:
        which = suffixes[0] if len(suffixes) == 1 else f"one of {', '.join(suffixes)}"
        raise UsageError(f"{where}: the file name must end in {which}")
    if p.exists() and not os.access(p, os.W_OK):
        raise UsageError(f"{where}: not writable (permission denied)")
    parent = p.absolute().parent
    base = _nearest_existing(parent)
    if base != parent and not create_parents:
        raise UsageError(f"{where}: directory {p.parent} does not exist")
    if not base.is_dir():
        raise UsageError(f"{where}: {base} is not a directory")
    _probe_writable(base, where)
    return p


def check_output_dir(path: str | Path, flag: str | None = None, *, fresh: bool = False) -> Path:
    """Check that the directory ``path`` can be created (with its parents) or written in.

    Parameters
    ----------
    path
        The directory the command will create or write into.
    flag
        The option that named it, for the message.
    fresh
        The command needs a new directory (a flight log is never written over): an existing
        path is refused.

    Raises
    ------
    UsageError
        When the path is a file, exists although ``fresh``, or cannot be created or written.
    """
    p = Path(path)
    where = _label(flag, p)
    if p.exists():
        if not p.is_dir():
            raise UsageError(f"{where}: exists and is not a directory")
        if fresh:
            raise UsageError(f"{where}: already exists (give a new directory)")
        _probe_writable(p, where)
        return p
    base = _nearest_existing(p.absolute())
    if not base.is_dir():
        raise UsageError(f"{where}: {base} is not a directory")
    _probe_writable(base, where)
    return p


def check_positive(value: float, flag: str) -> float:
    """Return ``value`` when it is a finite number above zero; else raise UsageError."""
    if not (math.isfinite(value) and value > 0.0):
        raise UsageError(f"{flag} must be a positive number, got {value:g}")
    return value


# ----------------------------------------------------------------------------- -v/-q, --json


def add_verbosity(parser: argparse.ArgumentParser, *, suppress: bool = False) -> None:
    """Add the shared ``-v/--verbose`` and ``-q/--quiet`` (mutually exclusive).

    ``suppress`` leaves the value set by an outer parser when this one does not see the
    option (for the actions of ``uavarm arm`` and ``uavarm log``, which take it on both sides).
    """
    default: Any = argparse.SUPPRESS if suppress else False
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "-v", "--verbose", action="store_true", default=default,
        help="more detail (one line per step or run)",
    )  # fmt: skip
    group.add_argument(
        "-q", "--quiet", action="store_true", default=default,
        help="no progress and no informational messages (errors and results only)",
    )  # fmt: skip


def common_parser() -> argparse.ArgumentParser:
    """Return a parent parser holding the options every subcommand takes."""
    parent = argparse.ArgumentParser(add_help=False)
    add_verbosity(parent)
    return parent


@dataclass(frozen=True)
class Verbosity:
    """How much a command prints besides its result."""

    quiet: bool = False
    verbose: bool = False


def verbosity(args: argparse.Namespace) -> Verbosity:
    """Return the verbosity asked for in ``args`` (absent options: normal)."""
    return Verbosity(bool(getattr(args, "quiet", False)), bool(getattr(args, "verbose", False)))


def add_json(
    parser: Options, what: str = "the result", *, suppress: bool = False
) -> None:
    """Add ``--json``: print one JSON object on stdout instead of tables.

    ``suppress``: as for :func:`add_verbosity`, for an action's parser whose command also
    takes the option.
    """
    default: Any = argparse.SUPPRESS if suppress else False
    parser.add_argument(
        "--json", action="store_true", default=default, help=f"print {what} as one JSON object"
    )


def print_json(content: Mapping[str, Any]) -> None:
    """Print one JSON object on one line of stdout (NaN and infinities are refused)."""
    print(json.dumps(content, allow_nan=False, default=str))


# ----------------------------------------------------------------------------- shared options
#
# An option more than one command takes is declared here, once, with one help text: the
# command says what the option is for in its case (``purpose``).


def add_port_option(parser: Options, purpose: str, *, default: str | None = None) -> None:
    """Add ``--port``: the board's serial device, or ``auto`` (found by its USB id)."""
    from uavarm.host.link.ports import BOARD_PID, BOARD_VID

    shown = f" (default {default})" if default is not None else ""
    parser.add_argument(
        "--port", default=default, metavar="DEVICE|auto",
        help=f"the board's serial port, or auto to find it by its USB id "
        f"{BOARD_VID:04X}:{BOARD_PID:04X}: {purpose}{shown}",
    )  # fmt: skip


def add_config_option(
    parser: Options,
    purpose: str,
    *,
    required: bool = False,
    repeatable: bool = False,
    suppress: bool = False,
    value_type: Callable[[str], Any] = Path,
) -> None:
    """Add ``--config FILE.toml``: a TOML config file (scenarios: configs/).

    ``repeatable`` collects every ``--config`` in a list; ``suppress`` as for
    :func:`add_verbosity`; ``value_type`` str for settings kept as text (the daemon's).
    """
    default: Any = argparse.SUPPRESS if suppress else None
    parser.add_argument(
        "--config", required=required, action="append" if repeatable else "store", type=value_type,
        default=default, metavar="FILE.toml", help=f"TOML config file: {purpose}",
    )  # fmt: skip


def add_model_option(
    parser: Options,
    purpose: str,
    *,
    value_type: Callable[[str], Any] = Path,
) -> None:
    """Add ``--model model.json``: an identified model, read and validated before use."""
    parser.add_argument(
        "--model", type=value_type, default=None, metavar="model.json",
        help=f"identified model (uavarm identify), checked before use: {purpose}",
    )  # fmt: skip


def add_out_option(
    parser: Options,
    purpose: str,
    *,
    metavar: str = "DIR",
    default: Path | None = None,
    default_text: str | None = None,
) -> None:
    """Add ``--out``: where a command writes, checked before any work starts.

    ``default_text`` describes the default in the help (``default`` itself is a path).
    """
    shown = f" (default {default_text})" if default_text is not None else ""
    parser.add_argument(
        "--out", type=Path, default=default, metavar=metavar,
        help=f"output, checked before any work: {purpose}{shown}",
    )  # fmt: skip


def add_log_dir_option(
    parser: Options,
    purpose: str,
    *,
    value_type: Callable[[str], Any] = Path,
) -> None:
    """Add ``--log-dir``: where the daemon writes its flight logs."""
    parser.add_argument(
        "--log-dir", dest="log_dir", type=value_type, default=None, metavar="DIR",
        help=f"the daemon's flight logs (input for uavarm identify): {purpose}",
    )  # fmt: skip


def add_seed_option(parser: Options, purpose: str) -> None:
    """Add ``--seed N`` (default 0): one run's random draws, the same for the same seed."""
    parser.add_argument(
        "--seed", type=int, default=0, metavar="N", help=f"seed of {purpose} (default 0)"
    )


def add_seeds_option(parser: Options, default: int | None, default_text: str) -> None:
    """Add ``--seeds N``: the evaluation seeds 1..N of a comparison."""
    parser.add_argument(
        "--seeds", type=int, default=default, metavar="N",
        help=f"evaluation seeds 1..N, each method on the same ones (default {default_text})",
    )  # fmt: skip


def add_profile_option(
    parser: Options, purpose: str, *, default: str | None = None, allow_all: bool = False
) -> None:
    """Add ``--profile``: the simulated flight controller (docs/autopilots.md).

    ``allow_all`` adds the choice ``all`` (one block per profile).
    """
    from uavarm.sim.scenario.params import PROFILES

    choices = (*PROFILES, "all") if allow_all else PROFILES
    parser.add_argument(
        "--profile", choices=choices, default=default,
        help=f"flight-controller profile ({', '.join(PROFILES)}; docs/autopilots.md): {purpose}",
    )  # fmt: skip


def add_payload_options(parser: Options) -> None:
    """Add ``--payload-error`` and ``--payload-source``: what the simulated firmware is told.

    Both change the scenarios as flown (``uavarm.sim.scenario.config.with_payload_error`` and
    ``with_payload_source``); the truth stays the scenario's.
    """
    from uavarm.sim.scenario.config import PAYLOAD_SOURCES

    parser.add_argument(
        "--payload-error", type=float, default=None, metavar="FRACTION",
        help="tell the firmware (1 + FRACTION) x every true payload (at the start and at each "
        "pick-up; -1: 0 kg), over [arm] m3_told_kg and told_kg",
    )  # fmt: skip
    parser.add_argument(
        "--payload-source", choices=PAYLOAD_SOURCES, default=None,
        help="the firmware's payload_source: the payload it is told, or its online estimate "
        "from joint 2's holding torque (default: the scenario's [sim] payload_source)",
    )  # fmt: skip


def add_flight_stack_option(parser: Options, purpose: str) -> None:
    """Add ``--flight-stack sim|mavlink``: how the simulated daemon reaches the autopilot."""
    parser.add_argument(
        "--flight-stack", choices=("sim", "mavlink"), default="sim",
        help="how the daemon reaches the simulated autopilot: sim (the in-process adder, "
        "default) or mavlink (the vehicle as a PX4 / ArduPilot endpoint on loopback UDP, the "
        f"daemon's MAVLink adapter): {purpose}",
    )  # fmt: skip


def add_experiment_options(parser: Options) -> None:
    """Add the options of a sweep of cached runs (``compare``, ``limits``).

    ``--methods``, ``--ident-flights``, and the pool's ``--jobs``, ``--cache``,
    ``--resume``/``--no-resume`` and ``--no-progress``.
    """
    from uavarm.sim.experiments.cache import DEFAULT_CACHE_DIR
    from uavarm.sim.experiments.identification import DEFAULT_IDENT_FLIGHTS
    from uavarm.sim.experiments.methods import DEFAULT_METHODS, METHODS

    parser.add_argument(
        "--methods", default=",".join(DEFAULT_METHODS),
        help=f"comma-separated (default {','.join(DEFAULT_METHODS)}; any of {','.join(METHODS)})",
    )  # fmt: skip
    parser.add_argument(
        "--ident-flights", type=int, default=DEFAULT_IDENT_FLIGHTS, metavar="N",
        help=f"identification flights ({DEFAULT_IDENT_FLIGHTS})",
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=0, help="worker processes (0: every core)")
    parser.add_argument(
        "--cache", type=Path, default=DEFAULT_CACHE_DIR, metavar="DIR",
        help=f"run cache ({DEFAULT_CACHE_DIR})",
    )  # fmt: skip
    parser.add_argument(
        "--resume", action=argparse.BooleanOptionalAction, default=True,
        help="reuse finished runs from the cache (default; --no-resume redoes them)",
    )  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


# ----------------------------------------------------------------------------- progress


def _columns() -> tuple[Any, ...]:
    from rich.progress import (
        BarColumn,
        ProgressColumn,
        SpinnerColumn,
        Task,
        TextColumn,
        TimeElapsedColumn,
    )
    from rich.text import Text

    class CountColumn(ProgressColumn):
        """``done/total`` for a step with a known amount of work, nothing otherwise."""

        def render(self, task: Task) -> Text:
            if task.total is None or not task.fields.get("counted"):
                return Text("")
            return Text(f"{task.completed:.0f}/{task.total:.0f}")

    return (
        SpinnerColumn(finished_text="[green]done[/green]"),
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        CountColumn(),
        TimeElapsedColumn(),
    )


class Step:
    """One step under way; :meth:`update` moves its bar (no effect when progress is silent)."""

    def __init__(self, progress: Any, task: Any) -> None:
        self._progress = progress
        self._task = task

    def update(self, completed: float, total: float | None = None) -> None:
        """Set how much of the step is done (and, when known, of how much)."""
        if total is not None:
            self._progress.update(self._task, total=total, counted=True)
        self._progress.update(self._task, completed=completed)


class Steps:
    """Progress of a command's long steps on stderr, drawn with rich.

    Live bars only on a terminal and without ``-q``; otherwise silent, except that with
    ``-v`` each finished step prints one line (``uavarm identify: reading the logs: 1.2 s``).
    Use it as a context manager; informational lines go through :meth:`print` so that they
    appear above live bars and obey ``-q``/``-v``.
    """

    def __init__(self, command: str, level: Verbosity, console: Any | None = None) -> None:
        from rich.console import Console
        from rich.progress import Progress

        self.command = command
        self.level = level
        self.console: Console = console if console is not None else Console(stderr=True)
        self.live = not level.quiet and self.console.is_terminal
        self.progress = Progress(
            *_columns(), console=self.console, disable=not self.live, transient=False
        )

    def __enter__(self) -> Steps:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def print(self, text: str, *, detail: bool = False) -> None:
        """Print an informational line on stderr (none with -q; ``detail`` ones only with -v)."""
        if self.level.quiet or (detail and not self.level.verbose):
            return
        from rich.markup import escape

        self.console.print(escape(text), highlight=False, soft_wrap=True)

    @contextmanager
    def step(self, description: str, total: float | None = None) -> Iterator[Step]:
        """Show ``description`` while the block runs (``total``: units of work, if known)."""
        task = self.progress.add_task(description, total=total, counted=total is not None)
        t0 = time.monotonic()
        yield Step(self.progress, task)
        state = next(t for t in self.progress.tasks if t.id == task)
        end = state.total if state.total is not None else 1.0
        self.progress.update(task, total=end, completed=end)
        if self.level.verbose and not self.live:
            took_s = time.monotonic() - t0
            print(f"uavarm {self.command}: {description}: done in {took_s:.1f} s", file=sys.stderr)


# ----------------------------------------------------------------------------- TOML


def _drop_none(table: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        if value is None:
            continue
        out[key] = _drop_none(value) if isinstance(value, Mapping) else value
    return out


def toml_text(table: Mapping[str, Any]) -> str:
    """Render a table as TOML (``--print-config``); keys holding None are left out.

    TOML has no null: an unset optional setting is written by not writing it, which is
    also how a config file says "not set".
    """
    import tomli_w

    return tomli_w.dumps(_drop_none(table))
