"""Daemon latency: per-cycle compute, and telemetry arrival -> correction out over a pty.

``measure_daemon_latency()`` is what ``uavarm bench`` calls; ``python bench/daemon_latency.py``
prints the figures. Targets (issue 7, item 8): cycle compute p99 <= 1 ms, WRENCH arrival ->
correction out p99 <= 2 ms. Reported, never asserted.

Set-up, two processes sharing CLOCK_MONOTONIC (``time.monotonic_ns``):

- a stand-in for the firmware and the flight stack (this file run with ``--stand-in``): a pty
  speaking the real protocol (HELLO_REPLY, TIME_SYNC, ACK; STATUS 5 Hz, JOINT_STATE and WRENCH
  100 Hz, WRENCH_PREVIEW 50 Hz in 16-sample chunks, every frame built by the real encoder), and
  a UDP socket that sends attitude setpoints and UAV state at 100 Hz to the daemon and
  receives its corrections. It records when ``os.write`` of each WRENCH frame returned (the
  frame's last byte is then readable on the pty) and counts the correction datagrams.
  The native firmware cannot say when it wrote a frame, hence the stand-in.
- the daemon as ``uavarm daemon`` assembles it (``build_loop``: link over the pty, the udp
  flight-stack adapter on 127.0.0.1, a flight log in a temporary directory) and run by the
  real-time runner (``run_realtime``: it sleeps on the pty and cycles as a WRENCH arrives),
  with the ``feedforward`` corrector of ``uavarm.host.correct`` as its correction step (it
  reads the loop's snapshot as it is).

Latency of a sample: from the WRENCH write to the return of the flight-stack adapter's
``publish`` of the first correction computed with it (the datagram is in the kernel then).
The stand-in counts the datagrams it receives; their arrival times are not a figure, because
the stand-in itself waits whenever the pty is full (a stalled daemon).

Compute: ``DaemonLoop``'s own per-cycle figure (flight-stack poll, snapshot, correction step,
publish) and the whole ``cycle()`` including the flight log, in wall time and in the thread's
CPU time. Wall-time figures include whatever the scheduler does to the process: on a machine
whose cores are busy with other work they grow with the load (``load_average_1min`` says how
busy it was); the CPU-time figure much less.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

TARGET_COMPUTE_US = 1000.0
TARGET_LATENCY_US = 2000.0
WRENCH_HZ = 100.0
U32 = 1 << 32


@dataclass(frozen=True)
class DaemonLatency:
    """One measurement (µs unless named otherwise)."""

    correction_step: str  # which step ran: "feedforward (...)" or "zero (...)"
    samples: int  # WRENCH frames measured (after the warm-up)
    missed_samples: int  # written but never turned into a correction (a later one overtook)
    cycles: int
    active_fraction: float  # cycles whose correction was active (non-zero, fresh telemetry)
    compute_p50_us: float
    compute_p99_us: float  # target <= 1000
    compute_max_us: float
    cycle_p99_us: float  # the whole cycle() including the flight log
    cycle_cpu_p50_us: float  # ... in CPU time of the thread: what preemption cannot inflate
    cycle_cpu_p99_us: float
    latency_p50_us: float
    latency_p90_us: float
    latency_p99_us: float  # target <= 2000: WRENCH written -> correction published
    latency_max_us: float
    read_to_publish_p99_us: float | None  # the daemon's own figure (from its read of the pty)
    corrections_received: int  # correction datagrams that reached the stand-in's socket
    meets_compute_target: bool
    meets_latency_target: bool
    load_average_1min: float  # how busy the machine was (2 cores shared)
    target_compute_us: float = TARGET_COMPUTE_US
    target_latency_us: float = TARGET_LATENCY_US


# ---------------------------------------------------------------------------- the stand-in


def _swing(t_s: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Force and torque of a payload swinging at 0.5 Hz (plausible magnitudes, frame B)."""
    w = 2.0 * math.pi * 0.5
    fx = 1.2 * math.sin(w * t_s)
    fy = 0.4 * math.sin(0.7 * w * t_s)
    fz = -6.9 + 0.3 * math.cos(2.0 * w * t_s)
    return (fx, fy, fz), (-0.3 * fy, 0.3 * fx, 0.05 * math.sin(w * t_s))


def serve_stand_in(record_path: str, daemon_port: int) -> None:
    """Run the firmware + flight-stack stand-in until SIGTERM; print the pty path first."""
    from uavarm.host.cycle import AttitudeSetpoint, UavStateEstimate
    from uavarm.host.flightstack import wire
    from uavarm.protocol import messages as m
    from uavarm.protocol.framing import StreamDecoder, encode_frame

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    master, slave = os.openpty()
    tty.setraw(slave)  # and keep it open: the master never sees a hang-up between clients
    os.set_blocking(master, False)
    print(os.ttyname(slave), flush=True)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.setblocking(False)
    daemon = ("127.0.0.1", daemon_port)
    decoder = StreamDecoder(accept=m.Direction.HOST_TO_FW)
    t0 = time.monotonic()
    tx_seq = 0
    written: list[tuple[int, int]] = []  # (WRENCH t_us, write-return ns)
    received: list[int] = []  # correction datagram arrival ns
    periods = {"wrench": 1 / WRENCH_HZ, "joint": 0.01, "preview": 0.02, "status": 0.2,
               "flight": 0.01}  # fmt: skip
    due = dict.fromkeys(periods, t0 + 0.05)
    loop_count = 0
    preview_id = 0

    def now_us() -> int:
        return time.monotonic_ns() // 1000

    def send(msg: m.Message) -> None:
        nonlocal tx_seq
        frame = encode_frame(msg, tx_seq)
        tx_seq = (tx_seq + 1) & 0xFFFF
        view = memoryview(frame)
        while view:
            try:
                view = view[os.write(master, view) :]
            except BlockingIOError:
                select.select([], [master], [], 0.01)

    def answer(seq: int, msg: m.Message) -> None:
        t = now_us() % U32
        if isinstance(msg, m.Hello):
            ok = msg.host_schema_hash == m.SCHEMA_HASH
            send(m.HelloReply(seq, int(m.HelloResult.OK if ok else m.HelloResult.SCHEMA_MISMATCH),
                              m.SCHEMA_HASH, m.PROTOCOL_VERSION, (0, 1, 0), 0x0BE4C4,
                              int(m.Target.NATIVE), m.MAX_FRAME_BYTES, 0, 0, 0, t))  # fmt: skip
        elif isinstance(msg, m.Heartbeat):
            send(m.TimeSync(seq, msg.host_time_us, t, now_us() % U32))
        elif msg.REPLY == "ACK":
            send(m.Ack(seq, msg.MSG_ID))

    with open(record_path, "w", encoding="ascii") as out:
        while not stop.is_set():
            wait = max(0.0, min(due.values()) - time.monotonic())
            try:
                ready, _, _ = select.select([master, udp], [], [], wait)
            except InterruptedError:
                continue
            if master in ready:
                with contextlib.suppress(BlockingIOError, OSError):
                    for frame in decoder.feed(os.read(master, 4096)):
                        answer(frame.seq, frame.message)
            if udp in ready:
                with contextlib.suppress(BlockingIOError):
                    while True:
                        udp.recvfrom(2048)
                        received.append(time.monotonic_ns())
            now = time.monotonic()
            t_s = now - t0
            if now >= due["joint"]:
                due["joint"] += periods["joint"]
                a = 0.5 * math.sin(math.pi * t_s)
                send(
                    m.JointState(
                        now_us() % U32,
                        (a, 3.14),
                        (0.0, 0.0),
                        (0.0, 0.0),
                        (a, 3.14),
                        (0.0, 0.0),
                        (0.0, 0.0),
                        (0.1, 0.0),
                        7,
                        int(m.Mode.MOVING),
                    )
                )
            if now >= due["wrench"]:
                due["wrench"] += periods["wrench"]
                f, tq = _swing(t_s)
                t_us = now_us() % U32
                half = m.WrenchState(force_b_n=f, torque_b_nm=tq)
                send(m.Wrench(t_us=t_us, planned=half, measured=half))
                written.append((t_us, time.monotonic_ns()))
            if now >= due["preview"]:
                due["preview"] += periods["preview"]
                preview_id = (preview_id + 1) & 0xFFFF
                t0_us = now_us()
                for start in (0, 16):
                    force: list[float] = []
                    torque: list[float] = []
                    for k in range(start, start + 16):
                        fk, tk = _swing(t_s + 0.01 * k)
                        force += fk
                        torque += tk
                    send(m.WrenchPreview(preview_id, 7, t0_us % U32, 10_000, 32, start, 16,
                                         tuple(force), tuple(torque)))  # fmt: skip
            if now >= due["status"]:
                due["status"] += periods["status"]
                loop_count += 200
                send(m.Status(t_us=now_us() % U32, uptime_s=int(t_s), mode=int(m.Mode.MOVING),
                              torque_on=1, session_open=1, loop_count=loop_count,
                              loop_period_us=1000))  # fmt: skip
            if now >= due["flight"]:
                due["flight"] += periods["flight"]
                t = now_us()
                sp = AttitudeSetpoint(t, 0.0, 0.0, 0.0, 2.5 * 9.81 + 6.9)
                st = UavStateEstimate(t, (0.0, 0.0, 1.5), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                                      (0.0, 0.0, 1.5), 0.0, (0.0, 0.0, 0.0))  # fmt: skip
                with contextlib.suppress(OSError):
                    udp.sendto(wire.encode_setpoint(sp), daemon)
                    udp.sendto(wire.encode_state(st), daemon)
        json.dump({"written": written, "received": received}, out)


# ---------------------------------------------------------------------------- the daemon side


def feedforward_step() -> tuple[Callable[[Any], Any], str]:
    """Return the daemon step running ``uavarm.host.correct``'s feedforward, and its name."""
    from uavarm.host.correct import make_corrector

    # A corrector is the daemon's step as it is: it reads the loop's snapshot directly.
    step = make_corrector("feedforward")
    return step, "feedforward (uavarm.host.correct, no identified model: tilt only)"


class _TimedPublish:
    """The flight-stack adapter, noting when the first correction from each WRENCH went out."""

    def __init__(self, inner: Any, stop: threading.Event, wanted: int) -> None:
        self.inner = inner
        self.loop: Any = None
        self.published: dict[int, int] = {}  # WRENCH t_us -> publish-return ns
        self.newest_wrench_fw_us: int | None = None  # firmware t_us of the newest WRENCH read
        self._stop = stop
        self._wanted = wanted
        self.active = 0
        self.outputs = 0

    @property
    def name(self) -> str:
        return str(self.inner.name)

    @property
    def stats(self) -> Any:
        return self.inner.stats

    def poll(self, now_us: int) -> Any:
        return self.inner.poll(now_us)

    def publish(self, out: Any) -> None:
        from uavarm.host.cycle import CorrectionFlags

        self.inner.publish(out)
        t_ns = time.monotonic_ns()
        self.outputs += 1
        self.active += bool(out.flags & CorrectionFlags.ACTIVE)
        fw_t_us = self.newest_wrench_fw_us
        if fw_t_us is not None and fw_t_us not in self.published:
            self.published[fw_t_us] = t_ns
            if len(self.published) >= self._wanted:
                self._stop.set()

    def close(self) -> None:
        self.inner.close()


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=np.float64), q)) if values else math.nan


def measure_daemon_latency(
    samples: int = 2000, warmup: int = 100, timeout_s: float = 120.0
) -> DaemonLatency:
    """Run the daemon against the stand-in for ``samples`` WRENCH frames and time it."""
    from uavarm.host.daemon.app import build_loop, close_loop
    from uavarm.host.daemon.config import DaemonConfig
    from uavarm.host.daemon.runner import run_realtime
    from uavarm.host.flightstack.udp import UdpFlightStack, UdpSpec
    from uavarm.host.link.ports import serial_opener
    from uavarm.protocol.messages import Wrench

    step, step_name = feedforward_step()
    stop = threading.Event()
    adapter = _TimedPublish(UdpFlightStack(UdpSpec(("127.0.0.1", 0), None)), stop,
                            samples + warmup)  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="uavarm-bench-") as tmp:
        record = os.path.join(tmp, "stand_in.json")
        proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--stand-in", record,
             str(adapter.inner.address[1])],
            stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        try:
            assert proc.stdout is not None
            pty = proc.stdout.readline().strip()
            config = DaemonConfig(port=pty, flight_stack="udp://127.0.0.1:0")
            loop = build_loop(config, opener=serial_opener(pty), flight_stack=adapter, step=step,
                              log_dir=Path(tmp) / "flight")  # fmt: skip
            adapter.loop = loop
            cycle_ns: list[int] = []
            cycle_cpu_ns: list[int] = []
            compute: list[float] = []
            cycle = loop.cycle

            def timed_cycle(now_us: int) -> Any:
                t, c = time.perf_counter_ns(), time.thread_time_ns()
                result = cycle(now_us)
                cycle_cpu_ns.append(time.thread_time_ns() - c)
                cycle_ns.append(time.perf_counter_ns() - t)
                compute.append(result.compute_us)  # the loop's own figure for this cycle
                return result

            loop.cycle = timed_cycle  # type: ignore[method-assign]
            poll_link = loop.poll_link

            def noting_poll(now_us: int) -> Any:
                result = poll_link(now_us)
                for r in result.received:
                    if isinstance(r.message, Wrench):  # the stand-in recorded its t_us
                        adapter.newest_wrench_fw_us = r.message.t_us
                return result

            loop.poll_link = noting_poll  # type: ignore[method-assign]
            timer = threading.Timer(timeout_s, stop.set)
            timer.start()
            try:
                run_realtime(loop, stop)
            finally:
                timer.cancel()
                stats = loop.stats()
                close_loop(loop, "benchmark done")
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()
        with open(record, encoding="ascii") as f:
            stand_in = json.load(f)
    written = [(int(t), int(ns)) for t, ns in stand_in["written"]][warmup:]
    received = len(stand_in["received"])
    last_published = max(adapter.published.values(), default=0)
    latency: list[float] = []
    missed = 0
    for t_us, w_ns in written:
        p_ns = adapter.published.get(t_us)
        if p_ns is None:
            missed += int(w_ns < last_published)  # not the ones written after the run ended
            continue
        latency.append((p_ns - w_ns) / 1000.0)
    c99 = _pct(compute, 99.0)
    l99 = _pct(latency, 99.0)
    return DaemonLatency(
        correction_step=step_name,
        samples=len(latency),
        missed_samples=missed,
        cycles=stats.cycles,
        active_fraction=adapter.active / adapter.outputs if adapter.outputs else 0.0,
        compute_p50_us=_pct(compute, 50.0),
        compute_p99_us=c99,
        compute_max_us=max(compute, default=math.nan),
        cycle_p99_us=_pct([n / 1000.0 for n in cycle_ns], 99.0),
        cycle_cpu_p50_us=_pct([n / 1000.0 for n in cycle_cpu_ns], 50.0),
        cycle_cpu_p99_us=_pct([n / 1000.0 for n in cycle_cpu_ns], 99.0),
        latency_p50_us=_pct(latency, 50.0),
        latency_p90_us=_pct(latency, 90.0),
        latency_p99_us=l99,
        latency_max_us=max(latency, default=math.nan),
        read_to_publish_p99_us=stats.latency_p99_us,
        corrections_received=received,
        meets_compute_target=c99 <= TARGET_COMPUTE_US,
        meets_latency_target=l99 <= TARGET_LATENCY_US,
        load_average_1min=os.getloadavg()[0],
    )


def main() -> None:
    """Print the figures as JSON (or serve as the stand-in)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stand-in", nargs=2, metavar=("RECORD", "DAEMON_PORT"))
    parser.add_argument("--samples", type=int, default=2000)
    args = parser.parse_args()
    if args.stand_in:
        serve_stand_in(args.stand_in[0], int(args.stand_in[1]))
        return
    print(json.dumps(asdict(measure_daemon_latency(args.samples)), indent=2))


if __name__ == "__main__":
    main()
