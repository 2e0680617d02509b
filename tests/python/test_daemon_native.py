"""The daemon against the real native firmware build (SIL) on a pty, with virtual servos.

Pulling the link mid-flight: the firmware process is killed (its pty vanishes) and started
again. Skipped when the native build is missing (``make native``).
"""

import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavarm.host.cycle import Correction, CorrectionFlags, CorrectionStatus, Snapshot
from uavarm.host.daemon.app import build_loop, close_loop
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.loop import CycleResult
from uavarm.host.flightstack import SimFlightStack
from uavarm.host.link.ports import serial_opener
from uavarm.host.log import read_log

REPO = Path(__file__).resolve().parents[2]
PROGRAM = REPO / ".pio" / "build" / "native" / "program"
SCHEMA = REPO / "protocol" / "schema.toml"
pytestmark = pytest.mark.skipif(
    not PROGRAM.is_file() or PROGRAM.stat().st_mtime < SCHEMA.stat().st_mtime,
    reason="native firmware not built, or older than protocol/schema.toml (make native)",
)


def now_us() -> int:
    return time.monotonic_ns() // 1000


class Pitch:
    def __call__(self, snapshot: Snapshot) -> Correction:
        if snapshot.stale:
            return Correction(method="test", status=CorrectionStatus.NO_DATA)
        return Correction(pitch_rad=0.03, method="test", status=CorrectionStatus.ACTIVE)


@pytest.fixture
def servos() -> Iterator[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavarm", "sim", "servos", "--pty"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    m = re.search(r"/dev/pts/\d+", proc.stdout.readline())
    assert m, "servo server did not report its pty"
    yield m.group(0)
    proc.terminate()
    proc.wait(timeout=5)


def start_firmware(tmp_path: Path, servo_pty: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [str(PROGRAM), "--host-pty", "--host-link-symlink", str(tmp_path / "host-link"),
         "--params", str(tmp_path / "params.bin"), "--servo-port", servo_pty],
        stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("HOST_PTY ")
    return proc


def active(c: CycleResult) -> bool:
    return bool(c.output.flags & CorrectionFlags.ACTIVE)


def test_firmware_process_reset_mid_flight(tmp_path: Path, servos: str) -> None:
    fw = start_firmware(tmp_path, servos)
    cfg = DaemonConfig(port=str(tmp_path / "host-link"), flight_stack="sim")
    loop = build_loop(
        cfg,
        opener=serial_opener(str(tmp_path / "host-link")),
        flight_stack=SimFlightStack(),
        step=Pitch(),
        log_dir=tmp_path / "flight",
    )
    cycles: list[CycleResult] = []
    next_cycle = 0

    def run(until, timeout_s: float = 5.0) -> None:  # type: ignore[no-untyped-def]
        nonlocal next_cycle
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            now = now_us()
            loop.poll_link(now)
            if now >= next_cycle:
                cycles.append(loop.cycle(now))
                next_cycle = now + 10_000
            if until():
                return
            loop.link.wait_readable(0.002)
        raise AssertionError("condition not met")

    try:
        run(lambda: bool(cycles) and active(cycles[-1]))
        # Up for over a second: the restart then shows as STATUS uptime going back.
        run(lambda: loop.store.status is not None and loop.store.status.uptime_s >= 1)
        t_pull = now_us()
        fw.kill()
        fw.wait()
        run(lambda: now_us() - t_pull > 150_000)  # the daemon keeps cycling without a port
        fw = start_firmware(tmp_path, servos)  # a new process, a new pty behind the symlink
        t_new = now_us()
        run(lambda: loop.link.stats().reconnects == 1 and active(cycles[-1]))
        t_back = now_us()
        # Its clock is the host's monotonic clock: the restart shows in STATUS (uptime).
        run(lambda: loop.link.stats().reboots == 1, timeout_s=1.0)
    finally:
        fw.terminate()
        fw.wait(timeout=5)
    after = [c for c in cycles if c.snapshot.now_us > t_pull]
    first_stale = next(c for c in after if c.output.flags & CorrectionFlags.STALE)
    assert (
        first_stale.snapshot.now_us - t_pull <= 50_000 + 150_000
    )  # bound + scheduling slack on a loaded machine
    gap = [c for c in after if c.snapshot.now_us >= first_stale.snapshot.now_us]
    resumed = next(i for i, c in enumerate(gap) if active(c))
    assert resumed >= 10 and all(c.output.pitch_rad == 0.0 for c in gap[:resumed])
    assert t_back - t_new < 1_000_000
    stats = loop.link.stats()
    assert stats.reconnects == 1 and stats.reboots == 1
    d = loop.log.directory if loop.log else tmp_path
    close_loop(loop, "test end")
    log = read_log(d)
    kinds = list(log["events"]["kind"])
    assert kinds.count("link_up") == 2 and "link_down" in kinds and "reboot" in kinds
    assert "stale" in set(log["correction"]["status"])
    assert len(log["wrench"]) > 50 and len(log["joint_state"]) > 25
    print(f"reconnect {(t_back - t_new) / 1000:.0f} ms after the new firmware reported its pty")
