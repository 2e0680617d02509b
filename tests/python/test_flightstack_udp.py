import math
import socket
import struct
import time
from collections.abc import Iterator

import pytest

from uavarm.host.cycle import AttitudeSetpoint, CorrectionFlags, UavStateEstimate
from uavarm.host.flightstack import (
    CorrectionOutput,
    FlightStackSpecError,
    UdpFlightStack,
    open_flight_stack,
    parse_udp_spec,
    wire,
)

STATE = UavStateEstimate(
    5, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3), 0.01, 0.02, 3.0, (1.5, 2.5, 3.5), -3.0, (0, 0, 0), seq=9
)


@pytest.fixture
def stack() -> Iterator[UdpFlightStack]:
    s = open_flight_stack("udp://127.0.0.1:0")
    assert isinstance(s, UdpFlightStack)
    yield s
    s.close()


@pytest.fixture
def shim() -> Iterator[socket.socket]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    yield s
    s.close()


def _poll_until(stack: UdpFlightStack, now_us: int, done: object) -> None:
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        inp = stack.poll(now_us)
        if callable(done) and done(inp):
            return
        time.sleep(0.001)
    raise AssertionError("datagram did not arrive")


def test_setpoint_and_state_in_correction_out(stack: UdpFlightStack, shim: socket.socket) -> None:
    sp = AttitudeSetpoint(1000, 0.05, -0.02, 3.1, 14.7, seq=41)
    shim.sendto(wire.encode_setpoint(sp), stack.address)
    shim.sendto(wire.encode_state(STATE), stack.address)
    _poll_until(stack, 777, lambda i: i.setpoint is not None and i.state is not None)
    inp = stack.poll(778)
    assert inp.setpoint == sp and inp.setpoint_rx_us == 777
    assert inp.state == STATE
    corrected = AttitudeSetpoint(1000, 0.06, -0.02, -3.1, 14.7, seq=41)
    out = CorrectionOutput(
        2000, 0.01, 0.0, 0.2, (0.0, 0.1, 0.0), 2.65, CorrectionFlags.ACTIVE, corrected
    )
    stack.publish(out)
    data, _ = shim.recvfrom(2048)  # sent back to the last sender
    assert len(data) == 116
    back = wire.decode(data)
    assert isinstance(back, CorrectionOutput)
    assert back.flags == CorrectionFlags.ACTIVE | CorrectionFlags.CORRECTED_VALID
    assert back.corrected is not None and back.corrected.seq == 41
    assert back.corrected.yaw_rad == -3.1 and back.mass_kg == 2.65
    assert back.offset_w_m == (0.0, 0.1, 0.0)
    assert stack.stats.inputs == 2 and stack.stats.outputs == 1


def test_fixed_reply_address(shim: socket.socket) -> None:
    port = shim.getsockname()[1]
    stack = open_flight_stack(f"udp://127.0.0.1:0?reply=127.0.0.1:{port}")
    try:
        stack.publish(
            CorrectionOutput(1, 0, 0, 0, (0, 0, 0), math.nan, CorrectionFlags.STALE, None)
        )
        back = wire.decode(shim.recvfrom(2048)[0])
        assert isinstance(back, CorrectionOutput)
        assert back.flags == CorrectionFlags.STALE and back.corrected is None
        assert math.isnan(back.mass_kg)
    finally:
        stack.close()


def test_no_peer_yet_sends_nothing(stack: UdpFlightStack) -> None:
    stack.publish(CorrectionOutput(1, 0, 0, 0, (0, 0, 0), 1.0, CorrectionFlags.NONE))
    assert stack.stats.outputs == 0


def test_bad_datagrams_are_counted_not_acted_on(stack: UdpFlightStack, shim: socket.socket) -> None:
    good = wire.encode_setpoint(AttitudeSetpoint(1, 0, 0, 0, 10, 1))
    bad = [
        b"abc",
        b"XXXX" + good[4:],
        good[:4] + bytes([2]) + good[5:],
        good[:5] + bytes([99]) + good[6:],
        good + b"\x00",
        wire.encode_correction(
            CorrectionOutput(1, 0, 0, 0, (0, 0, 0), 1.0, CorrectionFlags.NONE), seq=1
        ),
    ]
    for d in bad:
        shim.sendto(d, stack.address)
    shim.sendto(good, stack.address)
    _poll_until(stack, 1, lambda i: i.setpoint is not None)
    assert stack.stats.rejects == {
        "short": 1, "magic": 1, "no_key": 1, "type": 1, "length": 1, "direction": 1,
    }  # fmt: skip
    assert stack.stats.inputs == 1


def test_latest_wins(stack: UdpFlightStack, shim: socket.socket) -> None:
    for i in range(20):
        shim.sendto(wire.encode_setpoint(AttitudeSetpoint(i, 0, 0, 0, 10, i)), stack.address)
    _poll_until(stack, 1, lambda i: i.setpoint is not None and i.setpoint.seq == 19)


def test_header_layout_is_the_documented_one() -> None:
    d = wire.encode_setpoint(AttitudeSetpoint(-5, 0.5, 0.25, 0.125, 9.81, seq=0x01020304))
    assert d[:4] == b"UAFS" and d[4] == 1 and d[5] == 1 and d[6:8] == b"\x00\x00"
    assert d[8:12] == bytes([4, 3, 2, 1])
    assert struct.unpack("<q", d[12:20])[0] == -5
    assert struct.unpack("<4d", d[20:]) == (0.5, 0.25, 0.125, 9.81)
    assert len(wire.encode_state(STATE)) == 148


def test_spec_errors() -> None:
    with pytest.raises(FlightStackSpecError, match="unknown flight stack"):
        open_flight_stack("tcp://x:1")
    with pytest.raises(FlightStackSpecError, match="HOST:PORT"):
        parse_udp_spec("udp://127.0.0.1")
    with pytest.raises(FlightStackSpecError, match="unknown option"):
        parse_udp_spec("udp://127.0.0.1:5?foo=1")
    assert parse_udp_spec("udp://:5").bind == ("127.0.0.1", 5)


def test_port_in_use_is_a_clear_error(stack: UdpFlightStack) -> None:
    host, port = stack.address
    with pytest.raises(FlightStackSpecError, match="cannot bind UDP"):
        open_flight_stack(f"udp://{host}:{port}")


def test_replay_window_takes_each_datagram_once_and_nothing_from_long_ago() -> None:
    from uavarm.host.flightstack.guard import ReplayWindow

    w = ReplayWindow(span_us=1_000_000)
    assert w.accept(5_000_000, 1) and w.accept(5_010_000, 2)
    assert not w.accept(5_000_000, 1)  # the same datagram again
    assert w.accept(4_500_000, 9)  # reordered, within the span, new
    assert not w.accept(4_500_000, 9)
    assert not w.accept(3_000_000, 3)  # older than the span: cannot be told from a replay
    assert w.accept(5_010_000, 3)  # same microsecond, another sequence number


def test_peer_filter_hears_one_peer_and_a_new_one_after_silence() -> None:
    from uavarm.host.flightstack.guard import PeerFilter

    f = PeerFilter(idle_us=1_000_000)
    a, b = ("127.0.0.1", 1000), ("127.0.0.1", 2000)
    assert f.accept(a, 0) and f.taken == a
    f.taken = None
    assert not f.accept(b, 500_000) and f.accept(a, 900_000)
    assert f.accept(b, 2_000_000) and f.peer == b  # a was silent for over 1 s
    pinned = PeerFilter(peer=a)
    assert not pinned.accept(b, 0) and not pinned.accept(b, 10**9) and pinned.accept(a, 10**9)


def test_a_key_shorter_than_16_bytes_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from uavarm.host.flightstack.guard import GuardError, load_key

    p = tmp_path / "k"
    p.write_text("00" * 8)
    p.chmod(0o600)
    with pytest.raises(GuardError, match="at least 16"):
        load_key(p)
    p.write_text("ab" * 32)
    assert load_key(p) == b"\xab" * 32
