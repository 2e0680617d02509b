"""A firmware stand-in that speaks the real protocol on a pseudo-terminal (a test double).

For the host side's tests without the native firmware build (``from fakepeer import
FakeFirmware``; pytest puts this directory on the path); it is not part of the package. It
answers HELLO
(comparing schema hashes), HEARTBEAT (TIME_SYNC with its own drifting µs clock), executes
commands once per sequence and acknowledges every copy, streams JOINT_STATE, WRENCH,
WRENCH_PREVIEW and STATUS while a session is open. Scripted misbehaviour (withheld ACKs,
NACKs, silence, resets, a vanishing port) exercises the link's recovery paths.

The port is a symlink (like a udev ``/dev/serial/by-id`` name) to the current pty; a
:meth:`FakeFirmware.reboot` with ``new_port`` closes the pty (the host sees the port vanish)
and points the symlink at a new one.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from uavarm.config import ArmParams
from uavarm.protocol.framing import StreamDecoder, encode_raw_frame
from uavarm.protocol.messages import (
    PREVIEW_CHUNK_SAMPLES,
    PROTOCOL_VERSION,
    SCHEMA_HASH,
    Ack,
    Direction,
    Heartbeat,
    Hello,
    HelloReply,
    HelloResult,
    JointState,
    Message,
    Mode,
    Nack,
    NackCode,
    Status,
    Stop,
    Target,
    TimeSync,
    Torque,
    Wrench,
    WrenchPreview,
    WrenchState,
)

U32 = 1 << 32
G_MPS2 = 9.81


@dataclass
class FakeScript:
    """What the fake does differently from a healthy firmware (set from the test thread)."""

    withhold_acks: int = 0  # execute the next N commands but do not acknowledge them
    nack_next: NackCode | None = None  # refuse the next command with this code
    silent: bool = False  # answer nothing, send nothing (a hung firmware)
    answer_heartbeats: bool = True
    ignore_commands: bool = False  # commands vanish as if lost on the wire
    wire_version: int = PROTOCOL_VERSION  # protocol version byte of every frame sent
    garbage: bytes = b""  # bytes written once before the next frame (line noise)


@dataclass(frozen=True)
class Executed:
    """A command the fake executed (once per sequence)."""

    seq: int
    message: Message
    boot: int


@dataclass
class _Boot:
    number: int
    host_us_at_boot: float
    session_open: bool = False
    seen: deque[int] = field(default_factory=lambda: deque(maxlen=64))
    torque_on: bool = True
    mode: Mode = Mode.HOLD
    duplicates: int = 0


class FakeFirmware:
    """A scripted firmware peer on a pty, run by a background thread.

    Parameters
    ----------
    directory
        Where the port symlink ``ttyUAVARM`` is created.
    schema_hash
        The hash it claims to be built from.
    drift_ppm
        How much faster its clock runs than the host's.
    fw_start_us
        Its clock at boot (near 2^32 tests the wrap).
    telemetry_hz, status_hz, preview_hz
        Stream rates while a session is open.
    """

    def __init__(
        self,
        directory: str | Path,
        *,
        schema_hash: int = SCHEMA_HASH,
        build_id: int = 0x0DDBA11,
        drift_ppm: float = 30.0,
        fw_start_us: int = 0,
        telemetry_hz: float = 100.0,
        status_hz: float = 5.0,
        preview_hz: float = 10.0,
    ) -> None:
        self.port_path = Path(directory) / "ttyUAVARM"
        self.schema_hash = schema_hash
        self.build_id = build_id
        self.script = FakeScript()
        self.executed: list[Executed] = []
        self.heartbeats_seen = 0
        self.hellos_seen = 0
        self._drift = drift_ppm * 1e-6
        self._fw_start_us = fw_start_us
        self._periods_us = {
            "telemetry": 1e6 / telemetry_hz,
            "status": 1e6 / status_hz,
            "preview": 1e6 / preview_hz,
        }
        self._next_us = dict.fromkeys(self._periods_us, 0.0)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._boot = _Boot(1, self._host_us())
        self._tx_seq = 0
        self._preview_id = 0
        self._reappear_us: float | None = None
        self._master, self._slave = self._open_pty()

    # ------------------------------------------------------------------ control
    def start(self) -> FakeFirmware:
        """Start answering (background thread)."""
        self._thread = threading.Thread(target=self._run, name="fake-firmware", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop and close the pty."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self._lock:
            for fd in (self._master, self._slave):
                if fd >= 0:
                    with contextlib.suppress(OSError):
                        os.close(fd)

    def __enter__(self) -> FakeFirmware:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def boot_number(self) -> int:
        """Boots so far (1 after construction)."""
        return self._boot.number

    @property
    def duplicates(self) -> int:
        """Duplicate commands acknowledged but not executed, this boot."""
        return self._boot.duplicates

    def reboot(self, new_port: bool = True, down_s: float = 0.0) -> None:
        """Restart: clock from zero, session closed, duplicate memory gone.

        With ``new_port`` the pty is closed (the host's port vanishes) and the symlink is
        pointed at a fresh pty, as when a board re-enumerates; ``down_s`` is how long no port
        exists in between (a board takes a while to boot and enumerate).
        """
        with self._lock:
            if new_port:
                os.close(self._master)
                os.close(self._slave)
                self._master = self._slave = -1
                if down_s > 0.0:
                    self.port_path.unlink(missing_ok=True)
                    self._reappear_us = self._host_us() + down_s * 1e6
                else:
                    self._master, self._slave = self._open_pty()
            self._boot = _Boot(self._boot.number + 1, self._host_us())
            self._fw_start_us = 0

    def fw_time_us(self) -> int:
        """Its clock now, modulo 2^32."""
        return self._fw_us(self._host_us())

    # ------------------------------------------------------------------ internals
    def _open_pty(self) -> tuple[int, int]:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing: a byte pipe like a CDC port
        os.set_blocking(master, False)
        tmp = self.port_path.with_name(self.port_path.name + ".new")
        if tmp.is_symlink():
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        os.replace(tmp, self.port_path)
        return master, slave

    @staticmethod
    def _host_us() -> float:
        return time.monotonic_ns() / 1000.0

    def _fw_us(self, host_us: float) -> int:
        elapsed = (host_us - self._boot.host_us_at_boot) * (1.0 + self._drift)
        return int(self._fw_start_us + elapsed) % U32

    def _send(self, message: Message, seq: int | None = None) -> None:
        if seq is None:
            self._tx_seq = (self._tx_seq + 1) & 0xFFFF
            seq = self._tx_seq
        version = self.script.wire_version
        data = encode_raw_frame(message.MSG_ID, seq, message.encode_body(), version)
        if self.script.garbage:
            data = self.script.garbage + data
            self.script.garbage = b""
        with contextlib.suppress(OSError):  # no reader or buffer full: a CDC port drops too
            os.write(self._master, data)

    def _run(self) -> None:
        decoder = StreamDecoder(accept=Direction.HOST_TO_FW)
        master = -1
        while not self._stop.is_set():
            with self._lock:
                if self._reappear_us is not None and self._host_us() >= self._reappear_us:
                    self._reappear_us = None
                    self._master, self._slave = self._open_pty()
                    self._boot = _Boot(self._boot.number, self._host_us())
                if self._master < 0:
                    time.sleep(0.001)
                    continue
                if master != self._master:
                    master = self._master
                    decoder = StreamDecoder(accept=Direction.HOST_TO_FW)
                try:
                    ready, _, _ = select.select([master], [], [], 0.0)
                except (OSError, ValueError):
                    ready = []
                data = b""
                if ready:
                    try:
                        data = os.read(master, 4096)
                    except OSError:
                        data = b""  # no slave open right now
                now = self._host_us()
                if not self.script.silent:
                    for frame in decoder.feed(data):
                        self._handle(frame.seq, frame.message, now)
                    self._stream(now)
            time.sleep(0.0005)

    def _handle(self, seq: int, msg: Message, now: float) -> None:
        boot = self._boot
        if isinstance(msg, Hello):
            self.hellos_seen += 1
            ok = msg.host_schema_hash == self.schema_hash
            boot.session_open = ok
            boot.seen.clear()
            self._send(
                HelloReply(
                    hello_seq=seq,
                    result=HelloResult.OK if ok else HelloResult.SCHEMA_MISMATCH,
                    schema_hash=self.schema_hash,
                    protocol_version=PROTOCOL_VERSION,
                    fw_version=(0, 9, 0),
                    build_id=self.build_id,
                    target=Target.NATIVE,
                    max_frame_bytes=504,
                    fw_time_us=self._fw_us(now),
                )
            )
            return
        if isinstance(msg, Heartbeat):
            self.heartbeats_seen += 1
            if boot.session_open and self.script.answer_heartbeats:
                t2 = self._fw_us(now)
                self._send(TimeSync(seq, msg.host_time_us, t2, self._fw_us(self._host_us())))
            return
        if self.script.ignore_commands:
            return
        if not boot.session_open:
            self._send(Nack(seq, msg.MSG_ID, NackCode.NO_SESSION, 0))
            return
        if seq in boot.seen:
            boot.duplicates += 1  # executed already: acknowledge again, do not execute
            self._send(Ack(seq, msg.MSG_ID))
            return
        if self.script.nack_next is not None:
            code, self.script.nack_next = self.script.nack_next, None
            self._send(Nack(seq, msg.MSG_ID, code, 0))
            return
        boot.seen.append(seq)
        self.executed.append(Executed(seq, msg, boot.number))
        if isinstance(msg, Torque):
            boot.torque_on = bool(msg.enable)
            boot.mode = Mode.HOLD if msg.enable else Mode.IDLE
        elif isinstance(msg, Stop):
            boot.mode = Mode.HOLD
        if self.script.withhold_acks > 0:
            self.script.withhold_acks -= 1
            return
        self._send(Ack(seq, msg.MSG_ID))

    def _due(self, name: str, now: float) -> bool:
        if now < self._next_us[name]:
            return False
        self._next_us[name] = max(self._next_us[name] + self._periods_us[name], now)
        return True

    def _stream(self, now: float) -> None:
        boot = self._boot
        if not boot.session_open:
            return
        t_s = (now - boot.host_us_at_boot) * 1e-6
        if self._due("telemetry", now):
            t_us = self._fw_us(now)
            angles, rates, accels = _joint_motion(t_s)
            self._send(
                JointState(
                    t_us=t_us,
                    measured_angle_rad=angles,
                    measured_rate_rad_s=rates,
                    measured_accel_rad_s2=accels,
                    planned_angle_rad=angles,
                    planned_rate_rad_s=rates,
                    planned_accel_rad_s2=accels,
                    servo_load=(0.1 * math.sin(t_s), -0.2),
                    trajectory_id=1,
                    mode=boot.mode,
                )
            )
            force, torque, com = _payload_wrench(t_s)
            self._send(
                Wrench(
                    t_us=t_us,
                    planned=WrenchState(
                        force_b_n=force, torque_b_nm=torque, arm_com_b_m=com, combined_com_b_m=com
                    ),
                    measured=WrenchState(
                        force_b_n=force, torque_b_nm=torque, arm_com_b_m=com, combined_com_b_m=com
                    ),
                )
            )
        if self._due("preview", now):
            self._send_preview(now, t_s)
        if self._due("status", now):
            self._send(
                Status(
                    t_us=self._fw_us(now),
                    uptime_s=int(t_s),
                    loop_count=int(t_s * 1000.0),  # a 1 kHz loop
                    mode=boot.mode,
                    torque_on=int(boot.torque_on),
                    session_open=1,
                    rx_duplicates=boot.duplicates,
                    loop_period_us=1000,
                )
            )

    def _send_preview(self, now: float, t_s: float) -> None:
        self._preview_id = (self._preview_id + 1) & 0xFFFF
        total, dt_s = 2 * PREVIEW_CHUNK_SAMPLES, 0.01
        for start in range(0, total, PREVIEW_CHUNK_SAMPLES):
            forces: list[float] = []
            torques: list[float] = []
            for k in range(start, start + PREVIEW_CHUNK_SAMPLES):
                f, tq, _ = _payload_wrench(t_s + k * dt_s)
                forces.extend(f)
                torques.extend(tq)
            self._send(
                WrenchPreview(
                    preview_id=self._preview_id,
                    trajectory_id=1,
                    t0_us=self._fw_us(now),
                    dt_us=int(dt_s * 1e6),
                    total_samples=total,
                    start_index=start,
                    count=PREVIEW_CHUNK_SAMPLES,
                    force_b_n=tuple(forces),
                    torque_b_nm=tuple(torques),
                )
            )


def _joint_motion(t_s: float) -> tuple[tuple[float, float], ...]:
    w = 2.0 * math.pi * 0.5
    a1, a2 = 0.5, 0.3
    angles = (a1 * math.sin(w * t_s), math.pi + a2 * math.sin(w * t_s))
    rates = (a1 * w * math.cos(w * t_s), a2 * w * math.cos(w * t_s))
    accels = (-a1 * w * w * math.sin(w * t_s), -a2 * w * w * math.sin(w * t_s))
    return angles, rates, accels


_ARM = ArmParams()  # the default arm (the schema's parameters)


def _payload_position(
    t_s: float, l1_m: float = _ARM.l1_m, l2_m: float = _ARM.l2_m
) -> tuple[float, ...]:
    (q1, q2), _, _ = _joint_motion(t_s)
    return (
        l2_m * math.sin(q2) * math.cos(q1),
        l2_m * math.sin(q2) * math.sin(q1),
        -l1_m + l2_m * math.cos(q2),
    )


Vec = tuple[float, float, float]


def _payload_wrench(t_s: float, m_kg: float = 0.5) -> tuple[Vec, Vec, Vec]:
    """Force and torque a point-mass payload exerts on B: m (g - a) at its position."""
    h = 1e-3
    p0, pm, pp = _payload_position(t_s), _payload_position(t_s - h), _payload_position(t_s + h)
    accel = [(pp[i] - 2.0 * p0[i] + pm[i]) / (h * h) for i in range(3)]
    force = (-m_kg * accel[0], -m_kg * accel[1], m_kg * (-G_MPS2 - accel[2]))
    torque = (
        p0[1] * force[2] - p0[2] * force[1],
        p0[2] * force[0] - p0[0] * force[2],
        p0[0] * force[1] - p0[1] * force[0],
    )
    return force, torque, (p0[0], p0[1], p0[2])
