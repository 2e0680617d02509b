"""``uavarm monitor --once`` against the fake firmware (pty) and a daemon's flight log."""

import subprocess
import sys
import threading
from pathlib import Path

from fakepeer import FakeFirmware

from uavarm.host.cycle import Correction, CorrectionStatus, Snapshot
from uavarm.host.daemon.app import build_loop, close_loop
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.runner import run_realtime
from uavarm.host.flightstack import SimFlightStack
from uavarm.host.link.ports import serial_opener
from uavarm.protocol.messages import SCHEMA_HASH

ENV = {"COLUMNS": "120", "PATH": "/usr/bin:/bin", "TERM": "dumb"}


def _monitor(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavarm", "monitor", *args, "--once"],
        capture_output=True,
        text=True,
        timeout=60,
        env=ENV,
    )


def test_once_on_a_port(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw:
        r = _monitor("--port", str(fw.port_path), "--wait", "5")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "link up" in out and "HOLD, torque on" in out
    assert "joint 1" in out and "joint 2" in out
    assert "force B [N]" in out and "r_c B [m]" in out
    assert f"schema 0x{SCHEMA_HASH:08X}" in out


def test_once_without_a_board_says_why(tmp_path: Path) -> None:
    r = _monitor("--port", str(tmp_path / "ttyNONE"), "--wait", "0.3")
    assert r.returncode == 1
    assert "link not up" in r.stderr and "ttyNONE" in r.stderr


def test_once_schema_mismatch_exits_4(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path, schema_hash=0xABCDEF01) as fw:
        r = _monitor("--port", str(fw.port_path), "--wait", "5")
    assert r.returncode == 4 and "0xABCDEF01" in r.stderr  # refused, as the daemon


class Tilt:
    def __call__(self, snapshot: Snapshot) -> Correction:
        return Correction(
            pitch_rad=0.05, mass_kg=2.75, method="demo", status=CorrectionStatus.ACTIVE
        )


def test_once_on_a_running_daemons_log(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw:
        cfg = DaemonConfig(port=str(fw.port_path), flight_stack="sim")
        loop = build_loop(
            cfg,
            opener=serial_opener(str(fw.port_path)),
            flight_stack=SimFlightStack(),
            step=Tilt(),
            log_dir=tmp_path / "logs" / "flight-1",
        )
        stop = threading.Event()
        runner = threading.Thread(target=run_realtime, args=(loop, stop))
        runner.start()
        try:
            stop.wait(1.0)  # the daemon runs and flushes its log
            r = _monitor("--log", str(tmp_path / "logs"))  # finds the newest flight
        finally:
            stop.set()
            runner.join()
            close_loop(loop, "test end")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "demo / active" in out and "2.75" in out
    assert "2.86" in out  # 0.05 rad pitch in degrees
    assert "link up" in out and "link_up" in out


def test_log_mode_without_a_log(tmp_path: Path) -> None:
    r = _monitor("--log", str(tmp_path))
    assert r.returncode == 2 and "no flight log" in r.stderr  # an input error
