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
import subprocess
import sys
import time
from pathlib import Path

from sil_rig import Shim, firmware, free_udp_port, model, needs_native

pytestmark = needs_native
__all__ = ["firmware", "model"]  # fixtures, used by name


def _arm(socket_path: Path, *args: str) -> dict[str, object]:
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "arm", *args, "--daemon", str(socket_path), "--json"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 0, f"uavarm arm {' '.join(args)}: {r.stderr}{r.stdout}"
    reply = json.loads(r.stdout)
    assert isinstance(reply, dict)
    return reply


def _status(socket_path: Path) -> dict[str, object]:
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "arm", "status", "--json", "--daemon", str(socket_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    reply = json.loads(r.stdout or "{}")
    assert isinstance(reply, dict)
    return reply


def _arm_try(socket_path: Path, *args: str) -> dict[str, object]:
    """The daemon's JSON reply, refused or not (a NACK exits 1 with the reply on stdout)."""
    r = subprocess.run(
        [sys.executable, "-m", "uavarm", "arm", *args, "--daemon", str(socket_path), "--json"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    reply = json.loads(r.stdout or "{}")
    assert isinstance(reply, dict), r.stderr
    return reply


def _mode_is(socket_path: Path, modes: tuple[str, ...], within_s: float) -> bool:
    """True once STATUS shows one of ``modes`` (HOLD: with torque on).

    A latched fault that blocks motion shows as mode FAULT; others (a LOOP_OVERRUN of the
    SIL process on a loaded machine) leave the arm holding and moving.
    """
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        fw = _status(socket_path).get("firmware")
        if (
            isinstance(fw, dict)
            and fw.get("mode") in modes
            and (fw.get("mode") != "HOLD" or fw.get("torque_on"))
        ):
            return True
        time.sleep(0.1)
    return False


def _wait(what: str, cond, timeout_s: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


def test_readme_daemon_corrects_within_1s_of_the_first_arm_move(
    tmp_path: Path, model: Path, firmware: Path
) -> None:
    udp_port = free_udp_port()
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
        # Virtual servos answering late on a loaded machine latch SERVO*_NO_REPLY at start
        # (and a clear-faults boots the servos again): as a user would, clear, switch the
        # torque on and look at `uavarm arm status` until the arm holds with nothing latched.
        deadline = time.monotonic() + 60.0
        while True:
            _arm(control, "clear-faults")
            if _mode_is(control, ("IDLE", "HOLD"), within_s=5.0):
                torque = _arm_try(control, "torque", "on")
                if torque.get("outcome") == "acked" and _mode_is(control, ("HOLD",), 5.0):
                    break
            assert time.monotonic() < deadline, f"the arm never held: {_status(control)}"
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
