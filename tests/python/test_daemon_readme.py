"""Issue 16's proof: the README's daemon command corrects within 1 s of the first arm move.

Everything is the real thing except the hardware: virtual XL-320s on a pty, the native
firmware build (SIL) on its host-link pty, a model identified by ``uavarm identify`` from
short synthetic flight logs, and the README's command line

    uavarm daemon --port PORT --model model.json --flight-stack udp://127.0.0.1:PORT

(plus only ``--log-dir`` and, through ``RUNTIME_DIRECTORY``, the control socket in the test's
directory). A UDP shim speaking docs/flight-stack.md's format sends ATTITUDE_SETPOINT at hover
thrust and UAV_STATE at 100 Hz and reads the CORRECTION datagrams; the arm is moved with
``uavarm arm clear-faults``, ``torque on`` and ``move`` through the daemon's control socket.
"""

from __future__ import annotations

import json
import math
import os
import re
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from uavarm.host.ident.synthetic import SyntheticFlight, write_log

REPO = Path(__file__).resolve().parents[2]
PROGRAM = REPO / ".pio" / "build" / "native" / "program"
SCHEMA = REPO / "protocol" / "schema.toml"
pytestmark = pytest.mark.skipif(
    not PROGRAM.is_file() or PROGRAM.stat().st_mtime < SCHEMA.stat().st_mtime,
    reason="native firmware not built, or older than protocol/schema.toml (make native)",
)

# docs/flight-stack.md, format version 1.
HEADER = struct.Struct("<4sBBHIq")
ATTITUDE_SETPOINT, UAV_STATE, CORRECTION = 1, 2, 3
ACTIVE = 1
HOVER_THRUST_N = 2.7 * 9.80665  # UAV and arm


@dataclass(frozen=True)
class Correction:
    """One CORRECTION datagram and when the shim read it (CLOCK_MONOTONIC, µs)."""

    rx_us: int
    flags: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float

    @property
    def active(self) -> bool:
        return bool(self.flags & ACTIVE)

    @property
    def nonzero(self) -> bool:
        return any(v != 0.0 for v in (self.roll_rad, self.pitch_rad, self.yaw_rad))


class Shim(threading.Thread):
    """The flight stack's side: setpoints and state at 100 Hz out, corrections in."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.daemon_addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(0.002)
        self.corrections: list[Correction] = []
        self.rejected = 0
        self._halt = threading.Event()
        self._seq = 0

    def _send(self, kind: int, body: bytes) -> None:
        self._seq += 1
        t_us = time.monotonic_ns() // 1000
        self.sock.sendto(HEADER.pack(b"UAFS", 1, kind, 0, self._seq, t_us) + body, self.daemon_addr)

    def run(self) -> None:
        next_s = time.monotonic()
        while not self._halt.is_set():
            if time.monotonic() >= next_s:
                next_s += 0.01
                self._send(ATTITUDE_SETPOINT, struct.pack("<4d", 0.0, 0.0, 0.0, HOVER_THRUST_N))
                hover = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # pos, vel, attitude
                reference = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)  # pos, yaw, vel
                self._send(UAV_STATE, struct.pack("<16d", *hover, *reference))
            try:
                data = self.sock.recv(512)
            except TimeoutError:
                continue
            rx_us = time.monotonic_ns() // 1000
            magic, version, kind, *_ = HEADER.unpack_from(data)
            if (magic, version, kind, len(data)) != (b"UAFS", 1, CORRECTION, 116):
                self.rejected += 1
                continue
            flags, _sp_seq, *values = struct.unpack_from("<II4d3d3dd", data, HEADER.size)
            roll, pitch, yaw = values[4:7]
            self.corrections.append(Correction(rx_us, flags, roll, pitch, yaw))

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=10)
        self.sock.close()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def model(tmp_path: Path) -> Path:
    """A model file the way the project makes one: ``uavarm identify`` on flight logs."""
    logs = [write_log(tmp_path / f"ident{s}", SyntheticFlight(duration_s=30.0, seed=s))
            for s in (41, 42)]  # fmt: skip
    out = tmp_path / "model.json"
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "identify", *map(str, logs), "--out", str(out), "-q",
         "--max-delay", "2", "--max-output-lags", "1", "--max-input-lags", "1",
         "--refine-top", "2"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture
def firmware(tmp_path: Path) -> Iterator[Path]:
    """Virtual servos and the native firmware; yields the firmware's host-link symlink."""
    servos = subprocess.Popen(
        [sys.executable, "-m", "uavarm", "sim", "servos", "--pty"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert servos.stdout is not None
    m = re.search(r"/dev/pts/\d+", servos.stdout.readline())
    assert m, "servo server did not report its pty"
    link = tmp_path / "host-link"
    fw = subprocess.Popen(
        [str(PROGRAM), "--host-pty", "--host-link-symlink", str(link),
         "--params", str(tmp_path / "params.bin"), "--servo-port", m.group(0)],
        stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert fw.stdout is not None and fw.stdout.readline().startswith("HOST_PTY ")
    try:
        yield link
    finally:
        for proc in (fw, servos):
            proc.terminate()
            proc.wait(timeout=10)


def _arm(socket_path: Path, *args: str) -> dict[str, object]:
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "arm", *args, "--daemon", str(socket_path), "--json"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 0, f"uavarm arm {' '.join(args)}: {r.stderr}{r.stdout}"
    reply = json.loads(r.stdout)
    assert isinstance(reply, dict)
    return reply


def _wait(what: str, cond, timeout_s: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


def test_readme_daemon_corrects_within_1s_of_the_first_arm_move(
    tmp_path: Path, model: Path, firmware: Path
) -> None:
    udp_port = _free_udp_port()
    run_dir = tmp_path / "run"
    run_dir.mkdir(mode=0o750)
    control = run_dir / "control.sock"
    readme = ["uavarm", "daemon", "--port", str(firmware), "--model", str(model),
              "--flight-stack", f"udp://127.0.0.1:{udp_port}"]  # fmt: skip
    daemon = subprocess.Popen(
        [sys.executable, "-m", *readme, "--log-dir", str(tmp_path / "logs")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, RUNTIME_DIRECTORY=str(run_dir)),
    )  # fmt: skip
    shim = Shim(udp_port)
    shim.start()
    try:
        _wait("no control socket", lambda: control.exists() or daemon.poll() is not None)
        assert daemon.poll() is None, daemon.communicate()[1]
        _wait(
            "link not up",
            lambda: json.loads(
                subprocess.run(
                    [sys.executable, "-m", "uavarm", "arm", "status", "--json",
                     "--daemon", str(control)],
                    capture_output=True, text=True, timeout=60,
                ).stdout or "{}"
            ).get("link", {}).get("state") == "up",
            timeout_s=60,
        )  # fmt: skip
        _wait("no fresh corrections", lambda: len(shim.corrections) > 50)
        # Virtual servos answering late on a loaded machine latch SERVO*_NO_REPLY at start:
        # clear what has passed, as a user would, before switching the torque on.
        _arm(control, "clear-faults")
        torque = _arm(control, "torque", "on")
        assert torque["outcome"] == "acked"
        time.sleep(0.5)
        before = list(shim.corrections)
        move = _arm(control, "move", "--joints", "0.5", "2.6", "--duration", "1")
        assert move["outcome"] == "acked" and move["command"] == "SET_JOINT_TARGET"
        ack_us = int(move["done_us"])  # type: ignore[call-overload]
        _wait("no corrections after the move", lambda: any(
            c.rx_us > ack_us + 1_000_000 for c in shim.corrections))  # fmt: skip
    finally:
        shim.stop()
        if daemon.poll() is None:
            daemon.terminate()
        _, err = daemon.communicate(timeout=30)
    # The arm hung straight down: nothing to correct before the move.
    assert before and not any(c.active and c.nonzero for c in before[-50:]), err
    window = [c for c in shim.corrections if ack_us <= c.rx_us <= ack_us + 1_000_000]
    assert len(window) > 50  # about 100 Hz
    first = next((c for c in window if c.active and c.nonzero), None)
    assert first is not None, f"no active, non-zero correction within 1 s of the ACK\n{err}"
    largest = max(max(abs(c.roll_rad), abs(c.pitch_rad), abs(c.yaw_rad)) for c in window)
    assert math.isfinite(largest) and largest > 1e-3  # rad: a real correction, not round-off
    assert shim.rejected == 0
    print(f"first active correction {(first.rx_us - ack_us) / 1000:.0f} ms after the ACK; "
          f"largest addition {math.degrees(largest):.2f} deg")  # fmt: skip
    assert daemon.returncode == 0, err
