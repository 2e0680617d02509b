"""The daemon loop against the fake firmware on a pty and the in-process flight stack."""

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fakepeer import FakeFirmware

from uavarm.host.cycle import (
    AttitudeSetpoint,
    Correction,
    CorrectionFlags,
    CorrectionStatus,
    Snapshot,
    UavStateEstimate,
)
from uavarm.host.daemon.app import build_loop, close_loop
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.loop import CycleResult, DaemonLoop
from uavarm.host.flightstack import SimFlightStack
from uavarm.host.link.ports import serial_opener
from uavarm.host.log import read_log

ROLL = 0.02


def now_us() -> int:
    return time.monotonic_ns() // 1000


class ConstantStep:
    """A stand-in correction: a fixed roll addition and mass, or whatever the test sets."""

    def __init__(self) -> None:
        self.command = Correction(
            roll_rad=ROLL, mass_kg=2.6, method="test", status=CorrectionStatus.ACTIVE
        )
        self.raise_error: Exception | None = None
        self.snapshots: list[Snapshot] = []

    def __call__(self, snapshot: Snapshot) -> Correction:
        self.snapshots.append(snapshot)
        if self.raise_error is not None:
            raise self.raise_error
        return self.command


class Driver:
    def __init__(self, loop: DaemonLoop) -> None:
        self.loop = loop
        self.cycles: list[CycleResult] = []
        self._next = 0

    def run(self, until: Callable[[], bool], timeout_s: float = 3.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            now = now_us()
            self.loop.poll_link(now)
            if now >= self._next:
                self.cycles.append(self.loop.cycle(now))
                self._next = now + 10_000
            if until():
                return
            self.loop.link.wait_readable(0.002)
        raise AssertionError("condition not met")

    def last(self) -> CycleResult:
        return self.cycles[-1]


@pytest.fixture
def fw(tmp_path: Path) -> Iterator[FakeFirmware]:
    with FakeFirmware(tmp_path) as peer:
        yield peer


@pytest.fixture
def rig(fw: FakeFirmware, tmp_path: Path) -> Iterator[tuple[Driver, ConstantStep, SimFlightStack]]:
    sim = SimFlightStack()
    step = ConstantStep()
    cfg = DaemonConfig(port=str(fw.port_path), flight_stack="sim", stale_ms=50.0)
    loop = build_loop(
        cfg,
        opener=serial_opener(str(fw.port_path)),
        flight_stack=sim,
        step=step,
        log_dir=tmp_path / "flight",
    )
    yield Driver(loop), step, sim
    if loop.log is not None:
        close_loop(loop, "test end")


def active(c: CycleResult) -> bool:
    return bool(c.output.flags & CorrectionFlags.ACTIVE) and c.output.roll_rad == ROLL


def test_zero_correction_while_stale_and_back_after_a_reconnect(
    fw: FakeFirmware, rig: tuple[Driver, ConstantStep, SimFlightStack], tmp_path: Path
) -> None:
    drv, _, sim = rig
    first = drv.loop.cycle(now_us()).output  # before the link was ever polled
    assert first.roll_rad == 0.0 and first.flags & CorrectionFlags.STALE
    assert first.flags & CorrectionFlags.LINK_DOWN and first.mass_kg == 2.6
    drv.run(lambda: active(drv.last()))
    desired = AttitudeSetpoint(0, 0.1, 0.0, 0.0, 20.0)
    assert sim.adder(desired, now_us()).roll_rad == pytest.approx(0.1 + ROLL)

    # Pull the link: the pty vanishes, the firmware restarts and re-enumerates 200 ms later.
    t_pull = now_us()
    fw.reboot(new_port=True, down_s=0.2)
    drv.run(lambda: drv.loop.link.stats().reconnects == 1 and active(drv.last()))
    t_back = now_us()
    after = [c for c in drv.cycles if c.snapshot.now_us > t_pull]
    first_stale = next(c for c in after if c.output.flags & CorrectionFlags.STALE)
    # Stale once the newest wrench is older than 50 ms: within that plus one cycle and slack.
    assert (
        first_stale.snapshot.now_us - t_pull <= 50_000 + 150_000
    )  # bound + scheduling slack on a loaded machine
    gap = [c for c in after if first_stale.snapshot.now_us <= c.snapshot.now_us]
    resumed = next(i for i, c in enumerate(gap) if active(c))
    assert resumed >= 15  # 200 ms without a port at 100 Hz
    for c in gap[:resumed]:
        assert c.output.roll_rad == 0.0 and c.output.flags & CorrectionFlags.STALE
        assert c.correction.status is CorrectionStatus.STALE and c.output.mass_kg == 2.6
    assert t_back - t_pull < 1_000_000  # reconnected and correcting again within 1 s
    assert drv.loop.link.stats().reboots == 1

    log_dir = drv.loop.log.directory if drv.loop.log else tmp_path
    close_loop(drv.loop, "test end")
    log = read_log(log_dir)
    kinds = list(log["events"]["kind"])
    assert kinds.count("link_up") == 2 and "link_down" in kinds and "reboot" in kinds
    texts = list(log["events"]["text"])
    assert any("telemetry stale" in t for t in texts)
    assert any("correction resumes" in t for t in texts)
    status = list(log["correction"]["status"])
    roll = log["correction"]["roll_rad"]
    assert "stale" in status and "active" in status
    assert all(r == 0.0 for r, s in zip(roll, status, strict=True) if s == "stale")
    assert len(log["correction"]) == len(drv.cycles) + 1  # and the one before polling
    assert log.closed_cleanly and log.problems == ()


def test_silent_firmware_goes_stale_before_the_link_drops(
    fw: FakeFirmware, rig: tuple[Driver, ConstantStep, SimFlightStack]
) -> None:
    drv, _, _ = rig
    drv.run(lambda: active(drv.last()))
    fw.script.silent = True
    t0 = now_us()
    drv.run(lambda: bool(drv.last().output.flags & CorrectionFlags.STALE))
    stale = drv.last()
    assert stale.snapshot.link_up  # the link has not given up yet: staleness came first
    assert (
        stale.snapshot.now_us - t0 <= 50_000 + 150_000
    )  # bound + scheduling slack on a loaded machine
    assert stale.output.roll_rad == 0.0
    fw.script.silent = False
    drv.run(lambda: active(drv.last()))


def test_failing_step_gives_zero_and_one_fault_event(
    rig: tuple[Driver, ConstantStep, SimFlightStack],
) -> None:
    drv, step, _ = rig
    drv.run(lambda: active(drv.last()))
    events: list[str] = []
    drv.loop._on_event = lambda ev: events.append(f"{ev.kind}:{ev.text}")
    step.raise_error = ZeroDivisionError("boom")
    n = len(drv.cycles)
    drv.run(lambda: len(drv.cycles) >= n + 5)
    assert all(c.output.roll_rad == 0.0 for c in drv.cycles[n:])
    assert drv.cycles[-1].correction.status_text == "off:step_error"
    assert drv.cycles[-1].output.flags & CorrectionFlags.SWITCHED_OFF
    step.raise_error = None
    drv.run(lambda: active(drv.last()))
    faults = [e for e in events if e.startswith("fault")]
    assert faults == ["fault:step raised ZeroDivisionError: boom", "fault:step works again"]
    assert drv.loop.stats().step_errors >= 5


def test_shell_clamps_and_rejects_non_finite(
    rig: tuple[Driver, ConstantStep, SimFlightStack],
) -> None:
    drv, step, _ = rig
    step.command = Correction(
        roll_rad=0.1, pitch_rad=-0.1, yaw_rad=0.5, offset_w_m=(0.0, 2.0, -0.1),
        status=CorrectionStatus.ACTIVE,
    )
    drv.run(lambda: bool(drv.last().output.flags & CorrectionFlags.ACTIVE))
    out = drv.last().output
    # The tilt magnitude (roll and pitch together) is limited to 5 deg, the direction kept.
    assert math.hypot(out.roll_rad, out.pitch_rad) == pytest.approx(math.radians(5.0))
    assert out.roll_rad == pytest.approx(-out.pitch_rad)
    assert out.yaw_rad == pytest.approx(math.radians(10.0))
    assert out.offset_w_m == pytest.approx((0.0, 0.5, -0.1))
    assert drv.loop.stats().clamped >= 1
    step.command = Correction(roll_rad=math.nan, status=CorrectionStatus.ACTIVE)
    n = len(drv.cycles)
    drv.run(lambda: len(drv.cycles) > n + 1)
    assert drv.last().output.roll_rad == 0.0
    assert drv.last().correction.status_text == "off:step_error"


def test_switched_off_step_is_flagged_and_logged(
    rig: tuple[Driver, ConstantStep, SimFlightStack],
) -> None:
    drv, step, _ = rig
    drv.run(lambda: active(drv.last()))
    events: list[str] = []
    drv.loop._on_event = lambda ev: events.append(f"{ev.kind}:{ev.text}")
    step.command = Correction(
        method="thesis", status=CorrectionStatus.OFF, reason="residual 0.31 m/s^2 > 0.2"
    )
    n = len(drv.cycles)
    drv.run(lambda: len(drv.cycles) > n + 2)
    assert drv.last().output.flags & CorrectionFlags.SWITCHED_OFF
    assert events == ["switch_off:thesis: residual 0.31 m/s^2 > 0.2"]


def test_everything_is_logged(
    fw: FakeFirmware, rig: tuple[Driver, ConstantStep, SimFlightStack]
) -> None:
    drv, step, sim = rig
    drv.run(lambda: active(drv.last()))
    state = UavStateEstimate(1, (1, 2, 3), (0, 0, 0), 0, 0, 0.5, (1, 2, 3.5), 0.5, (0, 0, 0))
    for i in range(5):
        sim.submit_state(state, now_us())
        sim.submit_setpoint(AttitudeSetpoint(i, 0, 0, 0, 20.0, i), now_us())
        n = len(drv.cycles)
        drv.run(lambda n=n: len(drv.cycles) > n)
    drv.run(lambda: drv.loop.store.preview is not None and len(drv.cycles) > 60)
    snap = step.snapshots[-1]
    assert snap.measured is not None and snap.joint is not None and snap.preview is not None
    assert snap.planned is not None and snap.inertia is not None
    assert snap.preview.force_b_n.shape == (32, 3)
    assert snap.setpoint is not None and snap.setpoint.seq == 4
    corrected = drv.last().output.corrected
    assert corrected is not None and corrected.roll_rad == pytest.approx(ROLL)
    d = drv.loop.log.directory if drv.loop.log else None
    close_loop(drv.loop, "test end")
    assert d is not None
    log = read_log(d)
    assert len(log["uav_state"]) == 5 and log["uav_state"]["ref_pos_w_m_z"][0] == 3.5
    w = log["wrench"]
    assert len(w) >= 100 and len(w) % 2 == 0
    assert set(w["source"]) == {0, 1}
    assert abs(float(w["force_b_n_z"][-1]) + 0.5 * 9.81) < 3.0  # the fake's payload weight
    assert len(log["joint_state"]) >= 50 and log["joint_state"]["angle_meas_rad_j2"][0] > 2.5
    pv = log["preview"]
    assert len(pv) >= 32 and set(pv["k"][:32]) == set(range(32))
    assert len(log["link"]) >= 3 and "up" in set(log["link"]["state"])
    assert log.meta["flight"]["firmware"]["build_id"] == 0x0DDBA11
    assert log.meta["flight"]["link_stats"]["frames_in"] > 100
    # Telemetry rows are on the host clock: mapped sample time close to the cycle times.
    t_joint = int(log["joint_state"]["t_us"][-1])
    t_corr = int(log["correction"]["t_us"][-1])
    assert abs(t_corr - t_joint) < 100_000
