"""Fault campaign against the running native firmware (SIL): stalls, restarts, a hung loop.

The native build on a pty with virtual XL-320s (``uavarm sim servos --pty``), driven through
the host link layer (:class:`uavarm.host.link.session.Link`), not the daemon. Each case
injects one fault into the firmware *process* and judges it from the firmware's own telemetry
(JOINT_STATE, STATUS, LOG, HELLO_REPLY):

- a stall (SIGSTOP, then SIGCONT) of 0.1, 0.3, 1 and 2 s in the middle of a move: no setpoint
  jump (the planned angle's change between consecutive JOINT_STATEs never exceeds the joint's
  speed limit times the sample interval, the interval capped at 2.5 nominal periods so that a
  stall counts as one period and a late pass or a lost frame as more; plus 0.005 rad), and
  HEARTBEAT_TIMEOUT latched at the first loop pass after every stall longer than the 250 ms
  timeout although the host kept heartbeating into the link all along;
- the process killed and started again: torque on, holding the pose it had;
- CLEAR_FAULTS after the TORQUE_OFF fault policy (the stop button): torque back on, holding;
- the loop hung on purpose (SIGUSR2): the watchdog restarts the process, which reports
  WATCHDOG_RESET and holds;
- the servos "powered" 3 s after the board (their process stopped): BOOT with NO_REPLY active
  but not latched and a LOG line per retry, then the boot completes.

The measured outcomes are printed (``pytest -s``) and recorded in docs/faults.md. Skipped when
the native build is missing or older than the schema (``make native``).
"""

from __future__ import annotations

import itertools
import math
import re
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from uavarm.host.link.commands import CommandResult, Outcome
from uavarm.host.link.ports import serial_opener
from uavarm.host.link.session import Link, LinkConfig
from uavarm.protocol.messages import (
    PARAMS_BY_NAME,
    ClearFaults,
    FaultBit,
    JointState,
    Log,
    Mode,
    SetJointTarget,
    SetParam,
    Status,
    Torque,
)

REPO = Path(__file__).resolve().parents[2]
PROGRAM = REPO / ".pio" / "build" / "native" / "program"
SCHEMA = REPO / "protocol" / "schema.toml"
pytestmark = pytest.mark.skipif(
    not PROGRAM.is_file() or PROGRAM.stat().st_mtime < SCHEMA.stat().st_mtime,
    reason="native firmware not built, or older than protocol/schema.toml (make native)",
)

MAX_VEL_RAD_S = (
    PARAMS_BY_NAME["j1_max_vel_rad_s"].default,
    PARAMS_BY_NAME["j2_max_vel_rad_s"].default,
)
HEARTBEAT_TIMEOUT_MS = int(PARAMS_BY_NAME["heartbeat_timeout_ms"].default)
JOINT_STATE_HZ = int(PARAMS_BY_NAME["joint_state_hz"].default)
STEP_INTERVAL_CAP_S = 2.5 / JOINT_STATE_HZ
STEP_TOLERANCE_RAD = 0.005
NO_REPLY = FaultBit.SERVO1_NO_REPLY | FaultBit.SERVO2_NO_REPLY
# The firmware's servo faults can latch on a loaded machine (the virtual servos missing 5 bus
# cycles); they are not what this file tests, so they are cleared when they get in the way.
SERVO_FAULTS = NO_REPLY | FaultBit.SERVO1_HW_ERROR | FaultBit.SERVO2_HW_ERROR


def now_us() -> int:
    return time.monotonic_ns() // 1000


class Servos:
    """``uavarm sim servos --pty`` in its own process."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uavarm", "sim", "servos", "--pty"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        assert self.proc.stdout is not None
        m = re.search(r"/dev/pts/\d+", self.proc.stdout.readline())
        assert m, "servo server did not report its pty"
        self.pty = m.group(0)

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGCONT)
        self.proc.terminate()
        self.proc.wait(timeout=5)


class Firmware:
    """The native firmware on a pty behind a symlink (a new pty after every restart)."""

    def __init__(self, tmp_path: Path, servo_pty: str) -> None:
        self.link_path = tmp_path / "host-link"
        self.args = [
            str(PROGRAM), "--host-pty", "--host-link-symlink", str(self.link_path),
            "--params", str(tmp_path / "params.bin"), "--servo-port", servo_pty,
        ]  # fmt: skip
        self.proc: subprocess.Popen[str] | None = None
        self.start()

    def start(self) -> int:
        """Start the process; returns the host time it reported its pty."""
        self.proc = subprocess.Popen(
            self.args, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True
        )
        assert self.wait_host_pty(5.0), "the firmware did not report its pty"
        return now_us()

    def wait_host_pty(self, timeout_s: float) -> bool:
        """Wait for a "HOST_PTY" line (the process prints one at every start)."""
        assert self.proc is not None and self.proc.stdout is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.05)
            if ready:
                line = self.proc.stdout.readline()
                if line.startswith("HOST_PTY "):
                    return True
                if not line:
                    return False
        return False

    def signal(self, sig: int) -> None:
        assert self.proc is not None
        self.proc.send_signal(sig)

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.kill()
        self.proc.wait(timeout=5)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)
            self.proc.terminate()
            self.proc.wait(timeout=5)


@dataclass
class Seen:
    """Telemetry as it arrived: (firmware t_us unwrapped, host arrival us, message)."""

    joint: list[tuple[int, int, JointState]] = field(default_factory=list)
    status: list[tuple[int, Status]] = field(default_factory=list)
    logs: list[tuple[int, int, str]] = field(default_factory=list)


class Host:
    """The host end: the link layer, polled in real time, recording the telemetry."""

    def __init__(self, fw: Firmware) -> None:
        # The link keeps its port and its session through a stalled firmware (no reconnect
        # on silence, no new handshake for want of TIME_SYNC): its HEARTBEATs queue up in the
        # pty, as a board's USB buffers hold them, and whatever the firmware says when it
        # resumes is heard in the old session.
        cfg = LinkConfig(silence_timeout_us=30_000_000, heartbeat_reply_timeout_us=30_000_000)
        self.link = Link(serial_opener(str(fw.link_path)), cfg)
        self.seen = Seen()
        self.results: dict[int, CommandResult] = {}

    def pump(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        deadline = time.monotonic() + seconds
        while True:
            t = now_us()
            res = self.link.poll(t)
            for r in res.received:
                m = r.message
                if isinstance(m, JointState) and r.fw_t_us is not None:
                    self.seen.joint.append((r.fw_t_us, r.rx_us, m))
                elif isinstance(m, Status):
                    self.seen.status.append((r.rx_us, m))
                elif isinstance(m, Log):
                    text = m.text[: m.text_len].decode("ascii", "replace")
                    self.seen.logs.append((r.fw_t_us or 0, r.rx_us, text))
            for c in res.commands:
                self.results[c.seq] = c
            if until is not None and until():
                return True
            if time.monotonic() >= deadline:
                return until is None
            self.link.wait_readable(0.002)

    def up(self, timeout_s: float = 10.0) -> None:
        assert self.pump(timeout_s, lambda: self.link.is_up), "no session"

    def command(self, msg: object, timeout_s: float = 5.0) -> CommandResult:
        for _ in range(3):
            self.up()
            seq = self.link.send_command(msg, now_us())  # type: ignore[arg-type]
            self.pump(timeout_s, lambda s=seq: s in self.results)
            r = self.results.get(seq)
            if r is not None and r.outcome is not Outcome.LINK_LOST:
                return r
        raise AssertionError(f"{msg} got no answer")

    def status_where(
        self, pred: Callable[[Status], bool], timeout_s: float, since_us: int | None = None
    ) -> Status | None:
        """The first STATUS (received after since_us, default: now) for which pred holds."""
        start = now_us() if since_us is None else since_us
        first = len(self.seen.status)
        while first > 0 and self.seen.status[first - 1][0] >= start:
            first -= 1
        found: list[Status] = []

        def ok() -> bool:
            for _, st in self.seen.status[first:]:
                if pred(st):
                    found.append(st)
                    return True
            return False

        return found[0] if self.pump(timeout_s, ok) else None

    def logs_since(self, host_us: int, pattern: str) -> list[tuple[int, int, str]]:
        return [e for e in self.seen.logs if e[1] >= host_us and pattern in e[2]]


def holding(s: Status) -> bool:
    return s.mode == Mode.HOLD and bool(s.torque_on)


def hold_ready(host: Host) -> Status:
    """HOLD with torque on, clearing servo faults a loaded machine may have latched.

    A firmware that ended BOOT with torque off gets TORQUE 1 (the restart policy is judged
    by its own test, not made a condition of the others).
    """

    def settled(s: Status) -> bool:
        return holding(s) or s.mode == Mode.IDLE or bool(s.fault_latched & SERVO_FAULTS)

    for _ in range(3):
        s = host.status_where(settled, 3.0)
        if s is not None and holding(s) and not s.fault_latched & SERVO_FAULTS:
            return s
        if s is not None and s.fault_latched & SERVO_FAULTS:
            host.command(ClearFaults(mask=s.fault_latched & SERVO_FAULTS))
        elif s is not None and s.mode == Mode.IDLE:
            host.command(Torque(enable=1))
    s = host.status_where(holding, 3.0)
    assert s is not None, f"not holding: {host.link.last_status}"
    return s


def set_param(host: Host, name: str, value: float) -> None:
    r = host.command(SetParam(param_id=PARAMS_BY_NAME[name].id, value=value))
    assert r.outcome is Outcome.ACKED, r


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[Servos, Firmware, Host]]:
    servos = Servos()
    fw = Firmware(tmp_path, servos.pty)
    host = Host(fw)
    try:
        host.up()
        set_param(host, "status_hz", 50.0)
        yield servos, fw, host
    finally:
        host.link.close()
        fw.stop()
        servos.stop()


def worst_planned_step(samples: list[tuple[int, int, JointState]]) -> tuple[float, float]:
    """Largest (change - bound, change / bound) over consecutive JOINT_STATEs, any joint."""
    worst_excess = -math.inf
    worst_ratio = 0.0
    for (t0, _, a), (t1, _, b) in itertools.pairwise(samples):
        dt_s = min(abs(t1 - t0) * 1e-6, STEP_INTERVAL_CAP_S)
        for j in range(2):
            bound = MAX_VEL_RAD_S[j] * dt_s + STEP_TOLERANCE_RAD
            change = abs(b.planned_angle_rad[j] - a.planned_angle_rad[j])
            worst_excess = max(worst_excess, change - bound)
            worst_ratio = max(worst_ratio, change / bound)
    return worst_excess, worst_ratio


def test_stalls_mid_move_no_setpoint_jump_and_heartbeat_failsafe(
    rig: tuple[Servos, Firmware, Host],
) -> None:
    _, fw, host = rig
    hold_ready(host)
    rows = []
    for i, stall_s in enumerate((0.1, 0.3, 1.0, 2.0)):
        hold_ready(host)
        target = 1.2 if i % 2 == 0 else -1.2
        r = host.command(SetJointTarget(joint_angle_rad=[target, math.pi], duration_s=3.0))
        assert r.outcome is Outcome.ACKED, r
        host.pump(1.4)  # into the fastest part of the 3 s move
        first_js = len(host.seen.joint)
        handshakes = host.link.stats().handshakes
        t_stop = now_us()
        fw.signal(signal.SIGSTOP)
        time.sleep(stall_s)
        fw.signal(signal.SIGCONT)
        t_cont = now_us()
        host.pump(2.0 if stall_s > HEARTBEAT_TIMEOUT_MS / 1000 else 2.5)
        samples = host.seen.joint[first_js - 20 :]
        excess, ratio = worst_planned_step(samples)
        stalled = host.logs_since(t_stop, "loop stalled")
        lost = host.logs_since(t_stop, "heartbeat lost")
        row = {"stall_s": stall_s, "planned_step_ratio": round(ratio, 2),
               "stall_logged_ms": int(stalled[0][2].split()[2]) if stalled else None}  # fmt: skip
        # The plan went on from where it was: every step within the plan's own.
        assert excess <= 0.0, f"{stall_s} s: a setpoint step {excess:+.4f} rad over its bound"
        assert stalled, f"{stall_s} s: the stall was not noticed"
        if stall_s * 1000 > HEARTBEAT_TIMEOUT_MS:
            # Latched at the first pass after the stall, before the queued HEARTBEATs.
            assert lost, f"{stall_s} s: no HEARTBEAT_TIMEOUT although the host was heartbeating"
            row["latched_after_resume_ms"] = round((lost[0][0] - stalled[0][0]) / 1000, 1)
            row["seen_by_host_after_sigcont_ms"] = round((lost[0][1] - t_cont) / 1000, 1)
            assert lost[0][0] - stalled[0][0] < 5_000
            assert lost[0][1] - t_cont < HEARTBEAT_TIMEOUT_MS * 1000
            # It decelerated and holds; the link opened a new session.
            s = hold_ready(host)
            assert s.session_open
        else:
            assert not lost, f"{stall_s} s: a stall shorter than the timeout closed the session"
            assert host.link.stats().handshakes == handshakes
            # The move went on and ended at its target.
            js = host.seen.joint[-1][2]
            assert abs(js.planned_angle_rad[0] - target) < 1e-3
            assert abs(js.measured_angle_rad[0] - target) < 0.03
        rows.append(row)
    print("\nstalls:", *rows, sep="\n  ")


def test_restart_holds_the_pose_with_torque_on(
    rig: tuple[Servos, Firmware, Host], tmp_path: Path
) -> None:
    _, fw, host = rig
    hold_ready(host)
    r = host.command(SetJointTarget(joint_angle_rad=[0.8, math.pi + 0.3], duration_s=1.5))
    assert r.outcome is Outcome.ACKED
    host.pump(2.5)
    before = host.seen.joint[-1][2].measured_angle_rad
    fw.kill()
    host.pump(0.3)
    first_js = len(host.seen.joint)
    t_start = fw.start()
    s = host.status_where(holding, 10.0, since_us=t_start)
    assert s is not None, f"not holding after the restart: {host.link.last_status}"
    t_hold = now_us()
    after = [j for j in host.seen.joint[first_js:] if j[2].mode == Mode.HOLD]
    assert after, "no JOINT_STATE after the restart"
    first_fw_t_ms = after[0][0] / 1000  # the native clock counts from the process start
    for j in range(2):
        assert abs(after[-1][2].measured_angle_rad[j] - before[j]) < 0.02, (before, after[-1])
        assert abs(after[-1][2].planned_angle_rad[j] - after[-1][2].measured_angle_rad[j]) < 0.02
    print(f"\nrestart: JOINT_STATE mode HOLD at fw t {first_fw_t_ms:.0f} ms after the process "
          f"start; STATUS (5 Hz after a restart) HOLD + torque on "
          f"{(t_hold - t_start) / 1000:.0f} ms after it")  # fmt: skip


def test_clear_faults_after_torque_off_policy_holds(rig: tuple[Servos, Firmware, Host]) -> None:
    _, fw, host = rig
    hold_ready(host)
    host.pump(0.5)
    hold_ready(host)
    set_param(host, "fault_policy", 1.0)  # TORQUE_OFF
    fw.signal(signal.SIGUSR1)  # the stop button
    s = host.status_where(
        lambda s: bool(s.fault_latched & FaultBit.STOP_BUTTON) and not s.torque_on, 3.0
    )
    assert s is not None and s.mode == Mode.FAULT, host.link.last_status
    where = host.seen.joint[-1][2].measured_angle_rad
    t_clear = now_us()
    r = host.command(ClearFaults(mask=FaultBit.STOP_BUTTON))
    assert r.outcome is Outcome.ACKED
    s = host.status_where(holding, 3.0, since_us=t_clear)
    assert s is not None, host.link.last_status
    t_hold = now_us()
    js = host.seen.joint[-1][2]
    for j in range(2):
        assert abs(js.measured_angle_rad[j] - where[j]) < 0.02
        assert abs(js.planned_angle_rad[j] - js.measured_angle_rad[j]) < 0.02
    set_param(host, "fault_policy", 0.0)
    print(f"\nCLEAR_FAULTS: HOLD + torque seen {(t_hold - t_clear) / 1000:.0f} ms after sending")


def test_watchdog_restarts_a_hung_loop_which_reports_it(
    rig: tuple[Servos, Firmware, Host],
) -> None:
    _, fw, host = rig
    hold_ready(host)
    t_hang = now_us()
    fw.signal(signal.SIGUSR2)  # the loop spins without feeding the watchdog
    assert fw.wait_host_pty(10.0), "the watchdog did not restart the process"
    t_restart = now_us()
    s = host.status_where(
        lambda s: bool(s.fault_latched & FaultBit.WATCHDOG_RESET) and holding(s),
        10.0,
        since_us=t_restart,
    )
    assert s is not None, host.link.last_status
    assert not s.fault_latched & FaultBit.CRASH_RESET
    assert host.link.firmware is not None and host.link.firmware.reset_cause == 4
    print(f"\nwatchdog: restarted {(t_restart - t_hang) / 1000:.0f} ms after the hang, "
          f"holding with WATCHDOG_RESET {(now_us() - t_hang) / 1000:.0f} ms after it")  # fmt: skip


def test_servos_powered_late_boot_retries_then_holds(tmp_path: Path) -> None:
    servos = Servos()
    servos.signal(signal.SIGSTOP)  # "unpowered": nothing answers on the bus
    fw = Firmware(tmp_path, servos.pty)
    host = Host(fw)
    try:
        host.up()
        set_param(host, "status_hz", 50.0)
        t0 = now_us()
        host.pump(3.0)
        s = host.link.last_status
        assert s is not None and s.mode == Mode.BOOT, s
        assert s.fault_bits & NO_REPLY == NO_REPLY, s
        assert not s.fault_latched & NO_REPLY, s
        retries = host.logs_since(t0 - 1_000_000, "not answering")
        assert len(retries) >= 4, host.seen.logs
        servos.signal(signal.SIGCONT)  # powered
        t_power = now_us()
        s = host.status_where(holding, 5.0, since_us=t_power)
        assert s is not None, host.link.last_status
        assert not s.fault_latched & NO_REPLY and not s.fault_bits & NO_REPLY, s
        print(f"\nservos late: {len(retries)} retry LOG lines in 3 s "
              f"(last: {retries[-1][2]!r}), HOLD {(now_us() - t_power) / 1000:.0f} ms "
              "after the servos came up")  # fmt: skip
    finally:
        host.link.close()
        fw.stop()
        servos.stop()
