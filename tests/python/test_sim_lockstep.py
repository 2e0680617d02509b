"""Lockstep lookahead: the bus outlook is what the bus then delivers, and a whole-stack flight
with lookahead gives bit-identical results with far fewer round trips than without."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from uavarm.sim.scenario.config import load_scenario
from uavarm.sim.servos import control_table as ct
from uavarm.sim.servos import protocol2 as p2
from uavarm.sim.servos.bus import ServoBus
from uavarm.sim.servos.servo import VirtualXL320
from uavarm.sim.wholestack import flight as flight_mod
from uavarm.sim.wholestack.stack import LockstepStack

REPO = Path(__file__).resolve().parents[2]
PROGRAM = REPO / ".pio" / "build" / "native" / "program"


def _sync_read(ids: bytes) -> bytes:
    params = ct.ADDR_PRESENT_POSITION.to_bytes(2, "little") + (2).to_bytes(2, "little") + ids
    return p2.build_packet(p2.BROADCAST_ID, p2.INST_SYNC_READ, params)


def test_outlook_stops_at_a_packet_the_servos_have_not_had() -> None:
    bus = ServoBus([VirtualXL320(1), VirtualXL320(2)])
    end = bus.write(_sync_read(b"\x01\x02"), 1000)
    view = bus.outlook(1000, 1_000_000, 512)
    # The packet is executed when its last byte is in: nothing is decided beyond its first.
    assert view.horizon_us == 1010
    assert view.times_us == ()
    assert view.data == b""
    assert view.quiet_us is None
    assert bus.read_until(end) == b""


def test_outlook_lists_the_replies_read_until_then_returns() -> None:
    bus = ServoBus([VirtualXL320(1), VirtualXL320(2)])
    end = bus.write(_sync_read(b"\x02\x01"), 0)
    assert bus.read_until(end) == b""  # executed now: both replies are scheduled
    before = bus.outlook(end, 1_000_000, 512)
    view = bus.outlook(end, 1_000_000, 512)
    assert view == before  # looking changes nothing
    assert view.horizon_us == 1_000_000
    assert len(view.times_us) == len(view.data) == 2 * 13  # two statuses with 2 data bytes
    # Read in odd pieces: the same bytes at the same times.
    got = []
    for t in range(end, view.times_us[-1] + 1, 37):
        got += bus.read_timed_until(t)
    got += bus.read_timed_until(view.times_us[-1])
    assert tuple(b.t_us for b in got) == view.times_us
    assert bytes(b.value for b in got) == view.data
    assert view.quiet_us == view.times_us[-1]


def test_outlook_cuts_the_horizon_at_its_byte_limit() -> None:
    bus = ServoBus([VirtualXL320(1)])
    end = bus.write(p2.build_packet(1, p2.INST_PING), 0)
    bus.read_until(end)
    view = bus.outlook(end, 1_000_000, 5)
    assert len(view.data) == 5
    timed = bus.read_timed_until(1_000_000)
    assert view.horizon_us == timed[5].t_us
    assert view.times_us == tuple(b.t_us for b in timed[:5])
    assert view.data == bytes(b.value for b in timed[:5])


@pytest.mark.skipif(not PROGRAM.is_file(), reason="native firmware not built (make native)")
def test_lookahead_flight_is_bit_identical_with_fewer_round_trips(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    scenario = load_scenario(REPO / "configs" / "thesis_x_swing.toml")
    stacks: dict[bool, LockstepStack] = {}

    def run(lookahead: bool) -> dict[str, np.ndarray]:
        def make(*args: object) -> LockstepStack:
            stack = LockstepStack(*args, lookahead=lookahead)  # type: ignore[arg-type]
            stacks[lookahead] = stack
            return stack

        monkeypatch.setattr(flight_mod, "LockstepStack", functools.partial(make))
        return flight_mod.fly(scenario, duration_s=2.5, seed=4).series

    fast, slow = run(True), run(False)
    assert fast.keys() == slow.keys()
    for name in fast:
        assert np.array_equal(fast[name], slow[name], equal_nan=True), name
    with_la, without = stacks[True].stats, stacks[False].stats
    assert with_la.firmware_wakeups == without.firmware_wakeups
    assert with_la.bus_tx_bytes == without.bus_tx_bytes
    assert with_la.bus_rx_bytes == without.bus_rx_bytes
    assert without.wakeups == without.firmware_wakeups - 1  # boot runs before the first one
    assert with_la.wakeups < without.wakeups / 4
