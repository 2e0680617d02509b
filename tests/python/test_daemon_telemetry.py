import numpy as np

from uavarm.host.daemon.telemetry import TelemetryStore
from uavarm.host.flightstack import FlightStackInput
from uavarm.host.link.session import Received
from uavarm.protocol.messages import JointState, Wrench, WrenchPreview


def _rx(msg: object, rx_us: int, host_t_us: float | None) -> Received:
    return Received(rx_us, 1, msg, 0, host_t_us)  # type: ignore[arg-type]


def _chunk(pid: int, start: int, count: int, total: int = 32, base: float = 0.0) -> WrenchPreview:
    force = [base + start + i // 3 for i in range(3 * count)] + [0.0] * (48 - 3 * count)
    return WrenchPreview(
        preview_id=pid,
        trajectory_id=4,
        t0_us=123,
        dt_us=10_000,
        total_samples=total,
        start_index=start,
        count=count,
        force_b_n=tuple(force),
        torque_b_nm=tuple(-f for f in force),
    )


def test_stale_by_wrench_sample_time_and_link() -> None:
    store = TelemetryStore(stale_us=50_000)
    fs = FlightStackInput()
    assert store.snapshot(1_000_000, True, fs).stale  # no wrench yet
    store.add(_rx(Wrench(), rx_us=1_000_000, host_t_us=995_000.0))
    snap = store.snapshot(1_040_000, True, fs)
    assert not snap.stale and snap.age_us == 45_000
    assert store.snapshot(1_045_001, True, fs).stale  # sample older than 50 ms
    assert store.snapshot(1_010_000, False, fs).stale  # link down
    store.add(_rx(JointState(), rx_us=1_100_000, host_t_us=None))  # no clock fit yet
    assert store.joint is not None and store.joint.t_us == 1_100_000.0
    store.reset()
    assert store.measured is None and store.snapshot(1_100_000, True, fs).stale


def test_preview_chunks_assemble_in_any_order() -> None:
    store = TelemetryStore()
    assert store.add(_rx(_chunk(7, 16, 16), 10, 5000.0)) is None
    p = store.add(_rx(_chunk(7, 0, 16), 11, 5000.0))
    assert p is not None and p.preview_id == 7 and p.trajectory_id == 4
    assert p.force_b_n.shape == (32, 3)
    np.testing.assert_array_equal(p.force_b_n[:, 0], np.arange(32))
    np.testing.assert_array_equal(p.torque_b_nm[:, 2], -np.arange(32))
    np.testing.assert_array_equal(p.t_us[:3], [5000.0, 15000.0, 25000.0])
    assert store.preview is p and store.bad_previews == 0


def test_lost_or_inconsistent_chunks_are_counted() -> None:
    store = TelemetryStore()
    store.add(_rx(_chunk(1, 0, 16), 1, 0.0))
    assert store.add(_rx(_chunk(2, 0, 16), 2, 0.0)) is None  # preview 1 never completed
    assert store.bad_previews == 1
    assert store.add(_rx(_chunk(2, 16, 16, total=40), 3, 0.0)) is None  # other size
    assert store.bad_previews == 2
    assert store.add(_rx(_chunk(3, 0, 0, total=0), 4, 0.0)) is None
    assert store.bad_previews == 3 and store.preview is None
    short = store.add(_rx(_chunk(4, 0, 8, total=8), 5, 0.0))
    assert short is not None and short.force_b_n.shape == (8, 3)
