"""Loopback round trips: ``uavarm loopback --sil`` on a clean link and at ``--garbage 0.001``.

``measure_loopback_rtt()`` is what ``uavarm bench`` calls; ``python bench/loopback_rtt.py``
prints the figures. Targets (issue 22): command round trip p99 <= 1 ms on a clean link, and
<= 5 ms when 0.1 % of the wire's bytes are damaged (a lost frame is resent as soon as an
answer to a later frame shows it lost, not after the 20 ms retry timeout). Reported, never
asserted.

Each row is one ``uavarm loopback --sil --count N --json`` in a child process (the native
firmware, the virtual servos and the host link: three processes), its RTT from the first
send of a command to its answer, retries included. Side by side, in the same invocation:
``baseline``, the round trip of a 24-byte frame between this process and an echoing child
over a pseudo-terminal (the same kernel path, no protocol, no firmware), so that a machine
whose round trips are slow anyway does not read as a slow link. ``load_average_1min`` says
how busy the two cores were; wall-time figures grow with it.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import subprocess
import sys
import time
import tty
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

TARGET_CLEAN_P99_MS = 1.0
TARGET_GARBAGE_P99_MS = 5.0
GARBAGE_RATE = 0.001
COUNT = 10_000
BASELINE_ROUND_TRIPS = 2_000
FRAME_BYTES = 24  # about a command frame on the wire


@dataclass(frozen=True)
class LoopbackRow:
    """One loopback run."""

    row: str  # "clean" or "garbage 0.001"
    count: int
    rtt_p50_ms: float
    rtt_p99_ms: float
    rtt_max_ms: float
    target_p99_ms: float
    ratio_to_target: float  # target / p99: >= 1 meets it
    meets_target: bool
    retries: int
    fast_resends: int  # retries sent at once (a later frame's answer came first)
    lost: int
    duplicated: int
    ok: bool  # the run's own verdict: nothing lost or run twice, every answer expected
    commands_per_s: float
    load_average_1min: float  # at the end of the run


@dataclass(frozen=True)
class LoopbackRtt:
    """Both rows and the pty baseline."""

    rows: list[dict[str, Any]]
    clean_p99_ms: float
    garbage_p99_ms: float
    meets_clean_target: bool
    meets_garbage_target: bool
    baseline_pty_p50_ms: float  # an echo over a pty, this machine, now
    baseline_pty_p99_ms: float
    clean_p99_per_baseline_p99: float
    load_average_1min: float  # before the first run
    target_clean_p99_ms: float = TARGET_CLEAN_P99_MS
    target_garbage_p99_ms: float = TARGET_GARBAGE_P99_MS


def run_row(garbage: float, count: int) -> LoopbackRow:
    """Run one ``uavarm loopback --sil`` and take its figures.

    Raises
    ------
    RuntimeError
        When the loopback printed no report (no native build, no handshake).
    """
    cmd = [sys.executable, "-m", "uavarm", "loopback", "--sil", "--count", str(count),
           "--garbage", str(garbage), "--json", "-q"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"uavarm loopback gave no report: {proc.stderr.strip()[-400:]}")
    d = json.loads(lines[-1])
    target = TARGET_CLEAN_P99_MS if garbage == 0 else TARGET_GARBAGE_P99_MS
    p99 = float(d["rtt_ms_p99"])
    return LoopbackRow(
        row="clean" if garbage == 0 else f"garbage {garbage:g}",
        count=count,
        rtt_p50_ms=float(d["rtt_ms_p50"]),
        rtt_p99_ms=p99,
        rtt_max_ms=float(d["rtt_ms_max"]),
        target_p99_ms=target,
        ratio_to_target=target / p99 if p99 > 0 else float("inf"),
        meets_target=p99 <= target,
        retries=int(d["retries"]),
        fast_resends=int(d.get("fast_resends", 0)),
        lost=int(d["lost"]),
        duplicated=int(d["duplicated"]),
        ok=bool(d["ok"]),
        commands_per_s=float(d["commands_per_s"] or 0.0),
        load_average_1min=os.getloadavg()[0],
    )


_ECHO = """
import os, select, sys, tty
master, slave = os.openpty()
tty.setraw(slave)
print(os.ttyname(slave), flush=True)
while True:
    select.select([master], [], [])
    data = os.read(master, 4096)
    if not data:
        break
    os.write(master, data)
"""


def baseline_pty_ms(round_trips: int = BASELINE_ROUND_TRIPS) -> tuple[float, float]:
    """Return p50 and p99 (ms) of a frame echoed by a child process over a pty."""
    child = subprocess.Popen([sys.executable, "-c", _ECHO], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        path = child.stdout.readline().strip()
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        frame = bytes(range(1, FRAME_BYTES)) + b"\x00"
        rtts: list[float] = []
        try:
            for _ in range(round_trips):
                t0 = time.perf_counter_ns()
                os.write(fd, frame)
                got = 0
                while got < len(frame):
                    select.select([fd], [], [], 1.0)
                    got += len(os.read(fd, 4096))
                rtts.append((time.perf_counter_ns() - t0) / 1e6)
        finally:
            os.close(fd)
    finally:
        child.terminate()
        child.wait(timeout=5)
    a = np.asarray(rtts)
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def measure_loopback_rtt(count: int | None = None) -> LoopbackRtt:
    """Both loopback rows and the pty baseline, in one invocation.

    ``count``: commands per row (default 10 000, or ``$UAVARM_BENCH_LOOPBACK_COUNT``).
    """
    n = count if count is not None else int(os.environ.get("UAVARM_BENCH_LOOPBACK_COUNT", COUNT))
    load = os.getloadavg()[0]
    base_p50, base_p99 = baseline_pty_ms()
    clean = run_row(0.0, n)
    garbage = run_row(GARBAGE_RATE, n)
    return LoopbackRtt(
        rows=[asdict(clean), asdict(garbage)],
        clean_p99_ms=clean.rtt_p99_ms,
        garbage_p99_ms=garbage.rtt_p99_ms,
        meets_clean_target=clean.meets_target,
        meets_garbage_target=garbage.meets_target,
        baseline_pty_p50_ms=base_p50,
        baseline_pty_p99_ms=base_p99,
        clean_p99_per_baseline_p99=clean.rtt_p99_ms / base_p99 if base_p99 > 0 else float("inf"),
        load_average_1min=load,
    )


def main() -> None:
    """Print the figures (``--json``: as JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=None, help="commands per row (10000)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    m = measure_loopback_rtt(args.count)
    if args.json:
        print(json.dumps(asdict(m), indent=2))
        return
    for r in m.rows:
        print(f"{r['row']:>14}: p50 {r['rtt_p50_ms']:.2f} ms, p99 {r['rtt_p99_ms']:.2f} ms "
              f"(target {r['target_p99_ms']:g} ms: {r['ratio_to_target']:.2f}), "
              f"retries {r['retries']} ({r['fast_resends']} at once), "
              f"load {r['load_average_1min']:.1f}")  # fmt: skip
    print(
        f"pty echo baseline: p50 {m.baseline_pty_p50_ms:.3f} ms, "
        f"p99 {m.baseline_pty_p99_ms:.3f} ms (load {m.load_average_1min:.1f} at the start)"
    )


if __name__ == "__main__":
    main()
