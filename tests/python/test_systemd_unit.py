"""The systemd unit keeps the daemon up: it verifies, and its restart policy fits the daemon.

The unit's text is parsed for its policy; the daemon is run for real (against the fake
firmware) to get the exit status of a crash, a signal death, a configuration error and a
schema mismatch, and to receive its READY / WATCHDOG / STOPPING notifications on a socket
the test binds, as systemd would. A restart by systemd itself needs systemd as PID 1.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from fakepeer import FakeFirmware

from uavarm.host.daemon.sdnotify import SystemdNotifier, notify_address, watchdog_interval_us

REPO = Path(__file__).resolve().parents[2]
UNIT = REPO / "tools" / "systemd" / "uavarm-daemon.service"
ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(ANALYZE is None, reason="systemd-analyze not installed")
# systemd treats these as a clean end of a service killed by a signal (no restart).
CLEAN_SIGNALS = {signal.SIGHUP, signal.SIGINT, signal.SIGTERM, signal.SIGPIPE}


def unit_entries(text: str) -> dict[str, dict[str, list[str]]]:
    """Parse a unit file: section -> key -> every value assigned, in order."""
    out: dict[str, dict[str, list[str]]] = {}
    section = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1]
            out.setdefault(section, {})
            continue
        key, _, value = line.partition("=")
        out[section].setdefault(key.strip(), []).append(value.strip())
    return out


SERVICE = unit_entries(UNIT.read_text())["Service"]


def one(key: str) -> str:
    (value,) = SERVICE[key]
    return value


def restarts(returncode: int) -> bool:
    """Tell whether this unit's Restart= policy restarts a main process that ended so.

    ``returncode`` as subprocess reports it: the exit status, or minus the signal number.
    """
    policy = one("Restart")
    prevent = {tok for v in SERVICE.get("RestartPreventExitStatus", []) for tok in v.split()}
    if returncode >= 0:
        if returncode == 0 or str(returncode) in prevent:
            return False
        return policy in ("on-failure", "always")
    sig = signal.Signals(-returncode)
    if sig.name in prevent or sig.name.removeprefix("SIG") in prevent:
        return False
    if sig in CLEAN_SIGNALS:
        return policy == "always"
    return policy in ("on-failure", "on-abnormal", "always")


# ------------------------------------------------------------------------------ the unit's text
def test_unit_policy_as_the_daemon_needs() -> None:
    assert one("Type") == "notify"
    assert one("Restart") == "on-failure"
    assert set(one("RestartPreventExitStatus").split()) == {"2", "4"}
    watchdog = one("WatchdogSec")
    assert watchdog.endswith("s") and float(watchdog[:-1]) >= 1.0
    assert one("CPUSchedulingPolicy") == "fifo" and "Nice" not in SERVICE  # no-op under FIFO
    assert one("StateDirectory") == "uavarm" and one("RuntimeDirectory") == "uavarm"
    exec_start = one("ExecStart")
    assert "--log-dir /var/lib/uavarm/" in exec_start  # inside StateDirectory
    assert one("NoNewPrivileges") == "yes" and one("ProtectSystem") == "strict"
    assert one("DevicePolicy") == "closed" and "char-ttyACM rw" in SERVICE["DeviceAllow"]
    assert one("UMask") == "0027"


def _checkable_copy(tmp_path: Path, text: str) -> Path:
    """The unit with ExecStart pointed at this checkout's real uavarm script."""
    script = Path(sys.executable).with_name("uavarm")
    assert script.is_file(), "the venv's uavarm script is missing"
    exec_start = one("ExecStart")
    binary = exec_start.split()[0]
    unit = tmp_path / UNIT.name
    unit.write_text(text.replace(f"ExecStart={binary}", f"ExecStart={script}"))
    return unit


@needs_analyze
def test_systemd_analyze_verify_passes(tmp_path: Path) -> None:
    assert ANALYZE is not None
    unit = _checkable_copy(tmp_path, UNIT.read_text())
    r = subprocess.run([ANALYZE, "verify", str(unit)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout + r.stderr == "", r.stdout + r.stderr
    # The check is real: a typo in a key or a value is reported.
    (tmp_path / "typo").mkdir()
    typo = UNIT.read_text().replace("Restart=on-failure", "Restart=sometimes")
    bad = _checkable_copy(tmp_path / "typo", typo)
    r = subprocess.run([ANALYZE, "verify", str(bad)], capture_output=True, text=True, timeout=60)
    assert "restart specifier" in r.stdout + r.stderr


@needs_analyze
def test_security_exposure_is_at_most_3(tmp_path: Path) -> None:
    assert ANALYZE is not None
    r = subprocess.run(
        [ANALYZE, "security", "--offline=true", str(UNIT)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    m = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", r.stdout + r.stderr)
    assert m, r.stdout + r.stderr
    print(f"systemd-analyze security: {m.group(1)}")
    assert float(m.group(1)) <= 3.0


# ------------------------------------------------------------------------------ exit statuses
PLUGIN = textwrap.dedent(
    """
    import time

    class Boom(BaseException):
        '''Not an Exception: nothing in the daemon catches it, as with a real bug.'''

    def make_step(options, *rest):
        after = int(options.get("after_calls", 50))
        calls = [0]

        def step(snapshot):
            calls[0] += 1
            if calls[0] == after:
                if options.get("behaviour") == "stall":
                    time.sleep(float(options.get("stall_s", 3.0)))
                else:
                    raise Boom("a bug in the correction step")
            raise RuntimeError("this test step corrects nothing")  # the shell zeroes it

        return step
    """
)


def _daemon_env(tmp_path: Path, **extra: str) -> dict[str, str]:
    (tmp_path / "plugin").mkdir(exist_ok=True)
    (tmp_path / "plugin" / "uavarm_test_plugin.py").write_text(PLUGIN)
    run = tmp_path / "run"
    run.mkdir(mode=0o700, exist_ok=True)
    path = os.environ.get("PYTHONPATH", "")
    return dict(
        os.environ,
        PYTHONPATH=str(tmp_path / "plugin") + (os.pathsep + path if path else ""),
        RUNTIME_DIRECTORY=str(run),
        **extra,
    )


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _daemon(
    tmp_path: Path, port: Path, *extra: str, config: str = "", env: dict[str, str] | None = None
) -> subprocess.Popen[str]:
    args = []
    if config:
        (tmp_path / "daemon.toml").write_text(config)
        args = ["--config", str(tmp_path / "daemon.toml")]
    return subprocess.Popen(
        [sys.executable, "-m", "uavarm", "daemon", *args, "--port", str(port),
         "--flight-stack", f"udp://127.0.0.1:{_free_udp_port()}",
         "--log-dir", str(tmp_path / "logs"), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env if env is not None else _daemon_env(tmp_path),
    )  # fmt: skip


CRASH = '[correction]\nfactory = "uavarm_test_plugin:make_step"\nafter_calls = 50\n'


def test_a_crash_is_restarted(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw:
        proc = _daemon(tmp_path, fw.port_path, config=CRASH)
        _, err = proc.communicate(timeout=60)
    assert "Boom: a bug in the correction step" in err  # it really ran and crashed
    assert proc.returncode != 0 and restarts(proc.returncode), proc.returncode


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSEGV, signal.SIGABRT])
def test_a_signal_death_is_restarted(tmp_path: Path, sig: signal.Signals) -> None:
    # SIGABRT is what systemd sends when the watchdog runs out.
    with FakeFirmware(tmp_path) as fw:
        proc = _daemon(tmp_path, fw.port_path)
        try:
            deadline = time.monotonic() + 30
            while fw.heartbeats_seen < 3 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert fw.heartbeats_seen >= 3
            os.kill(proc.pid, sig)
            proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == -sig and restarts(proc.returncode)


def test_a_clean_stop_is_not_restarted(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw:
        proc = _daemon(tmp_path, fw.port_path)
        try:
            deadline = time.monotonic() + 30
            while fw.heartbeats_seen < 3 and time.monotonic() < deadline:
                time.sleep(0.02)
            os.kill(proc.pid, signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, err
    assert not restarts(proc.returncode)


@pytest.mark.parametrize(
    "case",
    ["flight_stack", "model", "config_key", "control_socket_in_use"],
)
def test_configuration_errors_are_not_restarted(tmp_path: Path, case: str) -> None:
    port = tmp_path / "ttyNONE"
    holder = None
    if case == "flight_stack":
        proc = _daemon(tmp_path, port, "--flight-stack", "tcp://x:1")
    elif case == "model":
        proc = _daemon(tmp_path, port, "--model", str(tmp_path / "none.json"))
    elif case == "config_key":
        proc = _daemon(tmp_path, port, config="[daemon]\nrate_hz = 100\nspeed = 3\n")
    else:
        holder = _daemon(tmp_path, port)
        deadline = time.monotonic() + 30
        while not (tmp_path / "run" / "control.sock").exists():
            assert holder.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        proc = _daemon(tmp_path, port)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if holder is not None:
            holder.terminate()
            holder.communicate(timeout=30)
    assert proc.returncode != 0 and not restarts(proc.returncode), (proc.returncode, err)
    assert err.strip().startswith("uavarm daemon:") and "Traceback" not in err


def test_a_schema_mismatch_is_not_restarted(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path, schema_hash=0x12345678) as fw:
        proc = _daemon(tmp_path, fw.port_path)
        _, err = proc.communicate(timeout=60)
    assert "0x12345678" in err
    assert proc.returncode != 0 and not restarts(proc.returncode), proc.returncode


# ------------------------------------------------------------------------------ sd_notify
def test_notify_socket_and_watchdog_settings() -> None:
    assert notify_address("@uavarm/notify") == "\0uavarm/notify"
    assert notify_address("/run/systemd/notify") == "/run/systemd/notify"
    assert notify_address("relative") is None and notify_address(None) is None
    assert watchdog_interval_us({"WATCHDOG_USEC": "2000000"}, pid=5) == 2_000_000
    assert watchdog_interval_us({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "5"}, 5) == 2_000_000
    assert watchdog_interval_us({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "6"}, 5) is None
    assert watchdog_interval_us({"WATCHDOG_USEC": "x"}, 5) is None
    assert watchdog_interval_us({}, 5) is None
    quiet = SystemdNotifier.from_env({})
    quiet.cycle(0)
    assert not quiet.enabled and quiet.sent == 0  # no NOTIFY_SOCKET: nothing happens


def _receive(sock: socket.socket, until: str, timeout_s: float) -> list[tuple[float, str]]:
    """Collect notifications until one contains ``until``."""
    got: list[tuple[float, str]] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            data = sock.recv(4096).decode()
        except TimeoutError:
            break
        got.append((time.monotonic(), data))
        if until in data:
            return got
    raise AssertionError(f"no {until} within {timeout_s} s; got {got}")


@pytest.mark.parametrize("abstract", [False, True])
def test_ready_watchdog_and_stopping_reach_the_notify_socket(
    tmp_path: Path, abstract: bool
) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    if abstract:
        name = f"@uavarm-test-{os.getpid()}-{time.monotonic_ns()}"
        sock.bind("\0" + name[1:])
    else:
        name = str(tmp_path / "notify.sock")
        sock.bind(name)
    env = _daemon_env(tmp_path, NOTIFY_SOCKET=name, WATCHDOG_USEC="400000")
    with sock, FakeFirmware(tmp_path) as fw:
        proc = _daemon(tmp_path, fw.port_path, env=env)
        try:
            ready = _receive(sock, "READY=1", 60)
            pings = _receive(sock, "WATCHDOG=1", 5)
            for _ in range(4):
                pings += _receive(sock, "WATCHDOG=1", 5)
            os.kill(proc.pid, signal.SIGTERM)
            stopping = _receive(sock, "STOPPING=1", 20)
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, err
    assert any("READY=1" in text for _, text in ready)
    times = [t for t, text in pings if text == "WATCHDOG=1"]
    assert len(times) >= 5
    # Pings every quarter of WATCHDOG_USEC: at least twice per interval, allowing for load.
    assert max(b - a for a, b in itertools.pairwise(times)) < 0.4
    assert any("STOPPING=1" in text for _, text in stopping)


def test_a_stalled_loop_stops_pinging(tmp_path: Path) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(tmp_path / "notify.sock"))
    env = _daemon_env(tmp_path, NOTIFY_SOCKET=str(tmp_path / "notify.sock"), WATCHDOG_USEC="400000")
    stall = (
        '[correction]\nfactory = "uavarm_test_plugin:make_step"\nbehaviour = "stall"\n'
        "after_calls = 100\nstall_s = 2.0\n"
    )
    with sock, FakeFirmware(tmp_path) as fw:
        proc = _daemon(tmp_path, fw.port_path, config=stall, env=env)
        try:
            got = _receive(sock, "READY=1", 60)
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                got += _receive(sock, "WATCHDOG=1", 5)
                times = [t for t, text in got if text == "WATCHDOG=1"]
                if any(b - a > 1.5 for a, b in itertools.pairwise(times)):
                    got += _receive(sock, "WATCHDOG=1", 5)  # and it pings again afterwards
                    break
            os.kill(proc.pid, signal.SIGTERM)
            proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    times = [t for t, text in got if text == "WATCHDOG=1"]
    gaps = [b - a for a, b in itertools.pairwise(times)]
    # While the step hangs for 2 s nothing pings: systemd (WatchdogSec=2s) would kill it.
    assert max(gaps) > 1.5 and times[-1] - times[0] > max(gaps)


# ------------------------------------------------------------------------------ under systemd
def test_systemd_restarts_a_crashed_daemon(tmp_path: Path) -> None:
    if not Path("/run/systemd/system").is_dir():
        pytest.skip("systemd is not PID 1 here: no service manager to restart the daemon")
    if os.geteuid() != 0:
        pytest.skip("needs root to start a system service")
    with FakeFirmware(tmp_path) as fw:
        (tmp_path / "daemon.toml").write_text(CRASH)
        env = _daemon_env(tmp_path)
        unit = f"uavarm-restart-test-{os.getpid()}"
        props = [f"{k}={v}" for k in ("Type", "Restart", "RestartSec", "WatchdogSec",
                                      "RestartPreventExitStatus") for v in SERVICE[k]]  # fmt: skip
        cmd = [
            "systemd-run", f"--unit={unit}", "--collect",
            *[f"--property={p}" for p in props],
            f"--setenv=PYTHONPATH={env['PYTHONPATH']}",
            sys.executable, "-m", "uavarm", "daemon", "--config", str(tmp_path / "daemon.toml"),
            "--port", str(fw.port_path), "--log-dir", str(tmp_path / "logs"),
            "--flight-stack", f"udp://127.0.0.1:{_free_udp_port()}",
        ]  # fmt: skip
        subprocess.run(cmd, check=True, timeout=60)
        try:
            deadline = time.monotonic() + 60
            restarted = 0
            while time.monotonic() < deadline and restarted < 1:
                out = subprocess.run(
                    ["systemctl", "show", "-p", "NRestarts", "--value", unit],
                    capture_output=True, text=True, timeout=30,
                )  # fmt: skip
                restarted = int(out.stdout.strip() or 0)
                time.sleep(0.5)
        finally:
            subprocess.run(["systemctl", "stop", unit], timeout=60)
    assert restarted >= 1
