"""``uavarm daemon`` out of the box: every documented invocation runs, bad input is refused.

The documented command lines are read from docs/daemon.md and configs/daemon.example.toml
and run as processes against the fake firmware (a pty whose arm swings), with a flight-stack
shim on UDP; ``--port auto`` finds the fake because the process sees it as the one attached
board. What the tests change in a documented line: the model file, the UDP port (a free one),
the log directory and the config file's location (temporary ones).
"""

from __future__ import annotations

import math
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from fakepeer import FakeFirmware

from uavarm.host.cycle import AttitudeSetpoint, CorrectionFlags, UavStateEstimate
from uavarm.host.flightstack import CorrectionOutput, wire
from uavarm.host.ident import save_model
from uavarm.host.ident.synthetic import truth_model
from uavarm.host.log import read_log

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "daemon.md"
EXAMPLE = REPO / "configs" / "daemon.example.toml"

# Run the command line with the fake as the one board `--port auto` finds (USB FFF1:FF48).
AUTO_PORT = """
import sys
from types import SimpleNamespace
import serial.tools.list_ports as list_ports
board = SimpleNamespace(device=sys.argv[1], vid=0xFFF1, pid=0xFF48)
list_ports.comports = lambda *args, **kwargs: [board]
from uavarm.cli import main
sys.exit(main(sys.argv[2:]))
"""


def documented_invocations() -> list[str]:
    """Every ``uavarm daemon ...`` line of the daemon's doc and of the example config."""
    lines = []
    for line in DOC.read_text().splitlines():
        if line.startswith("uavarm daemon"):
            lines.append(line.split("#")[0].strip())
    for line in EXAMPLE.read_text().splitlines():
        lines += re.findall(r"`(uavarm daemon [^`]*)`", line)
    return lines


def test_the_documents_name_the_invocations() -> None:
    found = documented_invocations()
    assert "uavarm daemon --port auto --model model.json --flight-stack udp://127.0.0.1:14650" in (
        found
    )
    assert "uavarm daemon --config configs/daemon.example.toml" in found
    assert len(found) >= 3


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class Run:
    returncode: int
    stderr: str
    corrections: list[CorrectionOutput]
    log_dir: Path


def _arguments(line: str, tmp_path: Path, model: Path) -> list[str]:
    """The documented line's arguments, with the test's model, UDP port, log and config."""
    args = shlex.split(line)[2:]  # after "uavarm daemon"
    out: list[str] = []
    for i, a in enumerate(args):
        prev = args[i - 1] if i else ""
        if prev == "--model":
            a = str(model)
        elif prev == "--flight-stack":
            a = "udp://127.0.0.1:UDP_PORT"
        elif prev == "--config":
            src = REPO / a if (REPO / a).is_file() else EXAMPLE  # /etc/uavarm/daemon.toml
            config = tmp_path / "etc" / "daemon.toml"
            config.parent.mkdir(exist_ok=True)
            config.write_text(src.read_text())
            a = str(config)
        out.append(a)
    if "--flight-stack" not in out:
        out += ["--flight-stack", "udp://127.0.0.1:UDP_PORT"]
    return [*out, "--log-dir", str(tmp_path / "logs")]


def run_daemon(fw: FakeFirmware, tmp_path: Path, args: list[str], seconds: float = 1.5) -> Run:
    """Start the daemon, act as the flight stack for ``seconds``, then SIGTERM it."""
    port = _free_udp_port()
    args = [a.replace("UDP_PORT", str(port)) for a in args]
    env = {**os.environ, "RUNTIME_DIRECTORY": str(tmp_path / "run")}  # its control socket
    cmd = [sys.executable, "-c", AUTO_PORT, str(fw.port_path), "daemon", *args]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=env)  # fmt: skip
    got: list[CorrectionOutput] = []
    try:
        deadline = time.monotonic() + 30.0
        while fw.heartbeats_seen < 5 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        assert fw.heartbeats_seen >= 5, proc.stderr.read() if proc.poll() is not None else ""
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as shim:
            shim.settimeout(0.02)
            end = time.monotonic() + seconds
            i = 0
            while time.monotonic() < end:
                i += 1
                t = time.monotonic_ns() // 1000
                sp = AttitudeSetpoint(t, 0.0, 0.0, 0.0, 20.0, i)
                state = UavStateEstimate(t, (0.0, 0.0, 1.0), ref_pos_w_m=(0.0, 0.0, 1.0), seq=i)
                shim.sendto(wire.encode_setpoint(sp), ("127.0.0.1", port))
                shim.sendto(wire.encode_state(state), ("127.0.0.1", port))
                try:
                    msg = wire.decode(shim.recvfrom(512)[0])
                except TimeoutError:
                    continue
                if isinstance(msg, CorrectionOutput):
                    got.append(msg)
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    (log_dir,) = (tmp_path / "logs").iterdir()
    return Run(proc.returncode, err, got, log_dir)


@pytest.fixture
def model(tmp_path: Path) -> Path:
    return save_model(truth_model(), tmp_path / "model.json")


def _corrects_the_swinging_arm(run: Run) -> None:
    assert run.returncode == 0, run.stderr
    moving = [c for c in run.corrections if c.pitch_rad != 0.0 or c.roll_rad != 0.0]
    active = [c for c in run.corrections if c.flags & CorrectionFlags.ACTIVE]
    assert len(run.corrections) > 20, run.stderr
    assert len(moving) > len(run.corrections) // 2, run.stderr  # the arm moves all the time
    assert len(active) > len(run.corrections) // 2
    assert all(math.isnan(c.mass_kg) for c in run.corrections)  # no uav_mass_kg configured


@pytest.mark.parametrize("line", documented_invocations())
def test_every_documented_invocation_corrects_out_of_the_box(
    tmp_path: Path, model: Path, line: str
) -> None:
    with FakeFirmware(tmp_path) as fw:
        run = run_daemon(fw, tmp_path, _arguments(line, tmp_path, model))
    _corrects_the_swinging_arm(run)
    assert "[start] correction method feedforward" in run.stderr
    # One clear start event about the missing UAV mass, never a silent zero.
    assert run.stderr.count("uav_mass_kg is not configured") == 1
    assert "no mass parameter is published (NaN" in run.stderr
    log = read_log(run.log_dir)
    assert log.closed_cleanly and log.problems == ()
    assert set(log["correction"]["method"]) == {"feedforward"}
    texts = [t for k, t in zip(log["events"]["kind"], log["events"]["text"], strict=True)
             if k == "start"]  # fmt: skip
    assert any("uav_mass_kg is not configured" in t for t in texts)


@pytest.mark.parametrize("method", ["none", "mass_only"])
def test_none_publishes_zero_and_mass_only_the_mass_parameter(
    tmp_path: Path, method: str
) -> None:
    config = tmp_path / "daemon.toml"
    config.write_text(
        f'[correction]\nmethod = "{method}"\nuav_mass_kg = 2.0\n[arm]\nm3_kg = 0.25\n'
    )
    with FakeFirmware(tmp_path) as fw:
        run = run_daemon(fw, tmp_path, ["--config", str(config), "--flight-stack",
                                        "udp://127.0.0.1:UDP_PORT", "--log-dir",
                                        str(tmp_path / "logs")])  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert len(run.corrections) > 20
    assert all(c.roll_rad == c.pitch_rad == c.yaw_rad == 0.0 for c in run.corrections)
    assert not any(c.flags & CorrectionFlags.ACTIVE for c in run.corrections)
    masses = {round(c.mass_kg, 6) for c in run.corrections if not math.isnan(c.mass_kg)}
    if method == "none":  # no compensation at all: the flight stack keeps its own mass
        assert masses == set()
        assert "publishes no mass parameter" in run.stderr
    else:  # the UAV, the default arm's base and link, and the [arm] payload
        assert masses == {round(2.0 + 0.125 + 0.06 + 0.25, 6)}
    assert f"[start] correction method {method}" in run.stderr
    assert "uav_mass_kg is not configured" not in run.stderr


def _refused(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "RUNTIME_DIRECTORY": str(tmp_path / "run")}
    return subprocess.run(
        [sys.executable, "-m", "uavarm", "daemon", "--log-dir", str(tmp_path / "logs"), *args],
        capture_output=True, text=True, timeout=60, env=env,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("files", "args", "message"),
    [
        ({}, ["--model", "{d}/missing.json"], "--model {d}/missing.json: no such file"),
        ({"m.json": ""}, ["--model", "{d}/m.json"], "model {d}/m.json: not JSON"),
        (
            {"m.json": '{"format": "uavarm-disturbance-model", "form'},
            ["--model", "{d}/m.json"],
            "model {d}/m.json: not JSON",
        ),
        (
            {"m.json": '{"format": "uavarm-disturbance-model", "form', "d.toml":
             '[correction]\nmethod = "none"\n'},
            ["--model", "{d}/m.json", "--config", "{d}/d.toml"],
            "model {d}/m.json: not JSON",
        ),  # a method that needs no model still refuses a broken one
        (
            {"d.toml": "[daemonn]\nport = 'auto'\n"},
            ["--config", "{d}/d.toml"],
            "unknown section [daemonn]",
        ),
        ({"d.toml": "port = 'auto'\n"}, ["--config", "{d}/d.toml"], "key 'port' outside"),
        (
            {"d.toml": "[correction]\nmethod = 'thesis'\n"},
            ["--config", "{d}/d.toml"],
            "[correction] method thesis needs an identified model",
        ),
        (
            {"d.toml": "[correction]\nmode = 'none'\n"},
            ["--config", "{d}/d.toml"],
            "[correction] unknown key(s) mode",
        ),
        ({}, ["--flight-stack", "sim"], "--flight-stack sim: 'sim' is the simulator's"),
        ({}, ["--flight-stack", "tcp://x:1"], "unknown flight stack"),
    ],
)
def test_bad_input_is_refused_at_start_with_one_line_and_exit_2(
    tmp_path: Path, files: dict[str, str], args: list[str], message: str
) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    r = _refused(tmp_path, *(a.format(d=tmp_path) for a in args))
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("uavarm daemon: "), r.stderr
    assert message.format(d=tmp_path) in r.stderr
    assert not (tmp_path / "logs").exists()  # refused before anything started
