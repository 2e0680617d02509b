"""Issue 16: ordinary mistakes end in one line naming the flag or file, exit 2, no traceback.

Each case runs the real CLI in a subprocess (``python -m uavarm``) and checks the exit code,
that stderr is one line starting with ``uavarm <command>:`` and naming the flag or file,
that no traceback was printed, and that output files already there were left alone. The
conventions (docs/cli.md) are tested at the end: -v/-q everywhere, --json, the TOML of
``daemon --print-config`` read back, progress only on a terminal, limits' default path.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from test_flash_fake import FakeBoard
from test_flash_image import make_image

from uavarm.cli import SUBCOMMANDS, main
from uavarm.cliutil import (
    Steps,
    UsageError,
    Verbosity,
    check_output_dir,
    check_output_file,
    path_error_message,
    run_guarded,
)
from uavarm.host.log import FlightLogWriter

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "configs" / "thesis_x_swing.toml"
NATIVE = REPO / ".pio" / "build" / "native" / "program"
ENV = {**os.environ, "COLUMNS": "120", "TERM": "dumb"}
ENV.pop("TTY_COMPATIBLE", None)
ENV.pop("FORCE_COLOR", None)
ROOT = os.geteuid() == 0


def uavarm(
    *args: str | Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavarm", *map(str, args)],
        capture_output=True, text=True, timeout=300, env=env or ENV, cwd=REPO,
    )  # fmt: skip


def assert_bad(r: subprocess.CompletedProcess[str], command: str, *names: str | Path) -> None:
    """Exit 2, one line on stderr naming ``names``, no traceback anywhere."""
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"uavarm {command}: "), lines[0]
    for name in names:
        assert str(name) in lines[0], (name, lines[0])


@pytest.fixture
def kept(tmp_path: Path) -> Path:
    """An output file from an earlier run; no refused command may touch it."""
    f = tmp_path / "earlier" / "summary.json"
    f.parent.mkdir()
    f.write_text('{"earlier": true}\n')
    return f


def assert_kept(f: Path) -> None:
    assert f.read_text() == '{"earlier": true}\n'
    assert sorted(p.name for p in f.parent.iterdir()) == [f.name]


def _flight(directory: Path) -> Path:
    """A small flight log, as the daemon writes it."""
    with FlightLogWriter(directory) as w:
        w.event(0, "start", "daemon started")
        for i in range(101):
            t = i * 10_000
            w.append("uav_state", [t] + [0.01 * i] * 16)
            w.append("wrench", [t, 1, 0, 0, -4.9, 0, 0.01, 0, 0, 0, -0.1])
            w.append("joint_state", [t, t + 5] + [0.1] * 14)
            w.append("correction", [t, "thesis", 0.01, 0, 0, 0, 0, 0, 2.0, 0.0, "active"])
    return directory


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _flight(tmp_path_factory.mktemp("logs") / "flight-1")


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    f = tmp_path / "plain_file"
    f.write_text("not a directory\n")
    return f


# ------------------------------------------------------------------ 1. bad --model for sim


@pytest.mark.parametrize(
    ("kind", "reason"),
    [
        ("missing", "not found"),
        ("directory", "is a directory"),
        ("empty", "not JSON"),
        ("garbage", "not JSON"),
        ("truncated", "not JSON"),
    ],
)
def test_sim_refuses_every_bad_model(tmp_path: Path, kept: Path, kind: str, reason: str) -> None:
    model = tmp_path / f"{kind}.json"
    if kind == "directory":
        model.mkdir()
    elif kind == "empty":
        model.write_text("")
    elif kind == "garbage":
        model.write_text("\x00\x01 garbage {{{")
    elif kind == "truncated":
        model.write_text('{"format_version": 1, "axes": {"x": [1.0, ')
    r = uavarm("sim", "--config", SCENARIO, "--compensation", "thesis", "--duration", "1",
               "--model", model, "--out", kept.parent)  # fmt: skip
    assert_bad(r, "sim", "--model", model, reason)
    assert_kept(kept)


def test_sim_checks_the_model_in_physics_only_mode_too(tmp_path: Path) -> None:
    model = tmp_path / "model.json"
    model.write_text("[]")
    r = uavarm("sim", "--config", SCENARIO, "--physics-only", "--duration", "1", "--model", model)
    assert_bad(r, "sim", "--model", model)


def test_sim_model_based_compensation_without_a_model() -> None:
    r = uavarm("sim", "--config", SCENARIO, "--compensation", "thesis", "--duration", "1")
    assert_bad(r, "sim", "--model")


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--seed", "-1"], "--seed"),
        (["--eval-from", "100"], "--eval-from"),
        (["--eval-from", "-1"], "--eval-from"),
        (["--duration", "nan"], "--duration"),
    ],
)
def test_sim_refuses_bad_flight_values(argv: list[str], flag: str) -> None:
    r = uavarm("sim", "--config", SCENARIO, "--physics-only", "--duration", "3", *argv)
    assert_bad(r, "sim", flag)


def test_other_bad_values(tmp_path: Path) -> None:
    assert_bad(uavarm("loopback", "--sil", "--connect-timeout", "-1"), "loopback",
               "--connect-timeout")  # fmt: skip
    assert_bad(uavarm("loopback", "--sil", "--garbage", "0.9"), "loopback", "garbage")
    assert_bad(uavarm("flash", "--port", "/dev/null", tmp_path), "flash", tmp_path,
               "is a directory")  # fmt: skip


# ------------------------------------------------------------------ 2. unwritable outputs


def _unwritable(tmp_path: Path, a_file: Path, kind: str, name: str) -> Path:
    if kind == "proc":
        return Path("/proc/nope") / name
    if kind == "under_a_file":
        return a_file / name
    if kind == "a_file":
        return a_file
    if kind == "read_only":
        ro = tmp_path / "read_only"
        ro.mkdir()
        ro.chmod(0o555)
        return ro / name
    raise AssertionError(kind)


DIR_KINDS = [
    "proc",
    "under_a_file",
    "a_file",
    pytest.param("read_only", marks=pytest.mark.skipif(ROOT, reason="root writes anywhere")),
]


@pytest.mark.parametrize("kind", DIR_KINDS)
def test_sim_out_is_checked_before_flying(tmp_path: Path, a_file: Path, kind: str) -> None:
    out = _unwritable(tmp_path, a_file, kind, "run")
    r = uavarm("sim", "--config", SCENARIO, "--physics-only", "--duration", "1", "--out", out)
    assert_bad(r, "sim", "--out", out)
    assert a_file.read_text() == "not a directory\n"


@pytest.mark.parametrize("kind", ["proc", "under_a_file", "a_file", "exists"])
def test_sim_log_dir_is_checked_before_flying(tmp_path: Path, a_file: Path, kind: str) -> None:
    if kind == "exists":
        log_dir = tmp_path / "old-flight"
        log_dir.mkdir()
        (log_dir / "meta.json").write_text("{}")
    else:
        log_dir = _unwritable(tmp_path, a_file, kind, "flight")
    r = uavarm("sim", "--config", SCENARIO, "--duration", "1", "--log-dir", log_dir)
    assert_bad(r, "sim", "--log-dir", log_dir)
    if kind == "exists":
        assert [p.name for p in log_dir.iterdir()] == ["meta.json"]


@pytest.mark.parametrize(
    "kind",
    [
        "proc",
        "missing_parent",
        "under_a_file",
        "a_directory",
        pytest.param("read_only", marks=pytest.mark.skipif(ROOT, reason="root writes anywhere")),
    ],
)
def test_identify_out_is_checked_before_identifying(
    tmp_path: Path, a_file: Path, flight: Path, kind: str
) -> None:
    if kind == "missing_parent":
        out = tmp_path / "no_such_dir" / "model.json"
    elif kind == "a_directory":
        out = tmp_path / "models"
        out.mkdir()
    else:
        out = _unwritable(tmp_path, a_file, kind, "model.json")
    r = uavarm("identify", flight, "--out", out)
    assert_bad(r, "identify", "--out", out)
    assert not list(tmp_path.glob("**/*.tmp"))


@pytest.mark.parametrize("kind", ["proc", "a_file", "under_a_file"])
def test_identify_figures_checked_before_the_model_is_written(
    tmp_path: Path, a_file: Path, kept: Path, flight: Path, kind: str
) -> None:
    figures = _unwritable(tmp_path, a_file, kind, "figs")
    r = uavarm("identify", flight, "--out", kept, "--figures", figures)
    assert_bad(r, "identify", "--figures", figures)
    assert_kept(kept)  # the model file was not replaced before the figures failed


@pytest.mark.parametrize(
    ("flag", "kind"), [("--out", "proc"), ("--out", "a_file"), ("--cache", "under_a_file")]
)
def test_compare_outputs_checked_before_flying(
    tmp_path: Path, a_file: Path, flag: str, kind: str
) -> None:
    path = _unwritable(tmp_path, a_file, kind, "cmp")
    r = uavarm("compare", "--physics-only", "--seeds", "1", "--config", SCENARIO, flag, path)
    assert_bad(r, "compare", flag, path)


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("proc", "does not exist"),
        ("missing_parent", "does not exist"),
        ("a_directory", "is a directory"),
        ("under_a_file", "not a directory"),
        ("no_image_suffix", "must end in"),
    ],
)
def test_log_plot_out_checked(
    tmp_path: Path, a_file: Path, flight: Path, name: str, reason: str
) -> None:
    out = {
        "proc": Path("/proc/nope/log.png"),
        "missing_parent": tmp_path / "nope" / "log.png",
        "a_directory": tmp_path,
        "under_a_file": a_file / "log.png",
        "no_image_suffix": tmp_path / "log.txt",
    }[name]
    r = uavarm("log", "plot", flight, "--out", out)
    assert_bad(r, "log", "--out", out, reason)


@pytest.mark.parametrize("kind", ["proc", "a_file", "figures_is_a_file"])
def test_limits_out_checked_before_flying(tmp_path: Path, a_file: Path, kind: str) -> None:
    before = (REPO / "docs" / "results.md").read_bytes()
    if kind == "figures_is_a_file":
        out = tmp_path / "res" / "results.md"
        out.parent.mkdir()
        (out.parent / "figures").write_text("x")
        shown: Path = out.parent / "figures"
    else:
        out = Path("/proc/nope/results.md") if kind == "proc" else a_file
        shown = out
    r = uavarm("limits", "--quick", "--methods", "none", "--out", out)
    assert_bad(r, "limits", "--out", shown)
    assert (REPO / "docs" / "results.md").read_bytes() == before


# ------------------------------------------------------------------ 3. --config paths


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "--physics-only", "--duration", "1"],
        ["compare", "--physics-only", "--seeds", "1"],
        ["arm", "fk", "--theta", "0", "3"],
        ["daemon", "--print-config"],
    ],
    ids=["sim", "compare", "arm", "daemon"],
)
@pytest.mark.parametrize(
    ("kind", "reason"),
    [("directory", "is a directory"), ("missing", "not found"), ("binary", "not a TOML file")],
)
def test_config_that_is_a_directory_missing_or_binary(
    tmp_path: Path, argv: list[str], kind: str, reason: str
) -> None:
    config = tmp_path / "conf.toml"
    if kind == "directory":
        config.mkdir()
    elif kind == "binary":
        config.write_bytes(bytes(range(128, 256)))
    r = uavarm(*argv, "--config", config)
    assert_bad(r, argv[0], config, reason)


# ------------------------------------------------------------------ 4. wrongly typed [arm]


@pytest.mark.parametrize(
    ("line", "key"),
    [
        ('m3_kg = "heavy"', "arm.m3_kg"),
        ("l2_m = true", "arm.l2_m"),
        ("m2_kg = nan", "arm.m2_kg"),
        ("base_size_m = [0.05, 0.04]", "arm.base_size_m"),
        ('base_size_m = [0.05, "a", 0.004]', "arm.base_size_m[1]"),
    ],
)
def test_wrongly_typed_arm_values(tmp_path: Path, line: str, key: str) -> None:
    text = SCENARIO.read_text()
    assert "[arm]\nm3_kg = 0.5\n" in text
    config = tmp_path / "scenario.toml"
    config.write_text(text.replace("[arm]\nm3_kg = 0.5\n", f"[arm]\n{line}\n"))
    r = uavarm("sim", "--config", config, "--physics-only", "--duration", "1")
    assert_bad(r, "sim", key, "expected")
    arm_only = tmp_path / "arm.toml"
    arm_only.write_text(f"[arm]\n{line}\n")
    r = uavarm("arm", "fk", "--theta", "0", "3", "--config", arm_only)
    assert_bad(r, "arm", key)


def test_wrongly_typed_joint_values(tmp_path: Path) -> None:
    config = tmp_path / "arm.toml"
    config.write_text("[arm.joint2]\ndirection = true\n")
    r = uavarm("arm", "fk", "--theta", "0", "3", "--config", config)
    assert_bad(r, "arm", "arm.joint2.direction", "integer")
    config.write_text("[arm.joint1]\nservo_id = 1.5\n")
    assert_bad(uavarm("arm", "fk", "--theta", "0", "3", "--config", config), "arm", "servo_id")


# ------------------------------------------------------------------ 5. monitor


@pytest.mark.parametrize("hz", ["0", "-1", "nan", "inf"])
def test_monitor_refuses_a_bad_rate(flight: Path, hz: str) -> None:
    assert_bad(uavarm("monitor", "--log", flight, "--hz", hz), "monitor", "--hz")


def test_monitor_refuses_a_negative_wait(flight: Path) -> None:
    assert_bad(uavarm("monitor", "--log", flight, "--once", "--wait", "-1"), "monitor", "--wait")


@pytest.mark.parametrize("kind", ["garbage_meta", "wrong_header", "no_flight", "a_file"])
def test_monitor_log_on_garbage(tmp_path: Path, a_file: Path, kind: str) -> None:
    logs = tmp_path / "logs"
    flight = logs / "flight-1"
    flight.mkdir(parents=True)
    if kind == "garbage_meta":
        (flight / "meta.json").write_text("\x00 not json")
    elif kind == "wrong_header":
        (flight / "meta.json").write_text("{}")
        (flight / "wrench.csv").write_text("garbage,header\n1,2\n")
    elif kind == "no_flight":
        (flight / "notes.txt").write_text("hello")
    else:
        logs = a_file
    r = uavarm("monitor", "--log", logs, "--once")
    assert_bad(r, "monitor", "--log", logs)


def test_log_info_on_garbage(tmp_path: Path) -> None:
    (tmp_path / "meta.json").write_text("[1, 2]")
    (tmp_path / "wrench.csv").mkdir()
    r = uavarm("log", "info", tmp_path)
    assert_bad(r, "log", tmp_path / "wrench.csv")


# ------------------------------------------------------------------ 6. sim servos


@pytest.mark.parametrize(
    "argv",
    [["--supply-v", "-1"], ["--supply-v", "nan"], ["--supply-v", "30"], ["--duration", "-1"]],
)
def test_sim_servos_refuses_bad_values(argv: list[str]) -> None:
    r = uavarm("sim", "servos", "--pty", *argv)
    assert_bad(r, "sim servos", argv[0])


# ------------------------------------------------------------------ 7. conventions


COMMANDS = [s.name for s in SUBCOMMANDS if s.name != "sim"] + ["sim flight", "sim servos"]


@pytest.mark.parametrize("name", COMMANDS)
def test_every_subcommand_takes_verbose_and_quiet(name: str) -> None:
    r = uavarm(*name.split(), "--help")
    assert r.returncode == 0 and "--quiet" in r.stdout and "--verbose" in r.stdout, r.stdout


@pytest.mark.parametrize("argv", [["log", "info", "x"], ["sim", "servos"], ["monitor"]])
def test_verbose_and_quiet_exclude_each_other(argv: list[str]) -> None:
    both = uavarm(*argv, "-v", "-q")
    assert both.returncode == 2 and "Traceback" not in both.stderr
    assert "not allowed with" in both.stderr


def test_quiet_and_verbose_after_a_nested_action(flight: Path, tmp_path: Path) -> None:
    out = tmp_path / "plot.png"
    r = uavarm("log", "plot", flight, "--out", out, "-q")
    assert r.returncode == 0 and r.stdout == "" and r.stderr == "", r.stderr
    assert out.stat().st_size > 0
    r = uavarm("arm", "fk", "--theta", "0", "3", "--json", "-q")
    assert r.returncode == 0 and "point_m" in json.loads(r.stdout)


def test_log_info_json_is_one_object(flight: Path) -> None:
    r = uavarm("log", "info", flight, "--json")
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.strip().splitlines()) == 1
    data = json.loads(r.stdout)
    assert data["streams"]["uav_state"]["rows"] == 101
    assert data["events"]["counts"] == {"start": 1}


def test_monitor_once_json_is_one_object(flight: Path) -> None:
    r = uavarm("monitor", "--log", flight.parent, "--once", "--json")
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.strip().splitlines()) == 1
    data = json.loads(r.stdout)
    assert data["source"] == str(flight)
    assert [j["joint"] for j in data["joints"]] == ["joint 1", "joint 2"]
    assert_bad(uavarm("monitor", "--log", flight, "--json"), "monitor", "--json", "--once")


def test_daemon_print_config_reads_back(tmp_path: Path) -> None:
    model = tmp_path / "model.json"
    model.write_text("{}")
    first = uavarm("daemon", "--print-config", "--on-stop", "torque_off", "--rate-hz", "50",
                   "--model", model)  # fmt: skip
    assert first.returncode == 0, first.stderr
    table = tomllib.loads(first.stdout)
    assert table["daemon"]["on_stop"] == "torque_off"
    assert table["daemon"]["rate_hz"] == 50.0
    assert table["daemon"]["model"] == str(model)
    assert "heartbeat_hz" in table["link"]
    config = tmp_path / "elsewhere" / "daemon.toml"
    config.parent.mkdir()
    config.write_text(first.stdout)
    second = uavarm("daemon", "--config", config, "--print-config")
    assert second.returncode == 0, second.stderr
    assert second.stdout == first.stdout


def test_daemon_bad_config_is_exit_2(tmp_path: Path) -> None:
    config = tmp_path / "daemon.toml"
    config.write_text("[daemon]\nrate_hz = 0.0\n")
    assert_bad(uavarm("daemon", "--config", config, "--print-config"), "daemon", "rate_hz")


@pytest.mark.skipif(not NATIVE.is_file(), reason="native firmware not built (make native)")
def test_progress_is_silent_off_a_terminal_and_one_line_per_step_with_v() -> None:
    argv = ["sim", "--config", SCENARIO, "--duration", "1", "--json"]
    plain = uavarm(*argv)
    assert plain.returncode in (0, 1), plain.stderr
    assert "simulated" not in plain.stderr
    verbose = uavarm(*argv, "-v")
    step_lines = [ln for ln in verbose.stderr.splitlines() if "simulated" in ln]
    assert len(step_lines) == 1 and step_lines[0].startswith("uavarm sim: "), verbose.stderr
    quiet = uavarm(*argv, "-q")
    assert "simulated" not in quiet.stderr
    assert json.loads(quiet.stdout)["duration_s"] == pytest.approx(1.0)


def test_steps_draw_on_a_terminal_only() -> None:
    from rich.console import Console

    def run(level: Verbosity, terminal: bool) -> str:
        buf = io.StringIO()
        console = Console(file=buf, force_terminal=terminal, width=100)
        with Steps("demo", level, console) as steps, steps.step("crunching", total=4) as s:
            s.update(2)
            steps.print("an informational line")
            steps.print("a detail", detail=True)
        return buf.getvalue()

    live = run(Verbosity(), terminal=True)
    assert "crunching" in live and "an informational line" in live and "a detail" not in live
    assert run(Verbosity(quiet=True), terminal=True) == ""
    assert "crunching" not in run(Verbosity(), terminal=False)
    assert "a detail" in run(Verbosity(verbose=True), terminal=False)


def test_flash_draws_no_bar_before_it_found_a_port(tmp_path: Path) -> None:
    image = tmp_path / "firmware.bin"
    image.write_bytes(make_image(1000))
    r = uavarm("flash", "--port", tmp_path / "ttyNONE", image, env={**ENV, "TTY_COMPATIBLE": "1"})
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "flashing" not in r.stderr  # the bar's label


def test_flash_draws_its_bar_once_sending(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TTY_COMPATIBLE", "1")
    data = make_image(4100)
    path = tmp_path / "firmware.bin"
    path.write_bytes(data)
    with FakeBoard(data) as board:
        assert main(["flash", "--port", board.path, str(path)]) == 0
    assert "flashing" in capsys.readouterr().err


def test_limits_default_leaves_the_tracked_document_alone() -> None:
    from uavarm.commands import limits

    assert limits.DEFAULT_OUT == REPO / "out" / "results.md"
    args = argparse.Namespace(
        out=limits.DEFAULT_OUT, quick=False, methods=",".join(limits.DEFAULT_METHODS),
        model=None, ident_flights=limits.DEFAULT_IDENT_FLIGHTS, profile=limits.DEFAULT_PROFILE,
    )  # fmt: skip
    assert limits._command(args, limits.FULL_SEEDS) == "uavarm limits --out out/results.md"
    args.out = REPO / "docs" / "results.md"
    assert limits._command(args, limits.FULL_SEEDS) == "uavarm limits --out docs/results.md"


# ------------------------------------------------------------------ the shared helpers


def test_output_checks_create_nothing(tmp_path: Path) -> None:
    check_output_dir(tmp_path / "a" / "b" / "c", "--out")
    check_output_file(tmp_path / "model.json", "--out")
    check_output_file(tmp_path / "x" / "y.md", "--out", create_parents=True)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(UsageError, match="does not exist"):
        check_output_file(tmp_path / "x" / "y.md", "--out")


def test_only_the_users_paths_become_usage_errors(tmp_path: Path) -> None:
    args = argparse.Namespace(out=tmp_path / "run", logs=[str(tmp_path / "log")], seed=3)
    inside = PermissionError(13, "Permission denied", str(tmp_path / "run" / "flight.csv"))
    assert path_error_message(inside, args, {"out": "--out"}) == (
        f"--out {tmp_path / 'run'}: permission denied ({tmp_path / 'run' / 'flight.csv'})"
    )
    parent = FileNotFoundError(2, "No such file or directory", str(tmp_path))
    assert path_error_message(parent, args, {}) is not None
    elsewhere = FileNotFoundError(2, "No such file or directory", "/usr/lib/uavarm-part")
    assert path_error_message(elsewhere, args, {}) is None

    def broken() -> int:
        raise elsewhere

    with pytest.raises(FileNotFoundError):  # a missing part of ours is a bug: it stays loud
        run_guarded("demo", broken, args)
