"""``uavarm daemon`` as a process: real pty (fake firmware), real UDP, real signals."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fakepeer import FakeFirmware

from uavarm.host.cycle import AttitudeSetpoint, UavStateEstimate
from uavarm.host.flightstack import CorrectionOutput, wire
from uavarm.host.log import read_log
from uavarm.protocol.messages import SCHEMA_HASH, Stop, Torque


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(fw: FakeFirmware, tmp_path: Path, *extra: str) -> tuple[subprocess.Popen[str], int]:
    port = _free_udp_port()
    cmd = [
        sys.executable, "-m", "uavarm", "daemon",
        "--port", str(fw.port_path),
        "--flight-stack", f"udp://127.0.0.1:{port}",
        "--log-dir", str(tmp_path / "logs"),
        *extra,
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, port


def _exchange(port: int, seconds: float) -> list[CorrectionOutput]:
    """Act as the flight-stack shim for a while; return the corrections received."""
    got: list[CorrectionOutput] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as shim:
        shim.settimeout(0.02)
        end = time.monotonic() + seconds
        i = 0
        while time.monotonic() < end:
            i += 1
            t = time.monotonic_ns() // 1000
            shim.sendto(
                wire.encode_setpoint(AttitudeSetpoint(t, 0.0, 0.0, 0.0, 20.0, i)),
                ("127.0.0.1", port),
            )
            state = UavStateEstimate(t, (0, 0, 1), (0, 0, 0), 0, 0, 0, (0, 0, 1), 0, (0, 0, 0), i)
            shim.sendto(wire.encode_state(state), ("127.0.0.1", port))
            try:
                msg = wire.decode(shim.recvfrom(512)[0])
            except TimeoutError:
                continue
            if isinstance(msg, CorrectionOutput):
                got.append(msg)
    return got


@pytest.mark.parametrize(
    ("sig", "policy", "expected"),
    [(signal.SIGTERM, "hold", Stop(0)), (signal.SIGINT, "torque_off", Torque(0))],
)
def test_signal_stops_cleanly_with_the_torque_policy(
    tmp_path: Path, sig: signal.Signals, policy: str, expected: object
) -> None:
    with FakeFirmware(tmp_path) as fw:
        proc, port = _start(fw, tmp_path, "--on-stop", policy)
        try:
            deadline = time.monotonic() + 20.0
            while fw.heartbeats_seen < 5 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert fw.heartbeats_seen >= 5, proc.stderr.read() if proc.poll() is not None else ""
            corrections = _exchange(port, 1.0)
            os.kill(proc.pid, sig)
            _, err = proc.communicate(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, err
        assert [e.message for e in fw.executed] == [expected]
    assert len(corrections) > 20  # about 100 Hz
    last = corrections[-1]
    # The default method (feedforward) corrects the fake's swinging arm, on the shim's setpoint.
    assert last.corrected is not None and last.corrected.roll_rad == pytest.approx(last.roll_rad)
    assert any(c.roll_rad != 0.0 or c.pitch_rad != 0.0 for c in corrections)
    (log_dir,) = (tmp_path / "logs").iterdir()
    log = read_log(log_dir)
    assert log.closed_cleanly and log.problems == ()
    assert "acked" in log.meta["closed"]["reason"]
    kinds = list(log["events"]["kind"])
    assert kinds[0] == "start" and "link_up" in kinds and kinds[-1] == "stop"
    assert len(log["uav_state"]) > 20 and len(log["wrench"]) > 100
    assert log.meta["flight"]["firmware"]["schema_hash"] == SCHEMA_HASH
    assert "[link_up]" in err


def test_schema_mismatch_exits_4_naming_both_hashes(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path, schema_hash=0x12345678) as fw:
        proc, _ = _start(fw, tmp_path)
        try:
            _, err = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 4  # refused to operate: not a configuration error (2)
    assert "0x12345678" in err and f"0x{SCHEMA_HASH:08X}" in err
    (log_dir,) = (tmp_path / "logs").iterdir()
    log = read_log(log_dir)
    assert log.closed_cleanly and "refused" in list(log["events"]["kind"])


def test_bad_options_exit_2(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "daemon", "--model", str(tmp_path / "none.json"),
         "--log-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert r.returncode == 2 and "no such file" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "daemon", "--flight-stack", "tcp://x:1",
         "--log-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert r.returncode == 2 and "unknown flight stack" in r.stderr
