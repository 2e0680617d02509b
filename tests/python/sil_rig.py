"""The software-in-the-loop rig the daemon tests share: virtual servos, the native firmware.

``firmware`` starts the virtual XL-320s (``uavarm sim servos --pty``) and the native firmware
build on its host-link pty; ``model`` identifies a model file with ``uavarm identify`` from
short synthetic flight logs; :class:`Shim` is a flight stack speaking docs/flight-stack.md's
UDP format. Tests using them skip when the native build is missing or stale (``make native``).
"""

from __future__ import annotations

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
needs_native = pytest.mark.skipif(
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


def free_udp_port() -> int:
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
