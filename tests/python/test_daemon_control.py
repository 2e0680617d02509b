"""The daemon's control socket: requests, replies, the socket file, and ``uavarm arm move``."""

from __future__ import annotations

import json
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from fakepeer import FakeFirmware

from uavarm.host.daemon.app import build_loop, close_loop
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.control import (
    BadRequest,
    ControlServer,
    ControlSocketError,
    default_control_socket,
    parse_request,
)
from uavarm.host.daemon.control_client import (
    ControlClientError,
    control_request,
    control_socket_candidates,
)
from uavarm.host.daemon.loop import DaemonLoop
from uavarm.host.daemon.runner import run_realtime
from uavarm.host.flightstack import SimFlightStack
from uavarm.host.link.ports import serial_opener
from uavarm.host.log import read_log
from uavarm.protocol.messages import (
    ClearFaults,
    FaultBit,
    IkBranch,
    NackCode,
    SetCartesianTarget,
    SetJointTarget,
    Stop,
    StopKind,
    Torque,
)


# ------------------------------------------------------------------------------ pure parts
def test_default_path_follows_systemd_then_xdg_then_tmp() -> None:
    assert default_control_socket({"RUNTIME_DIRECTORY": "/run/uavarm:/run/other"}) == Path(
        "/run/uavarm/control.sock"
    )
    assert default_control_socket({"XDG_RUNTIME_DIR": "/run/user/1000"}) == Path(
        "/run/user/1000/uavarm/control.sock"
    )
    assert default_control_socket({}, uid=1234) == Path("/tmp/uavarm-1234/control.sock")
    # A client without the daemon's environment also tries the unit's socket.
    assert control_socket_candidates({"XDG_RUNTIME_DIR": "/run/user/7"}) == [
        Path("/run/user/7/uavarm/control.sock"),
        Path("/run/uavarm/control.sock"),
    ]


def _req(**fields: Any) -> bytes:
    return json.dumps(fields).encode()


def test_requests_become_the_protocols_commands() -> None:
    r = parse_request(_req(op="move_joints", joint_angle_rad=[0.5, 3.0], duration_s=2, id=7))
    assert r.message == SetJointTarget((0.5, 3.0), 2.0, 0.0) and r.request_id == 7
    r = parse_request(_req(op="move_point", point_m_m=[0.1, 0, -0.2], ik_branch="secondary"))
    assert r.message == SetCartesianTarget((0.1, 0.0, -0.2), int(IkBranch.SECONDARY), 0.0, 0.0)
    assert parse_request(_req(op="stop")).message == Stop(int(StopKind.DECELERATE))
    assert parse_request(_req(op="stop", kind="freeze")).message == Stop(int(StopKind.FREEZE))
    assert parse_request(_req(op="torque", enable=False)).message == Torque(0)
    assert parse_request(_req(op="status")).message is None
    assert parse_request(_req(op="clear_faults")).message == ClearFaults(0xFFFFFFFF)
    one = parse_request(_req(op="clear_faults", faults=["TRACKING_ERROR"])).message
    assert one == ClearFaults(int(FaultBit.TRACKING_ERROR))


@pytest.mark.parametrize(
    ("data", "why"),
    [
        (b"{not json", "not a JSON request"),
        (b"[1, 2]", "JSON object"),
        (_req(op="fly"), "op: expected one of"),
        (_req(op="move_joints", joint_angle_rad=[1.0]), "list of 2 numbers"),
        (_req(op="move_joints", joint_angle_rad=[1.0, "x"]), "expected a number"),
        (_req(op="move_joints", joint_angle_rad=[1.0, True]), "expected a number"),
        (b'{"op": "move_joints", "joint_angle_rad": [NaN, 3]}', "finite 32-bit float"),
        (_req(op="move_joints", joint_angle_rad=[1e39, 3]), "finite 32-bit float"),
        (_req(op="move_joints", joint_angle_rad=[1, 3], duration_s=-1), ">= 0"),
        (_req(op="move_point", point_m_m=[0, 0, -0.2], ik_branch="left"), "ik_branch"),
        (_req(op="torque", enable=1), "true or false"),
        (_req(op="stop", kind="slam"), "kind"),
        (_req(op="clear_faults", faults=["NOT_A_FAULT"]), "faults: expected"),
    ],
)
def test_bad_requests_are_refused_with_the_reason(data: bytes, why: str) -> None:
    with pytest.raises(BadRequest, match=why):
        parse_request(data)


# ------------------------------------------------------------------------------ the socket file
def test_socket_is_0660_in_a_private_directory_and_removed_on_close(tmp_path: Path) -> None:
    path = tmp_path / "run" / "control.sock"
    server = ControlServer(path)
    try:
        assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
        assert stat.S_ISSOCK(path.stat().st_mode)
        assert stat.S_IMODE(path.stat().st_mode) == 0o660
    finally:
        server.close()
    assert not path.exists()


def test_stale_socket_is_replaced_a_live_one_refused(tmp_path: Path) -> None:
    path = tmp_path / "control.sock"
    dead = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    dead.bind(str(path))
    dead.close()  # what a killed daemon leaves behind
    server = ControlServer(path)
    try:
        with pytest.raises(ControlSocketError, match=f"another uavarm daemon \\(pid {os.getpid()}"):
            ControlServer(path)
        assert path.exists()  # the refusal did not take the live daemon's socket away
    finally:
        server.close()


def test_a_successors_socket_is_not_removed(tmp_path: Path) -> None:
    path = tmp_path / "control.sock"
    first = ControlServer(path)
    path.unlink()
    second = ControlServer(path)
    first.close()
    assert path.exists()
    second.close()
    assert not path.exists()


def test_unsafe_places_are_refused(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(ControlSocketError, match="not a socket"):
        ControlServer(tmp_path / "file")
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    with pytest.raises(ControlSocketError, match="writable by others"):
        ControlServer(shared / "control.sock")
    with pytest.raises(ControlSocketError, match="cannot create"):
        ControlServer(tmp_path / "no" / "such" / "control.sock")


# ------------------------------------------------------------------------------ a running loop
@contextmanager
def running_daemon(
    tmp_path: Path, port: Path, **server_options: Any
) -> Iterator[tuple[DaemonLoop, ControlServer]]:
    """The daemon's loop in real time (a test thread) with a control server in its cycle."""
    cfg = DaemonConfig(port=str(port), flight_stack="sim")
    loop = build_loop(
        cfg,
        opener=serial_opener(str(port)),
        flight_stack=SimFlightStack(),
        log_dir=tmp_path / "flight",
    )
    server = ControlServer(tmp_path / "control.sock", **server_options)
    stop = threading.Event()
    runner = threading.Thread(
        target=run_realtime,
        args=(loop, stop),
        kwargs={"after_cycle": lambda now_us: server.poll(loop, now_us)},
    )
    runner.start()
    try:
        yield loop, server
    finally:
        stop.set()
        runner.join(timeout=30)
        server.close()
        close_loop(loop, "test end")


def _wait_up(loop: DaemonLoop, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if loop.link.is_up and loop.store.status is not None:
            return
        time.sleep(0.02)
    raise AssertionError("link did not come up")


def test_moves_are_forwarded_and_answered_on_ack(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw, running_daemon(tmp_path, fw.port_path) as (loop, server):
        _wait_up(loop)
        sock = server.path
        requests = [
            {"op": "torque", "enable": True},
            {"op": "move_joints", "joint_angle_rad": [0.4, 2.9], "duration_s": 1.5, "id": "a"},
            {"op": "move_point", "point_m_m": [0.1, 0.0, -0.2], "max_speed_rad_s": 1.0},
            {"op": "stop", "kind": "freeze"},
        ]
        replies = [control_request(r, sock) for r in requests]
        executed = [e.message for e in fw.executed]
    assert [r["outcome"] for r in replies] == ["acked"] * 4
    assert all(r["ok"] is True and r["v"] == 1 for r in replies)
    assert [r["command"] for r in replies] == [
        "TORQUE",
        "SET_JOINT_TARGET",
        "SET_CARTESIAN_TARGET",
        "STOP",
    ]
    assert replies[1]["id"] == "a" and replies[1]["attempts"] == 1
    assert executed[:4] == [
        Torque(1),
        SetJointTarget((pytest.approx(0.4), pytest.approx(2.9)), 1.5, 0.0),  # f32
        SetCartesianTarget(
            (pytest.approx(0.1), 0.0, pytest.approx(-0.2)), int(IkBranch.NEAREST), 0.0, 1.0
        ),
        Stop(int(StopKind.FREEZE)),
    ]
    log = read_log(tmp_path / "flight")
    texts = [
        t
        for k, t in zip(log["events"]["kind"], log["events"]["text"], strict=True)
        if k == "control"
    ]
    assert len(texts) == 4 and all("acked" in t and f"uid {os.getuid()}" in t for t in texts)


def test_a_nack_is_reported_with_its_code(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw, running_daemon(tmp_path, fw.port_path) as (loop, server):
        _wait_up(loop)
        fw.script.nack_next = NackCode.WRONG_MODE
        reply = control_request({"op": "move_joints", "joint_angle_rad": [0, 3]}, server.path)
    assert reply["ok"] is False and reply["outcome"] == "nacked"
    assert reply["nack_code"] == "WRONG_MODE" and reply["command"] == "SET_JOINT_TARGET"
    assert "WRONG_MODE" in reply["error"] and "torque on" in reply["error"]


def test_a_lost_command_times_out_after_the_retries(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw, running_daemon(tmp_path, fw.port_path) as (loop, server):
        _wait_up(loop)
        fw.script.ignore_commands = True
        reply = control_request({"op": "stop"}, server.path)
    assert reply["ok"] is False and reply["outcome"] == "timed_out"
    assert reply["attempts"] == 1 + loop.config.command_retries
    assert "no answer" in reply["error"]


def test_link_down_is_answered_at_once(tmp_path: Path) -> None:
    with running_daemon(tmp_path, tmp_path / "ttyNONE") as (_loop, server):
        reply = control_request({"op": "torque", "enable": True}, server.path, timeout_s=5.0)
        status = control_request({"op": "status"}, server.path)
    assert reply["ok"] is False and reply["outcome"] == "link_down"
    assert "torque on not sent" in reply["error"]
    assert status["ok"] is True and status["link"]["state"] == "disconnected"
    assert status["firmware"] is None and status["joints"] is None


def test_status_tells_link_mode_joints_and_correction(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw, running_daemon(tmp_path, fw.port_path) as (loop, server):
        _wait_up(loop)
        reply = control_request({"op": "status", "id": 3}, server.path)
    assert reply["ok"] is True and reply["op"] == "status" and reply["id"] == 3
    assert reply["link"]["state"] == "up" and "schema 0x" in reply["link"]["firmware"]
    assert reply["firmware"]["mode"] == "HOLD" and reply["firmware"]["torque_on"] is True
    assert reply["firmware"]["faults_latched"] == []
    assert len(reply["joints"]["measured_angle_rad"]) == 2
    correction = reply["correction"]
    assert isinstance(correction["method"], str) and isinstance(correction["status"], str)
    assert len(correction["offset_w_m"]) == 3 and correction["age_ms"] >= 0.0
    assert reply["loop"]["cycles"] > 0


def test_garbage_and_too_many_clients_get_an_answer(tmp_path: Path) -> None:
    with running_daemon(tmp_path, tmp_path / "ttyNONE", max_clients=2) as (_loop, server):
        held = []
        for _ in range(2):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            s.settimeout(10)
            s.connect(str(server.path))
            held.append(s)
        held[0].send(b"\xff\xfe")
        bad = json.loads(held[0].recv(4096))
        third = control_request({"op": "status"}, server.path)
        for s in held:
            s.close()
        with pytest.raises(ControlClientError, match="no uavarm daemon is listening"):
            control_request({"op": "status"}, server.path.with_name("other.sock"))
    assert bad["ok"] is False and bad["outcome"] == "bad_request"
    assert third["ok"] is False and third["outcome"] == "busy"


def test_pending_commands_are_answered_when_the_daemon_stops(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw:
        fw.script.ignore_commands = True
        with running_daemon(tmp_path, fw.port_path, safety_timeout_us=60_000_000) as (loop, server):
            _wait_up(loop)
            s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            s.settimeout(20)
            s.connect(str(server.path))
            s.send(_req(op="torque", enable=False))
            # The link gives up after its retries; until then the request is pending.
            deadline = time.monotonic() + 10
            while server.pending == 0 and time.monotonic() < deadline:
                time.sleep(0.001)
            assert server.pending == 1
            server.close()
            reply = json.loads(s.recv(4096))
            s.close()
    assert reply["outcome"] in ("daemon_stopping", "timed_out")
    assert reply["ok"] is False and reply["error"]


# ------------------------------------------------------------------------------ the commands
def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _daemon(fw: FakeFirmware, tmp_path: Path, run_dir: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, RUNTIME_DIRECTORY=str(run_dir))
    return subprocess.Popen(
        [sys.executable, "-m", "uavarm", "daemon", "--port", str(fw.port_path),
         "--flight-stack", f"udp://127.0.0.1:{_free_udp_port()}",
         "--log-dir", str(tmp_path / "logs")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip


def _arm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavarm", "arm", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def _wait_for(path: Path, proc: subprocess.Popen[str], timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "the daemon did not create its control socket"
        time.sleep(0.05)


def test_arm_commands_through_a_daemon_process(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir(mode=0o750)
    sock = str(run_dir / "control.sock")
    with FakeFirmware(tmp_path) as fw:
        proc = _daemon(fw, tmp_path, run_dir)
        try:
            _wait_for(run_dir / "control.sock", proc)
            deadline = time.monotonic() + 20
            while fw.heartbeats_seen < 3 and time.monotonic() < deadline:
                time.sleep(0.02)
            status = _arm("status", "--json", "--daemon", sock)
            human = _arm("status", "--daemon", sock)
            moved = _arm("move", "--joints", "20", "170", "--deg", "--duration", "1",
                         "--daemon", sock)  # fmt: skip
            fw.script.nack_next = NackCode.OVER_LIMIT
            refused = _arm("move", "--point", "0.1", "0", "-0.2", "--daemon", sock)
            off = _arm("torque", "off", "--daemon", sock)
            cleared = _arm("clear-faults", "--daemon", sock)
            stopped = _arm("stop", "--daemon", sock)
            os.kill(proc.pid, signal.SIGTERM)
            _, err = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
        executed = [e.message for e in fw.executed]
    assert status.returncode == 0, status.stderr
    assert json.loads(status.stdout)["link"]["state"] == "up"
    assert human.returncode == 0 and "link        up" in human.stdout
    assert moved.returncode == 0, moved.stderr
    assert "SET_JOINT_TARGET acknowledged" in moved.stdout
    assert refused.returncode == 1 and refused.stdout == ""
    assert refused.stderr.strip().count("\n") == 0  # one line
    assert "firmware refused SET_CARTESIAN_TARGET: OVER_LIMIT" in refused.stderr
    assert off.returncode == 0 and stopped.returncode == 0 and cleared.returncode == 0
    assert executed[0] == SetJointTarget(
        (pytest.approx(0.349066), pytest.approx(2.967060)), 1.0, 0.0
    )
    assert executed[1:4] == [Torque(0), ClearFaults(0xFFFFFFFF), Stop(int(StopKind.DECELERATE))]
    assert proc.returncode == 0, err
    assert "[control]" in err
    assert not (run_dir / "control.sock").exists()  # removed on exit


def test_arm_move_without_a_daemon_says_so(tmp_path: Path) -> None:
    r = _arm("move", "--joints", "0", "3.14", "--daemon", str(tmp_path / "control.sock"))
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "no uavarm daemon is listening on" in r.stderr
    bad = _arm("move", "--point", "0", "0", "-0.25", "--deg", "--daemon", str(tmp_path / "x"))
    assert bad.returncode == 2 and "--deg" in bad.stderr


def test_a_second_daemon_on_the_same_socket_is_refused(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir(mode=0o700)
    with FakeFirmware(tmp_path) as fw:
        first = _daemon(fw, tmp_path, run_dir)
        try:
            _wait_for(run_dir / "control.sock", first)
            second = _daemon(fw, tmp_path, run_dir)
            _, err = second.communicate(timeout=30)
            # Any configuration error exits with the same code as this one.
            config_error = subprocess.run(
                [sys.executable, "-m", "uavarm", "daemon", "--flight-stack", "tcp://x:1",
                 "--log-dir", str(tmp_path / "logs2")],
                capture_output=True, text=True, timeout=30,
                env=dict(os.environ, RUNTIME_DIRECTORY=str(tmp_path)),
            )  # fmt: skip
        finally:
            first.terminate()
            first.communicate(timeout=20)
    assert second.returncode == config_error.returncode != 0
    assert f"another uavarm daemon (pid {first.pid}) is listening on" in err
    assert len(list((tmp_path / "logs").iterdir())) == 1  # the refused one wrote no log
