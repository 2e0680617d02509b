"""Issue 20, host side: safety under faults and hostile input (the fault campaign's host rows).

Every test here is one row of docs/faults.md's "Host" table: the fault injected, what detects
it, and the outcome asserted. ``make test`` runs them in their short form; ``make faults`` sets
``UAVARM_FAULTS_LONG=1`` for the long form (more loopback runs, longer flights).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uavarm.host.correct import CorrectionConfig, make_corrector
from uavarm.host.correct.shaping import RateLimiter, clamp, clamp_tilt
from uavarm.host.cycle import (
    AttitudeSetpoint,
    Correction,
    CorrectionFlags,
    CorrectionStatus,
    CorrectionStep,
    Snapshot,
    UavStateEstimate,
)
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.loop import CycleResult, DaemonLoop
from uavarm.host.flightstack import (
    CorrectionOutput,
    FlightStackSpecError,
    SimFlightStack,
    UdpFlightStack,
    apply_correction,
    open_flight_stack,
    wire,
)
from uavarm.host.ident import ModelFileError, load_model, save_model
from uavarm.host.ident.synthetic import truth_model
from uavarm.host.link.session import Link, LinkDownError, PollResult, Received
from uavarm.host.link.transport import TransportError
from uavarm.protocol import messages
from uavarm.protocol.messages import Wrench

pytestmark = pytest.mark.faults

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "configs" / "thesis_x_swing.toml"
LONG = os.environ.get("UAVARM_FAULTS_LONG") == "1"
NAN = math.nan
INF = math.inf


# ------------------------------------------------------------------ finding 1: shaping and NaN


@pytest.mark.parametrize("bad", [NAN, INF, -INF])
def test_shaping_turns_a_non_finite_input_into_zero_never_into_a_limit(bad: float) -> None:
    limit = math.radians(5.0)
    assert clamp_tilt(bad, 0.01, limit) == (0.0, 0.0)
    assert clamp_tilt(0.01, bad, limit) == (0.0, 0.0)
    assert clamp(NAN, limit) == 0.0
    assert abs(clamp(bad, limit)) <= limit
    lim = RateLimiter(math.radians(90.0))
    lim.value = 0.02
    outputs = [lim.step(bad, 0.01) for _ in range(100)]
    assert all(math.isfinite(v) for v in outputs)
    assert outputs[-1] == 0.0  # a NaN target ramps down to zero, never up to +span each cycle
    assert lim.step(0.01, NAN) == 0.0  # a NaN time step moves nothing


# ------------------------------------------------------------------ finding 2: model files


def _model_file(tmp_path: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    path = save_model(truth_model(), tmp_path / "model.json")
    content = json.loads(path.read_text())
    edit(content)
    path.write_text(json.dumps(content))
    return path


def _set_param(axis: str, name: str, value: float):  # type: ignore[no-untyped-def]
    def edit(c: dict) -> None:  # type: ignore[type-arg]
        a = c["axes"][axis]
        a["parameters"][a["parameter_names"].index(name)] = value

    return edit


def _set_shared(index: int, value: float):  # type: ignore[no-untyped-def]
    def edit(c: dict) -> None:  # type: ignore[type-arg]
        c["thesis"]["shared_xy"]["parameters"][index] = value

    return edit


def _set(path: tuple[str, ...], value: float):  # type: ignore[no-untyped-def]
    def edit(c: dict) -> None:  # type: ignore[type-arg]
        d = c
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value

    return edit


BAD_MODELS = [
    # (what, edit, the field the refusal names)
    ("a pole outside the unit circle (a1 = 1.5)", _set_param("y", "a1", 1.5), "axes.y"),
    ("the thesis form unstable (p1 = 1.5)", _set_shared(0, 1.5), "thesis.shared_xy"),
    ("a pole at 1.78 (a1 = 2.1)", _set_param("x", "a1", 2.1), "axes.x"),
    ("velocity feedback of the wrong sign", _set_param("y", "c_vel_err", 5.0), "axes.y"),
    ("a 1e155 force gain", _set_param("x", "b_force_b_x_lag3", 1e155), "b_force_b_x_lag3"),
    ("a 1e155 thesis gain", _set_shared(2, 1e155), "thesis.shared_xy.parameters: p3"),
    ("q = 1e6", _set(("q", "q_rad_per_mps2"), 1e6), "q.q_rad_per_mps2"),
    ("q = 0.001", _set(("q", "q_rad_per_mps2"), 0.001), "q.q_rad_per_mps2"),
    ("ts_s = 1e-9 (ran out of memory)", _set(("ts_s",), 1e-9), "ts_s"),
    ("ts_s = 10 s", _set(("ts_s",), 10.0), "ts_s"),
]


@pytest.mark.parametrize(("what", "edit", "field"), BAD_MODELS, ids=[b[0] for b in BAD_MODELS])
def test_an_unstable_or_absurd_model_file_is_refused_at_load_naming_the_field(
    tmp_path: Path, what: str, edit, field: str  # type: ignore[no-untyped-def]
) -> None:
    path = _model_file(tmp_path, edit)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    message = str(info.value)
    assert field in message and "\n" not in message


def test_the_identified_truth_model_still_loads(tmp_path: Path) -> None:
    assert load_model(save_model(truth_model(), tmp_path / "m.json")) == truth_model()


@pytest.mark.parametrize("command", ["daemon", "sim"])
def test_the_daemon_and_the_simulator_refuse_an_unstable_model_in_one_line_exit_2(
    tmp_path: Path, command: str
) -> None:
    path = _model_file(tmp_path, _set_param("y", "a1", 1.5))
    if command == "daemon":
        args = ["daemon", "--model", str(path), "--port", str(tmp_path / "no-port"),
                "--log-dir", str(tmp_path / "logs"), "--flight-stack", "udp://127.0.0.1:0"]
    else:
        args = ["sim", "--config", str(SWING), "--compensation", "thesis", "--model", str(path),
                "--duration", "1"]
    proc = subprocess.run([sys.executable, "-m", "uavarm", *args], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"uavarm {command}: ") and "axes.y" in lines[0]
    assert "unstable" in lines[0]


# ------------------------------------------------------------------ finding 1: the daemon shell
#
# The real DaemonLoop over a stand-in link (no port: the test hands it the frames) and the
# in-process flight stack, on a simulated clock: every published correction is counted.

CLAMP_RAD = math.radians(5.0)
TICK_US = 10_000


class StandInLink:
    """Up, with no port: delivers the frames the test queues (the shell cannot tell)."""

    def __init__(self) -> None:
        self.is_up = True
        self.queue: list[Received] = []
        self.firmware = None

        def no_port():  # type: ignore[no-untyped-def]
            raise TransportError("no port")

        self._stats = Link(no_port)

    def poll(self, now_us: int) -> PollResult:
        out = PollResult(tuple(self.queue), (), ())
        self.queue.clear()
        return out

    def stats(self, now_us: int | None = None):  # type: ignore[no-untyped-def]
        return self._stats.stats(now_us)

    def send_command(self, message, now_us: int) -> int:  # type: ignore[no-untyped-def]
        raise LinkDownError("stand-in")

    def wait_readable(self, timeout_s: float) -> bool:
        return False

    def close(self) -> None:
        pass


def wrench_frame(t_us: int, fx: float, mz: float = 0.0, **bad: float) -> Wrench:
    """A WRENCH at firmware time ``t_us`` (force fx, torque mz).

    ``bad`` puts a value into the first element of one field, named as the flat layout names
    it (``measured_force_b_n``); the nested layout (``measured.force_b_n``) gets it the same.
    """
    state = {
        "force_b_n": (fx, 0.0, -6.7), "torque_b_nm": (0.0, 0.0, mz),
        "arm_com_b_m": (0.1, 0.0, -0.15), "combined_com_b_m": (0.0, 0.0, -0.02),
        "arm_inertia_kgm2": (1e-3,) * 6,
        "combined_inertia_kgm2": (0.04, 0.04, 0.06, 0.0, 0.0, 0.0),
    }  # fmt: skip
    sides = {"planned": dict(state), "measured": dict(state)}
    for name, value in bad.items():
        side, field = name.split("_", 1)
        old = sides[side][field]
        sides[side][field] = (value, *old[1:])
    names = {f.name for f in dataclasses.fields(Wrench)}
    if "measured" in names:  # the nested layout: one group of fields per side
        group = next(f for f in dataclasses.fields(Wrench) if f.name == "measured").type
        cls = getattr(messages, str(group))
        return Wrench(t_us=t_us, planned=cls(**sides["planned"]),  # type: ignore[call-arg]
                      measured=cls(**sides["measured"]), model=0)  # fmt: skip
    flat = {f"{side}_{k}": v for side, fields in sides.items() for k, v in fields.items()}
    return Wrench(t_us=t_us, model=0, **flat)  # type: ignore[arg-type]


def field_name(flat: str) -> str:
    """The name the store gives a field: ``measured_force_b_n`` or ``measured.force_b_n``."""
    if "measured" in {f.name for f in dataclasses.fields(Wrench)}:
        return flat.replace("_", ".", 1)
    return flat


class Flight:
    """The shell, a step and a scripted firmware and flight stack, cycle by cycle."""

    def __init__(self, step: CorrectionStep, config: DaemonConfig | None = None,
                 mass_band_kg: tuple[float, float] | None = None) -> None:
        self.link = StandInLink()
        self.stack = SimFlightStack()
        self.events: list[str] = []
        cfg = config or DaemonConfig(port="stand-in", flight_stack="sim")
        more = {} if mass_band_kg is None else {"mass_band_kg": mass_band_kg}
        self.loop = DaemonLoop(self.link, self.stack, step, None, cfg,  # type: ignore[arg-type]
                               on_event=lambda ev: self.events.append(f"{ev.kind}:{ev.text}"),
                               **more)
        self.cycles: list[CycleResult] = []
        self.t_us = 0

    def fly(self, n: int, fx=lambda k: 1.5 * math.sin(k / 30.0), wrench_bad=None,
            state_bad=None, setpoint_bad=None) -> list[CycleResult]:  # type: ignore[no-untyped-def]
        out = []
        for k in range(n):
            self.t_us += TICK_US
            t = self.t_us
            bad = wrench_bad(k) if wrench_bad else {}
            frame = wrench_frame(t, fx(k), 0.02 * math.sin(k / 20.0), **bad)
            self.link.queue.append(Received(t, k & 0xFFFF, frame, t, float(t)))
            state = UavStateEstimate(t, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                                     (0.0, 0.0, 2.0), 0.0, (0.0, 0.0, 0.0), k)
            if state_bad and state_bad(k):
                state = replace(state, vel_w_mps=(NAN, 0.0, 0.0))
            sp = AttitudeSetpoint(t, 0.0, 0.0, 0.0, 3.2 * 9.81, k)
            if setpoint_bad and setpoint_bad(k):
                sp = replace(sp, thrust_n=INF)
            self.stack.submit_state(state, t)
            self.stack.submit_setpoint(sp, t)
            self.loop.poll_link(t)
            out.append(self.loop.cycle(t))
        self.cycles += out
        return out


def tilt_rad(c: CycleResult) -> float:
    return math.hypot(c.output.roll_rad, c.output.pitch_rad)


def above_clamp(cycles: list[CycleResult]) -> int:
    """Published corrections beyond the documented limits (tilt 5 deg, yaw 10 deg, 0.5 m)."""
    eps = 1e-12
    return sum(
        1 for c in cycles
        if tilt_rad(c) > CLAMP_RAD + eps or abs(c.output.yaw_rad) > math.radians(10.0) + eps
        or max(abs(v) for v in c.output.offset_w_m) > 0.5 + eps
        or not all(math.isfinite(v) for v in (c.output.roll_rad, c.output.pitch_rad,
                                              c.output.yaw_rad, *c.output.offset_w_m))
    )  # fmt: skip


def zero(c: CycleResult) -> bool:
    o = c.output
    return (o.roll_rad, o.pitch_rad, o.yaw_rad, o.offset_w_m) == (0.0, 0.0, 0.0, (0.0, 0.0, 0.0))


FEEDFORWARD = CorrectionConfig(uav_mass_kg=2.5, residual_switch=False)


@pytest.mark.parametrize(
    ("field", "value"),
    [("measured_force_b_n", NAN), ("measured_torque_b_nm", INF),
     ("measured_combined_inertia_kgm2", NAN), ("planned_force_b_n", -INF)],
)  # fmt: skip
def test_a_nan_in_the_measured_wrench_switches_off_with_zero_and_an_event(
    field: str, value: float
) -> None:
    f = Flight(make_corrector("feedforward", FEEDFORWARD, truth_model()))
    f.fly(100)
    assert not zero(f.cycles[-1])  # correcting before the fault
    hit = f.fly(50, wrench_bad=lambda k: {field: value})
    after = f.fly(200)
    assert above_clamp(f.cycles) == 0
    for c in hit:
        assert zero(c) and c.output.flags & CorrectionFlags.SWITCHED_OFF
        assert c.correction.status is CorrectionStatus.OFF
        assert f"WRENCH.{field_name(field)}" in c.correction.reason
    named = f"WRENCH.{field_name(field)}"
    assert sum(e.startswith("switch_off:") and named in e for e in f.events) == 1
    assert any(e.startswith("fault:non-finite input") for e in f.events)
    # Latched: it stays off for recover_s (1 s) of clean telemetry, then resumes.
    assert all(zero(c) for c in after[:99])
    assert not zero(after[-1]) and after[-1].output.flags & CorrectionFlags.ACTIVE
    assert any(e.startswith("switch_on:") for e in f.events)
    assert f.loop.stats().nonfinite_inputs == 50


@pytest.mark.parametrize("which", ["state", "setpoint"])
def test_a_nan_from_the_flight_stack_switches_off_with_zero(which: str) -> None:
    f = Flight(make_corrector("feedforward", FEEDFORWARD, truth_model()))
    f.fly(100)
    bad = {f"{which}_bad": lambda k: True}
    hit = f.fly(30, **bad)
    assert above_clamp(f.cycles) == 0
    assert all(zero(c) and c.output.flags & CorrectionFlags.SWITCHED_OFF for c in hit)
    assert which in hit[-1].correction.reason
    assert math.isfinite(hit[-1].output.mass_kg)  # the mass parameter is not a transient


class Scripted:
    """A plug-in step that answers what the test says."""

    def __init__(self, c: Correction) -> None:
        self.c = c

    def __call__(self, snapshot: Snapshot) -> Correction:
        return self.c


@pytest.mark.parametrize(
    ("roll", "pitch", "yaw"),
    [(1e155, 0.0, 0.0), (INF, 0.0, 0.0), (0.0, NAN, 0.0), (0.0, 0.0, -1e10)],
)
def test_a_step_answering_huge_or_non_finite_numbers_is_switched_off(
    roll: float, pitch: float, yaw: float
) -> None:
    step = Scripted(Correction(roll, pitch, yaw, status=CorrectionStatus.ACTIVE, method="x"))
    f = Flight(step)
    cycles = f.fly(50)
    assert above_clamp(cycles) == 0
    assert all(zero(c) and c.output.flags & CorrectionFlags.SWITCHED_OFF for c in cycles)
    assert cycles[-1].correction.status_text == "off:step_error"
    assert sum(e.startswith("fault:step returned") for e in f.events) == 1


def test_the_final_clamp_is_the_tilt_magnitude_yaw_and_offset_on_every_output() -> None:
    four_deg = math.radians(4.0)
    step = Scripted(Correction(four_deg, -four_deg, 0.5, (0.0, -0.9, 0.2),
                               status=CorrectionStatus.ACTIVE))  # fmt: skip
    c = Flight(step).fly(3)[-1]
    assert tilt_rad(c) == pytest.approx(CLAMP_RAD)  # 5.66 deg asked: 5 deg, direction kept
    assert c.output.roll_rad == pytest.approx(-c.output.pitch_rad)
    assert c.output.yaw_rad == pytest.approx(math.radians(10.0))
    assert c.output.offset_w_m == pytest.approx((0.0, -0.5, 0.2))
    assert c.output.flags & CorrectionFlags.ACTIVE


@pytest.mark.parametrize("mass", [1000.0, 0.3, -2.0, INF])
def test_a_mass_parameter_outside_the_configured_band_is_not_published(mass: float) -> None:
    step = Scripted(Correction(0.01, mass_kg=mass, status=CorrectionStatus.ACTIVE))
    cfg = DaemonConfig(port="stand-in", flight_stack="sim", correction={"uav_mass_kg": 2.5})
    f = Flight(step, cfg)
    cycles = f.fly(20)
    assert all(math.isnan(c.output.mass_kg) for c in cycles)
    if math.isfinite(mass):  # (an infinite one is a failing step, switched off)
        assert sum(e.startswith("fault:mass parameter") for e in f.events) == 1
    step.c = Correction(0.01, mass_kg=3.0, status=CorrectionStatus.ACTIVE)
    assert f.fly(200)[-1].output.mass_kg == 3.0


def _bad_model(kind: str):  # type: ignore[no-untyped-def]
    """An in-memory model the loader would refuse (it has to get past nothing here).

    Its thesis forms are broken: the thesis method flies them with ``thesis_model = "thesis"``.
    """
    m = truth_model()
    shared = list(m.thesis.shared_xy or ())
    if kind == "huge":
        shared[2] = 1e155  # the force gain
    elif kind == "unstable":
        shared[0] = 1.5  # a pole at 1.5
    return replace(m, thesis=replace(m.thesis, shared_xy=tuple(shared)))


@pytest.mark.parametrize("kind", ["huge", "unstable"])
def test_no_correction_above_the_clamp_from_a_huge_or_unstable_model(kind: str) -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.5, residual_switch=False, thesis_model="thesis")
    f = Flight(make_corrector("thesis", cfg, _bad_model(kind)))
    cycles = f.fly(1000, fx=lambda k: 1.5 if (k // 150) % 2 else -1.5)
    assert above_clamp(cycles) == 0
    # Not left sitting at the clamp: the non-finite predictions switch the method off.
    at_clamp = sum(1 for c in cycles if tilt_rad(c) > 0.99 * CLAMP_RAD)
    assert at_clamp < 100, at_clamp


# ------------------------------------------------------------------ finding 11: heartbeat rate


def test_a_heartbeat_too_slow_for_the_firmware_timeout_is_refused_at_config_load(
    tmp_path: Path,
) -> None:
    config = tmp_path / "daemon.toml"
    config.write_text("[link]\nheartbeat_hz = 2.0\nfirmware_heartbeat_timeout_ms = 300\n")
    proc = subprocess.run(
        [sys.executable, "-m", "uavarm", "daemon", "--config", str(config), "--port",
         str(tmp_path / "no-port"), "--log-dir", str(tmp_path / "logs")],
        capture_output=True, text=True, timeout=60, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and line.startswith("uavarm daemon: [link] heartbeat_hz = 2 ")
    assert "500 ms" in line and "heartbeat_timeout_ms = 300" in line


def test_the_default_heartbeat_fits_the_firmware_default_timeout() -> None:
    cfg = DaemonConfig()
    assert 3 * 1000.0 / cfg.heartbeat_hz <= cfg.firmware_heartbeat_timeout_ms == 250.0


# ------------------------------------------------------------------ finding 8: one port, one user

HOLDER = """
import sys, time
from uavarm.host.link.transport import SerialTransport
port = SerialTransport(sys.argv[1])
print("holding", flush=True)
time.sleep(60)
"""


@pytest.fixture
def held_port(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A fake firmware's pty, held by another process (as a running daemon holds it)."""
    from fakepeer import FakeFirmware

    with FakeFirmware(tmp_path) as fw:
        holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(fw.port_path)],
                                  stdout=subprocess.PIPE, text=True)  # fmt: skip
        try:
            assert holder.stdout is not None and holder.stdout.readline().strip() == "holding"
            yield fw, holder.pid
        finally:
            holder.kill()
            holder.wait()


def test_a_second_opener_of_the_port_is_refused_naming_the_holder(  # type: ignore[no-untyped-def]
    held_port,
) -> None:
    from uavarm.host.link.transport import PortBusyError, SerialTransport

    fw, pid = held_port
    with pytest.raises(PortBusyError) as info:
        SerialTransport(str(fw.port_path))
    assert f"pid {pid} (" in str(info.value) and "in use" in str(info.value)


@pytest.mark.parametrize("command", ["monitor", "loopback"])
def test_monitor_and_loopback_on_a_held_port_stop_with_one_line(
    held_port, tmp_path: Path, command: str  # type: ignore[no-untyped-def]
) -> None:
    fw, pid = held_port
    args = (["monitor", "--port", str(fw.port_path), "--once", "--wait", "3"]
            if command == "monitor" else
            ["loopback", "--port", str(fw.port_path), "--count", "5", "-q"])  # fmt: skip
    proc = subprocess.run([sys.executable, "-m", "uavarm", *args], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert f"in use by pid {pid}" in proc.stderr and "Traceback" not in proc.stderr
    # The firmware never saw a session from the refused opener (the holder sent no HELLO).
    assert fw.hellos_seen == 0


def test_the_port_is_free_again_when_its_holder_closes_it(tmp_path: Path) -> None:
    from fakepeer import FakeFirmware

    from uavarm.host.link.transport import SerialTransport

    with FakeFirmware(tmp_path) as fw:
        first = SerialTransport(str(fw.port_path))
        first.close()
        SerialTransport(str(fw.port_path)).close()


# ------------------------------------------------------------------ finding 9: the UDP seam

KEY = bytes(range(32))


def udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def drain(sock: socket.socket) -> list[bytes]:
    out = []
    while True:
        try:
            out.append(sock.recv(4096))
        except BlockingIOError:
            return out


def correction(t_us: int) -> CorrectionOutput:
    return CorrectionOutput(t_us, 0.01, 0.0, 0.0, (0.0, 0.0, 0.0), math.nan,
                            CorrectionFlags.ACTIVE)  # fmt: skip


def run_seam(stack: UdpFlightStack, shim: socket.socket, spoofer: socket.socket | None,
             spoof_per_cycle: int, cycles: int = 100, key: bytes | None = None,
             spoof_key: bytes | None = None) -> list[bytes]:  # fmt: skip
    """The shim sends one setpoint per 10 ms cycle; the spoofer floods; the daemon answers."""
    got: list[bytes] = []
    for k in range(cycles):
        sp = AttitudeSetpoint(k * TICK_US, 0.01, 0.0, 0.0, 30.0, seq=k + 1)
        shim.sendto(wire.encode_setpoint(sp, key) if key else wire.encode_setpoint(sp),
                    stack.address)  # fmt: skip
        if spoofer is not None:
            for j in range(spoof_per_cycle):
                bad = AttitudeSetpoint(k, 0.5, 0.5, 0.0, 99.0, seq=1000 * k + j)
                data = (wire.encode_setpoint(bad, spoof_key) if spoof_key
                        else wire.encode_setpoint(bad))  # fmt: skip
                spoofer.sendto(data, stack.address)
        time.sleep(0.001)
        inp = stack.poll(k * TICK_US)
        out = correction(k * TICK_US)
        if inp.setpoint is not None:
            out = replace(out, corrected=apply_correction(inp.setpoint, out))
        stack.publish(out)
        got += drain(shim)
    return got


def test_a_flooding_sender_takes_no_correction_from_the_shim() -> None:
    stack = open_flight_stack("udp://127.0.0.1:0")
    assert isinstance(stack, UdpFlightStack)
    shim, spoofer = udp_socket(), udp_socket()
    try:
        got = run_seam(stack, shim, spoofer, spoof_per_cycle=10)  # 1 kHz of spoofed setpoints
        assert len(got) >= 95  # (the first cycle may answer before the first datagram)
        assert drain(spoofer) == []
        for data in got:
            back = wire.decode(data)
            assert isinstance(back, CorrectionOutput)
            assert back.corrected is None or back.corrected.thrust_n == 30.0  # never spoofed
        assert stack.stats.rejects.get("foreign_peer", 0) >= 900
        notices = stack.stats.take_notices()
        assert sum("dropped" in n for n in notices) == 1
    finally:
        stack.close()
        shim.close()
        spoofer.close()


def test_with_a_fixed_reply_spoofed_setpoints_never_come_back_corrected() -> None:
    shim, spoofer = udp_socket(), udp_socket()
    port = shim.getsockname()[1]
    stack = open_flight_stack(f"udp://127.0.0.1:0?reply=127.0.0.1:{port}")
    assert isinstance(stack, UdpFlightStack)
    try:
        got = run_seam(stack, shim, spoofer, spoof_per_cycle=5)
        corrected = [wire.decode(d) for d in got]
        assert all(isinstance(c, CorrectionOutput) for c in corrected)
        assert all(c.corrected is None or c.corrected.thrust_n == 30.0
                   for c in corrected if isinstance(c, CorrectionOutput))  # fmt: skip
    finally:
        stack.close()
        shim.close()
        spoofer.close()


def test_a_configured_peer_is_the_only_one_heard() -> None:
    shim, spoofer = udp_socket(), udp_socket()
    port = shim.getsockname()[1]
    stack = open_flight_stack(f"udp://127.0.0.1:0?peer=127.0.0.1:{port}")
    assert isinstance(stack, UdpFlightStack)
    try:
        # The spoofer speaks first: with peer= it is not taken for the flight stack.
        spoofer.sendto(wire.encode_setpoint(AttitudeSetpoint(0, 0.5, 0, 0, 99.0, 1)),
                       stack.address)  # fmt: skip
        time.sleep(0.01)
        assert stack.poll(0).setpoint is None
        got = run_seam(stack, shim, spoofer, spoof_per_cycle=2, cycles=20)
        assert len(got) >= 19 and stack.peer == ("127.0.0.1", port)
    finally:
        stack.close()
        shim.close()
        spoofer.close()


@pytest.mark.parametrize("host", ["0.0.0.0", "192.0.2.7", "::"])
def test_binding_a_non_loopback_address_needs_allow_remote(host: str) -> None:
    spec = f"udp://[{host}]:0" if ":" in host else f"udp://{host}:0"
    with pytest.raises(FlightStackSpecError, match=r"not a loopback address.*--allow-remote"):
        open_flight_stack(spec)


def test_allow_remote_binds_with_a_warning_the_daemon_logs() -> None:
    stack = open_flight_stack("udp://0.0.0.0:0", allow_remote=True)
    try:
        notices = stack.stats.take_notices()
        assert len(notices) == 1 and "not the loopback" in notices[0]
    finally:
        stack.close()


def test_the_daemon_refuses_a_remote_bind_without_the_flag(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "uavarm", "daemon", "--flight-stack", "udp://0.0.0.0:14650",
         "--port", str(tmp_path / "no-port"), "--log-dir", str(tmp_path / "logs")],
        capture_output=True, text=True, timeout=60, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and "0.0.0.0 is not a loopback address" in line


def test_the_daemon_binds_a_remote_address_with_allow_remote_and_says_so(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavarm", "daemon", "--flight-stack", "udp://0.0.0.0:0",
         "--allow-remote", "--port", str(tmp_path / "no-port"),
         "--log-dir", str(tmp_path / "logs")],
        stderr=subprocess.PIPE, text=True, cwd=tmp_path,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        lines = []
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            lines.append(line)
            if "[flight_stack]" in line or not line:
                break
        assert any("[flight_stack] listening on 0.0.0.0, not the loopback" in x for x in lines)
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def _key_file(tmp_path: Path) -> Path:
    path = tmp_path / "flight-stack.key"
    path.write_text(KEY.hex() + "\n")
    path.chmod(0o600)
    return path


def test_authenticated_datagrams_only_with_a_key_and_no_replays(tmp_path: Path) -> None:
    key_file = _key_file(tmp_path)
    stack = open_flight_stack(f"udp://127.0.0.1:0?key={key_file}")
    assert isinstance(stack, UdpFlightStack)
    shim, spoofer = udp_socket(), udp_socket()
    try:
        # An unauthenticated spoofer (format 1) and one with the wrong key are refused; the
        # shim's format-2 datagrams are heard and answered in format 2.
        got = run_seam(stack, shim, spoofer, spoof_per_cycle=3, cycles=50, key=KEY)
        got += run_seam(stack, shim, spoofer, spoof_per_cycle=3, cycles=1, key=KEY,
                        spoof_key=b"x" * 32)  # fmt: skip
        assert stack.stats.rejects.get("unauthenticated", 0) >= 150
        assert stack.stats.rejects.get("mac", 0) == 3
        assert len(got) >= 45
        for data in got:
            assert data[4] == wire.VERSION_AUTH
            back = wire.decode(data, KEY)
            assert isinstance(back, CorrectionOutput)
            assert back.corrected is None or back.corrected.thrust_n == 30.0
        # The second run started its datagrams over: copies of ones taken, all dropped.
        assert stack.stats.rejects["replay"] == 1
        # A recorded setpoint sent again is dropped too.
        before = stack.stats.inputs
        replayed = wire.encode_setpoint(AttitudeSetpoint(9 * TICK_US, 0.01, 0.0, 0.0, 30.0,
                                                         seq=10), KEY)  # fmt: skip
        shim.sendto(replayed, stack.address)
        time.sleep(0.01)
        stack.poll(10**9)
        assert stack.stats.inputs == before and stack.stats.rejects["replay"] == 2
    finally:
        stack.close()
        shim.close()
        spoofer.close()


def test_a_key_file_others_can_read_is_refused(tmp_path: Path) -> None:
    key_file = _key_file(tmp_path)
    key_file.chmod(0o644)
    with pytest.raises(FlightStackSpecError, match="readable or writable by others"):
        open_flight_stack(f"udp://127.0.0.1:0?key={key_file}")


def test_the_documented_shim_with_a_key_talks_to_the_daemon(tmp_path: Path) -> None:
    text = (ROOT / "docs" / "flight-stack.md").read_text()
    blocks = text.split("```python\n")[1:]
    code = next(b.split("```")[0] for b in blocks if "hmac" in b)
    key_file = _key_file(tmp_path)
    stack = open_flight_stack(f"udp://127.0.0.1:0?key={key_file}")
    assert isinstance(stack, UdpFlightStack)
    code = code.replace('"/etc/uavarm/flight-stack.key"', repr(str(key_file)))
    code = code.replace('("127.0.0.1", 14650)', repr(stack.address))
    shim: dict[str, object] = {}
    try:
        exec(compile(code, "flight-stack.md", "exec"), shim)
        shim["send_setpoint"](0.01, 0.02, 0.3, 29.0)  # type: ignore[operator]
        deadline = time.monotonic() + 2.0
        while stack.poll(1).setpoint is None and time.monotonic() < deadline:
            time.sleep(0.005)
        sp = stack.poll(2).setpoint
        assert sp is not None and sp.thrust_n == 29.0 and stack.stats.rejects == {}
        stack.publish(replace(correction(3), corrected=apply_correction(sp, correction(3))))
        shim["sock"].settimeout(2.0)  # type: ignore[attr-defined]
        flags, additions, _offset, mass = shim["read_correction"]()  # type: ignore[operator,misc]
        assert flags & CorrectionFlags.ACTIVE and additions[0] == 0.01 and math.isnan(mass)
    finally:
        stack.close()
        shim_sock = shim.get("sock")
        if isinstance(shim_sock, socket.socket):
            shim_sock.close()


# ------------------------------------------------------------------ finding 11: the image check


def test_an_image_whose_first_eight_bytes_look_right_is_not_enough() -> None:
    import random
    import struct

    from uavarm.host.flash.image import APP_BASE, ImageError, check_image

    rng = random.Random(5)
    # Initial SP in SRAM, reset vector a Thumb address inside: then 8 KB of anything.
    data = struct.pack("<II", 0x2000_5000, APP_BASE + 0x401) + rng.randbytes(8192)
    with pytest.raises(ImageError, match="vector"):
        check_image(data, "random.bin")
    # A vector table that fits, but the reset handler inside the table itself.
    table = struct.pack("<II", 0x2000_5000, APP_BASE + 0x11) + bytes(8192)
    with pytest.raises(ImageError):
        check_image(table, "table.bin")


def test_the_built_board_image_passes_the_check() -> None:
    from uavarm.host.flash.image import load_image

    image = ROOT / ".pio" / "build" / "opencm904" / "firmware.bin"
    if not image.is_file():
        pytest.skip("the board firmware is not built (make firmware)")
    assert load_image(image).size_b > 10_000


# ------------------------------------------------------------------ finding 11: logs and LOG text


def test_flight_logs_are_not_world_readable(tmp_path: Path) -> None:
    import stat as st

    from uavarm.host.log.writer import FlightLogWriter

    old = os.umask(0o022)  # the usual interactive umask: the writer must not rely on it
    try:
        directory = tmp_path / "logs" / "flight-1"
        with FlightLogWriter(directory, meta={"x": 1}) as log:
            log.event(1, "start", "hello")
    finally:
        os.umask(old)
    for p in (directory, directory.parent):
        assert st.S_IMODE(p.stat().st_mode) == 0o750, p
    files = list(directory.iterdir())
    assert len(files) >= 8 and {f.name for f in files} >= {"meta.json", "events.csv"}
    for f in files:
        assert st.S_IMODE(f.stat().st_mode) == 0o640, f


def test_firmware_log_text_cannot_drive_the_terminal(tmp_path: Path) -> None:
    from uavarm.host.daemon.app import print_event
    from uavarm.host.link.session import LinkState
    from uavarm.protocol.framing import Frame
    from uavarm.protocol.messages import Log, LogLevel

    evil = b"ok\x1b]0;owned\x07\x1b[2J\x1b[31mred\rfake line\n\x9b6n"
    link = StandInLink()._stats  # a Link with no port
    link._state = LinkState.UP  # (white box: a session is open)
    msg = Log(t_us=1, level=LogLevel.WARN, suppressed=0, text_len=len(evil), text=evil)
    link._handle(Frame(1, msg, 0), 5, [])
    (event,) = link._drain([]).events
    assert event.kind == "fw_log"
    assert not any(ord(c) < 0x20 or 0x7F <= ord(c) <= 0x9F for c in event.text)
    assert "\\x1b]0;owned" in event.text and "fake line" in event.text
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        print_event(event)
    assert "\x1b" not in err.getvalue() and err.getvalue().count("\n") == 1


# ------------------------------------------------------------------ finding 10: the loopback tool


def test_a_lost_servo_parameter_write_leaves_its_value_known_no_key_error() -> None:
    from uavarm.host.loopback.mix import SERVO_PARAMS, CommandMix, FirmwareModel, f32
    from uavarm.protocol.messages import PARAMS

    model = FirmwareModel({p.id: f32(p.default) for p in PARAMS}, torque_on=True)
    mix = CommandMix(model, np.random.default_rng(3))
    # Drawn while the torque is on (a write that must be refused), committed after a torque
    # change (now it must be accepted), then lost on the wire at 20 % damage:
    for _ in range(4 * len(SERVO_PARAMS)):
        spec = mix._make_set_param_servo_torque_on()
        model.torque_on = False
        mix.observe_lost(mix.commit(spec))
        model.torque_on = True
    # Each was written with its own value: known, whether the write ran or not.
    assert all(pid in model.params for pid in SERVO_PARAMS)
    for _ in range(500):  # before the fix: KeyError in mix.py once one was forgotten
        mix._make_set_param_servo_torque_on()


# ------------------------------------------------------------------ finding 1 in a whole flight
#
# The real daemon code path in a lockstep flight of the whole stack (native firmware, daemon,
# simulator): the thesis method with a huge or an unstable model (built in memory: the loader
# refuses them), and a step that answers NaN and 1e155 in bursts. Counted: the corrections the
# daemon published, from its flight log.

FLIGHT_S = 8.0 if LONG else 3.0


class Bursts:
    """The real corrector, with NaN and 1e155 answers in bursts (a step gone wrong)."""

    def __init__(self, inner: CorrectionStep) -> None:
        self.inner = inner
        self.n = 0

    def __call__(self, snapshot: Snapshot) -> Correction:
        self.n += 1
        c = self.inner(snapshot)
        phase = self.n % 100
        if 20 <= phase < 30:
            return replace(c, roll_rad=NAN, status=CorrectionStatus.ACTIVE)
        if 60 <= phase < 70:
            return replace(c, pitch_rad=1e155, status=CorrectionStatus.ACTIVE)
        return c


def _fly(tmp_path: Path, kind: str):  # type: ignore[no-untyped-def]
    from uavarm.host.correct.config import correction_config_from_table
    from uavarm.host.log import read_log
    from uavarm.sim.scenario.config import load_scenario
    from uavarm.sim.wholestack.compensation import correction_options
    from uavarm.sim.wholestack.flight import fly

    scenario = load_scenario(SWING)

    def factory(world, scn):  # type: ignore[no-untyped-def]
        cfg = correction_config_from_table({**correction_options(scn), "thesis_model": "thesis"})
        model = truth_model() if kind in ("bursts", "none") else _bad_model(kind)
        step = make_corrector("none" if kind == "none" else "thesis", cfg, model, scn.arm)
        return Bursts(step) if kind == "bursts" else step

    log_dir = tmp_path / kind
    result = fly(scenario, duration_s=FLIGHT_S, seed=2, step_factory=factory, log_dir=log_dir)
    return result, read_log(log_dir)


@pytest.mark.parametrize("kind", ["huge", "unstable", "bursts"])
def test_no_published_correction_above_the_clamp_in_a_whole_stack_flight(
    tmp_path: Path, kind: str
) -> None:
    pytest.importorskip("pymunk")
    from uavarm.sim.wholestack.firmware_process import native_program

    try:
        native_program()
    except FileNotFoundError:
        pytest.skip("native firmware not built (make native)")
    result, log = _fly(tmp_path, kind)
    c = log["correction"]
    tilt = np.hypot(c["roll_rad"], c["pitch_rad"])
    assert len(tilt) > 90 * FLIGHT_S  # a correction every cycle (100 Hz), all published
    above = int((tilt > CLAMP_RAD + 1e-9).sum())
    above += int((np.abs(c["yaw_rad"]) > math.radians(10.0) + 1e-9).sum())
    assert above == 0
    assert all(math.isfinite(v) for v in tilt)
    statuses = set(c["status"])
    if kind == "bursts":
        assert "off:step_error" in statuses  # latched off through every burst
    else:
        assert any(s.startswith("off:model output") for s in statuses), statuses
    print(f"\n{kind}: {len(tilt)} corrections, {above} above 5 deg, peak tilt "
          f"{math.degrees(float(tilt.max())):.2f} deg, peak x {result.summary.x_m.peak:.3f} m")


def _sil_built() -> None:
    from uavarm.sim.wholestack.firmware_process import native_program

    try:
        native_program()
    except FileNotFoundError:
        pytest.skip("native firmware not built (make native)")


def _loopback_cli(rate: float, count: int, seed: int) -> tuple[int, dict, str]:  # type: ignore[type-arg]
    proc = subprocess.run(
        [sys.executable, "-m", "uavarm", "loopback", "--sil", "--count", str(count),
         "--garbage", str(rate), "--seed", str(seed), "--json", "--connect-timeout", "3"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout, proc.stderr  # a report, always (it never aborts without one)
    return proc.returncode, json.loads(proc.stdout), proc.stderr


@pytest.mark.parametrize(("rate", "count"), [(0.05, 150), (0.20, 100)])
def test_the_loopback_reports_under_heavy_damage_and_executes_nothing_twice(
    rate: float, count: int
) -> None:
    _sil_built()
    code, data, _ = _loopback_cli(rate, count, seed=1)
    assert code == (0 if data["ok"] else 1)
    assert data["duplicated"] == 0, data["notes"]
    assert data["acked"] + data["nacked"] + data["lost"] == data["sent"] <= count
    if data["sent"] < count:
        assert data["aborted"], data["notes"]  # stopped early: says why
    # The bookkeeping went over a clean line: the final counters were read.
    assert data["firmware"]["rx_frames_ok"] > 0


def test_twenty_loopback_runs_at_5_percent_damage_execute_nothing_twice() -> None:
    """The long form: 20 runs of 1000 commands (make faults); in make test, 2 of 200."""
    _sil_built()
    from uavarm.commands.loopback import sil_target
    from uavarm.host.link.ports import serial_opener
    from uavarm.host.loopback.runner import LoopbackOptions, run_loopback

    runs, count = (20, 1000) if LONG else (2, 200)
    reports = []
    for seed in range(1, runs + 1):
        with sil_target() as path:
            options = LoopbackOptions(count=count, garbage_rate=0.05, seed=100 + seed)
            reports.append(run_loopback(serial_opener(path), options))
    dup = [r.commands.duplicated for r in reports]
    observed = [r.commands.duplicated_trajectories is not None for r in reports]
    print(f"\n{runs} runs x {count} at 5 %: duplicated {sum(dup)}, lost "
          f"{sum(r.commands.lost for r in reports)}, aborted "
          f"{sum(r.aborted is not None for r in reports)}, trajectory counter observed in "
          f"{sum(observed)}")  # fmt: skip
    assert sum(dup) == 0 and all(observed)


def test_the_firmware_s_own_hold_after_clear_faults_is_no_duplicated_execution() -> None:
    """The cause of the 'duplicated executions' (issue 20): none ran twice.

    Servo faults latched before the run (the virtual servos stalled on a loaded machine) are
    cleared in the set-up; CLEAR_FAULTS reboots the servos and, with boot_torque HOLD, the
    firmware holds the present pose when BOOT ends: a new trajectory, trajectory_id + 1,
    without any motion command. The ledger counted that increment as an execution the host
    never asked for.
    """
    _sil_built()
    import re
    import signal

    from uavarm.host.link.ports import serial_opener
    from uavarm.host.loopback.runner import LoopbackOptions, LoopbackRun
    from uavarm.sim.wholestack.firmware_process import FirmwareProcess

    server = subprocess.Popen(
        [sys.executable, "-m", "uavarm", "sim", "servos", "--pty"],
        stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        assert server.stdout is not None
        found = re.search(r"/dev/\S+", server.stdout.readline())
        assert found is not None
        firmware = FirmwareProcess.start(lockstep=False, servo_port=found.group(0))
        try:
            time.sleep(1.0)  # booted, holding
            os.kill(server.pid, signal.SIGSTOP)  # the servos stop answering: NO_REPLY latches
            time.sleep(0.3)
            os.kill(server.pid, signal.SIGCONT)
            time.sleep(0.3)
            run = LoopbackRun(serial_opener(firmware.host_link_path),
                              LoopbackOptions(count=60, garbage_rate=0.0, seed=4))  # fmt: skip
            report = run.run()
        finally:
            firmware.stop()
    finally:
        server.terminate()
        server.wait(timeout=10)
    c = report.commands
    assert any("cleared: SERVO1_NO_REPLY" in n for n in report.notes), report.notes
    assert c.firmware_holds >= 1 and c.duplicated_trajectories == 0 and c.duplicated == 0
    assert c.trajectory_id_delta == c.motion_acks + 1  # the firmware's hold, counted as such


def test_a_no_session_answer_to_a_retry_is_no_refusal_the_command_may_have_run() -> None:
    """A retry answered NO_SESSION: the first copy may have run (its ACK lost) before the
    firmware's session closed. Reported as refused, a motion command that did run looked
    like a duplicated execution (and a user was told the arm would not move)."""
    from uavarm.host.link.commands import Outcome
    from uavarm.host.link.session import LinkState
    from uavarm.protocol.framing import Frame
    from uavarm.protocol.messages import Nack, NackCode, Stop, StopKind

    link = StandInLink()._stats  # a Link with no port: writes go nowhere
    link._state = LinkState.UP
    seq = link.send_command(Stop(StopKind.DECELERATE), 0)
    link.poll(60_000)  # timed out once: resent (attempt 2)
    nack = Nack(nack_seq=seq, nack_msg_id=Stop.MSG_ID, code=NackCode.NO_SESSION, detail=0)
    link._handle(Frame(9, nack, 0), 70_000, [])
    (result,) = link._drain([]).commands
    assert result.outcome is Outcome.LINK_LOST and result.seq == seq


def test_a_second_daemon_on_a_held_port_says_who_holds_it_and_waits(  # type: ignore[no-untyped-def]
    held_port, tmp_path: Path
) -> None:
    fw, pid = held_port
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavarm", "daemon", "--port", str(fw.port_path),
         "--log-dir", str(tmp_path / "logs"), "--flight-stack", "udp://127.0.0.1:0"],
        stderr=subprocess.PIPE, text=True, cwd=tmp_path,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        deadline = time.monotonic() + 30
        line = ""
        while time.monotonic() < deadline and "[open_failed]" not in line:
            line = proc.stderr.readline()
            if not line:
                break
        assert f"[open_failed] cannot open {fw.port_path}: the port is in use by pid {pid}" in line
        assert proc.poll() is None  # it keeps trying: it takes the port once the other lets go
        assert fw.hellos_seen == 0
    finally:
        proc.terminate()
        proc.wait(timeout=30)
