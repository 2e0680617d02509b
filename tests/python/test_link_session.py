"""The link against a fake firmware speaking the real protocol on a pty, in real time."""

import itertools
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from fakepeer import FakeFirmware

from uavarm.host.link import (
    Link,
    LinkConfig,
    LinkDownError,
    LinkEvent,
    LinkState,
    Outcome,
    SchemaMismatchError,
    serial_opener,
)
from uavarm.host.link.commands import CommandResult
from uavarm.host.link.session import NO_SESSION_NOT_RUN, Received
from uavarm.host.link.transport import ByteTransport, TransportError
from uavarm.protocol.framing import Frame, StreamDecoder, encode_frame
from uavarm.protocol.messages import (
    SCHEMA_HASH,
    Ack,
    Direction,
    Heartbeat,
    Hello,
    HelloReply,
    JointState,
    Message,
    Nack,
    NackCode,
    ParamId,
    ParamValue,
    SetJointTarget,
    SetParam,
    Status,
    Stop,
    TimeSync,
    Torque,
    Wrench,
)

REPO = Path(__file__).resolve().parents[2]
NATIVE = REPO / ".pio" / "build" / "native" / "program"
needs_native = pytest.mark.skipif(
    not NATIVE.is_file()
    or NATIVE.stat().st_mtime < (REPO / "firmware/core/app/app_commands.cpp").stat().st_mtime,
    reason="native firmware not built, or older than its command handling (make native)",
)


def now_us() -> int:
    return time.monotonic_ns() // 1000


@dataclass
class Seen:
    events: list[LinkEvent] = field(default_factory=list)
    results: list[CommandResult] = field(default_factory=list)
    received: list[Received] = field(default_factory=list)

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]


def drive(link: Link, seen: Seen, until: Callable[[], bool], timeout_s: float = 3.0) -> float:
    """Poll in real time until ``until()``; returns the seconds it took."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        r = link.poll(now_us())
        seen.events += r.events
        seen.results += r.commands
        seen.received += r.received
        if until():
            return time.monotonic() - start
        link.wait_readable(0.002)
    raise AssertionError(f"condition not met in {timeout_s} s; events {seen.kinds()}")


@pytest.fixture
def fw(tmp_path: Path) -> Iterator[FakeFirmware]:
    with FakeFirmware(tmp_path, fw_start_us=(1 << 32) - 2_000_000) as peer:
        yield peer


@pytest.fixture
def link(fw: FakeFirmware) -> Iterator[Link]:
    lk = Link(serial_opener(str(fw.port_path)), LinkConfig(heartbeat_hz=20.0))
    yield lk
    lk.close()


def test_handshake_telemetry_and_time_mapping(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    assert link.firmware is not None and link.firmware.schema_hash == SCHEMA_HASH
    assert link.firmware.build_id == 0x0DDBA11 and link.firmware.target == "NATIVE"
    assert seen.kinds()[0] == "link_up"
    # Across the firmware's u32 clock wrap (2 s after its boot).
    drive(link, seen, lambda: sum(isinstance(r.message, Status) for r in seen.received) >= 14)
    joints = [r for r in seen.received if isinstance(r.message, JointState)]
    wrenches = [r for r in seen.received if isinstance(r.message, Wrench)]
    assert len(joints) > 150 and len(wrenches) > 150
    fw_times = [r.fw_t_us for r in joints]
    assert all(b > a for a, b in itertools.pairwise(fw_times))  # unwrapped
    assert fw_times[-1] > 1 << 32
    late = [r for r in joints if r.rx_us - joints[0].rx_us > 1_000_000]
    for r in late:
        assert r.host_t_us is not None
        # Stamped by the fake just before sending: mapped time is just before arrival.
        assert -2_000 <= r.rx_us - r.host_t_us <= 30_000
    stats = link.stats(now_us())
    assert stats.state == "up" and stats.rejected == 0
    assert stats.time_sync_samples >= 40 and stats.heartbeats >= 40
    assert stats.rtt is not None and stats.rtt.p50_us < 20_000
    assert stats.clock_drift_ppm is not None
    assert stats.clock_uncertainty_us is not None and stats.clock_uncertainty_us < 5_000


def test_schema_mismatch_is_refused_naming_both_hashes(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path, schema_hash=0xDEADBEEF) as fw:
        link = Link(serial_opener(str(fw.port_path)))
        deadline = time.monotonic() + 3.0
        with pytest.raises(SchemaMismatchError) as err:
            while time.monotonic() < deadline:
                link.poll(now_us())
                link.wait_readable(0.002)
        text = str(err.value)
        assert "0xDEADBEEF" in text and f"0x{SCHEMA_HASH:08X}" in text
        assert link.state is LinkState.REFUSED and link.refusal == text
        hellos = fw.hellos_seen
        # The refusal is also an event (for the flight log), delivered by the next poll.
        assert [e.kind for e in link.poll(now_us()).events] == ["refused"]
        for _ in range(20):  # refused for good: no reopen, no more HELLOs
            assert link.poll(now_us()).events == ()
            time.sleep(0.005)
        assert fw.hellos_seen == hellos
        with pytest.raises(LinkDownError):
            link.send_command(Torque(1), now_us())


def test_other_protocol_version_is_refused(tmp_path: Path) -> None:
    with FakeFirmware(tmp_path) as fw:
        fw.script.wire_version = 2
        link = Link(serial_opener(str(fw.port_path)))
        deadline = time.monotonic() + 3.0
        with pytest.raises(SchemaMismatchError, match="protocol version 2, this host speaks 1"):
            while time.monotonic() < deadline:
                link.poll(now_us())
                link.wait_readable(0.002)


def test_lost_ack_is_retried_with_the_same_sequence(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    fw.script.withhold_acks = 1
    seq = link.send_command(SetJointTarget((0.1, 3.0), 1.0, 0.0), now_us())
    drive(link, seen, lambda: bool(seen.results))
    (result,) = seen.results
    assert result.seq == seq and result.outcome is Outcome.ACKED and result.attempts >= 2
    assert [e.seq for e in fw.executed] == [seq]  # executed exactly once
    assert fw.duplicates == result.attempts - 1
    assert link.stats().retries == result.attempts - 1 and link.stats().acks == 1


def test_unanswered_command_times_out_after_bounded_retries(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    fw.script.ignore_commands = True
    link.send_command(Stop(0), now_us())
    drive(link, seen, lambda: bool(seen.results))
    (result,) = seen.results
    assert result.outcome is Outcome.TIMED_OUT and result.attempts == 4  # 1 + 3 retries
    assert result.rtt_us >= 4 * 50_000
    assert link.is_up and link.stats().command_timeouts == 1 and fw.executed == []


def test_nack_reports_its_code(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    fw.script.nack_next = NackCode.UNREACHABLE
    link.send_command(SetJointTarget((9.0, 9.0), 1.0, 0.0), now_us())
    drive(link, seen, lambda: bool(seen.results))
    (result,) = seen.results
    assert result.outcome is Outcome.NACKED and result.nack_code == NackCode.UNREACHABLE
    assert link.stats().nacks == 1 and link.stats().nack_codes == {"UNREACHABLE": 1}
    assert fw.executed == []


def test_reconnect_when_the_port_vanishes_and_the_firmware_reboots(
    fw: FakeFirmware, link: Link
) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    drive(link, seen, lambda: link.stats().time_sync_samples >= 5)
    before = link.stats()
    link.send_command(Torque(1), now_us())
    fw.script.ignore_commands = True  # the command is in flight when the port goes
    fw.reboot(new_port=True)
    fw.script.ignore_commands = False
    drive(link, seen, lambda: link.state is not LinkState.UP)
    took = drive(link, seen, lambda: link.is_up)
    assert took < 1.0
    after = link.stats()
    assert after.reconnects == 1 and after.reboots == 1 and after.link_downs == 1
    assert after.down_reasons == {"read_error": 1}
    assert after.frames_in >= before.frames_in and after.heartbeats >= before.heartbeats
    kinds = seen.kinds()
    assert kinds.index("link_down") < kinds.index("reboot") < len(kinds) - 1
    assert kinds[-1] == "link_up"
    assert [r.outcome for r in seen.results] == [Outcome.LINK_LOST]
    # Telemetry flows again with a fresh clock fit.
    drive(link, seen, lambda: link.stats().time_sync_samples >= after.time_sync_samples + 3)
    fit = link.clock_fit
    assert fit is not None
    assert abs(fit.to_host_us(fw.fw_time_us()) - now_us()) < 20_000


def test_firmware_reset_on_the_same_port(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    drive(link, seen, lambda: link.stats().time_sync_samples >= 5)
    fw.reboot(new_port=False)  # session gone, clock restarted, port stays
    drive(link, seen, lambda: link.state is not LinkState.UP)
    took = drive(link, seen, lambda: link.is_up)
    assert took < 1.0
    stats = link.stats()
    assert stats.reboots == 1 and stats.reconnects == 1
    assert "reboot" in seen.kinds()


def test_heartbeat_replies_stopping_triggers_a_new_handshake(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    fw.script.answer_heartbeats = False
    drive(link, seen, lambda: link.state is not LinkState.UP)
    fw.script.answer_heartbeats = True
    drive(link, seen, lambda: link.is_up)
    stats = link.stats()
    assert stats.down_reasons == {"heartbeat_replies": 1}
    assert stats.reboots == 0 and stats.reconnects == 1


def test_silent_firmware_is_dropped_and_reopened(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    fw.script.silent = True
    t0 = time.monotonic()
    drive(link, seen, lambda: link.state is not LinkState.UP)
    assert time.monotonic() - t0 < 1.0
    fw.script.silent = False
    took = drive(link, seen, lambda: link.is_up)
    assert took < 1.0
    assert link.stats().reconnects == 1


def test_line_noise_is_counted_and_survived(fw: FakeFirmware, link: Link) -> None:
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    fw.script.garbage = bytes([0x05, 0x11, 0x22, 0x00, 0x07, 0x00, 0xFF] * 3)
    # A resync is counted when the next intact frame arrives after the noise: wait for it.
    drive(link, seen, lambda: link.stats().rejected >= 3 and link.stats().resyncs >= 1)
    stats = link.stats()
    assert stats.state == "up" and stats.resyncs >= 1
    n = len(seen.received)
    drive(link, seen, lambda: len(seen.received) > n + 10)


def test_only_acknowledged_commands_can_be_sent(fw: FakeFirmware, link: Link) -> None:
    from uavarm.protocol.messages import Heartbeat

    with pytest.raises(LinkDownError):
        link.send_command(Torque(0), now_us())
    seen = Seen()
    drive(link, seen, lambda: link.is_up)
    with pytest.raises(ValueError, match="not an acknowledged command"):
        link.send_command(Heartbeat(0), now_us())


# ------------------------------------------------------------------ NO_SESSION (issue 20)


def _link_up_without_port() -> Link:
    """A Link that believes it is up, with no port: frames go nowhere, answers come by hand."""

    def no_port() -> ByteTransport:
        raise TransportError("no port in this test")

    lk = Link(no_port)
    lk._state = LinkState.UP
    return lk


@pytest.mark.parametrize(
    ("detail", "outcome"),
    [(NO_SESSION_NOT_RUN, Outcome.NACKED), (0, Outcome.LINK_LOST), (7, Outcome.LINK_LOST)],
)
def test_no_session_is_a_refusal_only_when_the_firmware_vouches_for_it(
    detail: int, outcome: Outcome
) -> None:
    """NO_SESSION_NOT_RUN: the firmware checked its record, the command did not run. Any other
    detail (a firmware restarted since, or one from before the check): it may have run."""
    lk = _link_up_without_port()
    stop = lk.send_command(Stop(0), 0)
    other = lk.send_command(Torque(1), 0)
    nack = Nack(nack_seq=stop, nack_msg_id=Stop.MSG_ID, code=NackCode.NO_SESSION, detail=detail)
    lk._handle(Frame(9, nack, 0), 10_000, [])
    results = {r.seq: r for r in lk._drain([]).commands}
    assert results[stop].outcome is outcome
    if outcome is Outcome.NACKED:
        assert results[stop].nack_code == NackCode.NO_SESSION
        assert lk.stats().nack_codes == {"NO_SESSION": 1}
    assert results[other].outcome is Outcome.LINK_LOST  # its fate is not known
    assert lk.state is LinkState.HANDSHAKING  # a new session either way


@needs_native
def test_native_firmware_retry_after_the_session_closed_and_a_new_command(tmp_path: Path) -> None:
    """The real firmware: a retry of a command that ran gets its recorded ACK after the
    heartbeat timeout closed the session, a new command NO_SESSION_NOT_RUN; after a HELLO the
    old sequence with the same bytes (a restarted host, by chance) runs."""
    proc = subprocess.Popen(
        [str(NATIVE), "--host-pty", "--host-link-symlink", str(tmp_path / "host-link"),
         "--params", str(tmp_path / "params.bin")],
        stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert proc.stdout is not None and proc.stdout.readline().startswith("HOST_PTY ")
    port = serial_opener(str(tmp_path / "host-link"))()
    decoder = StreamDecoder(accept=Direction.FW_TO_HOST)

    def send(message: Message, seq: int) -> None:
        port.write(b"\x00" + encode_frame(message, seq))

    def answers(n: int) -> list[Message]:
        """The next ``n`` answers (ACK, NACK, PARAM_VALUE, HELLO_REPLY), then 50 ms more."""
        out: list[Message] = []
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            out += [
                f.message for f in decoder.feed(port.read())
                if isinstance(f.message, Nack | Ack | ParamValue | HelloReply)
            ]  # fmt: skip
            if len(out) == n and end - time.monotonic() > 0.05:
                end = time.monotonic() + 0.05  # anything more would be counted too
            time.sleep(0.002)
        return out

    def command(message: Message, seq: int, n: int, heartbeat: bool = True) -> list[Message]:
        if heartbeat:  # keeps the session open
            send(Heartbeat(0), seq + 1000)
        send(message, seq)
        return answers(n)

    seven = SetParam(ParamId.STATUS_HZ, 7.0)
    try:
        send(Hello(SCHEMA_HASH, 0), 500)
        (reply,) = answers(1)
        assert isinstance(reply, HelloReply) and reply.result == 0
        assert [type(m) for m in command(seven, 501, 2)] == [ParamValue, Ack]  # ran
        assert [type(m) for m in command(SetParam(ParamId.STATUS_HZ, 9.0), 502, 2)] == [
            ParamValue, Ack
        ]  # fmt: skip
        time.sleep(0.4)  # no HEARTBEAT for longer than heartbeat_timeout_ms (250)

        # The retry of one that ran: its ACK, no second run (no PARAM_VALUE).
        assert command(seven, 501, 1, heartbeat=False) == [Ack(501, SetParam.MSG_ID)]
        # A new command: refused, and the firmware vouches that it did not run.
        assert command(SetParam(ParamId.STATUS_HZ, 4.0), 503, 1, heartbeat=False) == [
            Nack(503, SetParam.MSG_ID, NackCode.NO_SESSION, NO_SESSION_NOT_RUN)
        ]  # fmt: skip

        send(Hello(SCHEMA_HASH, 0), 40)  # a new host
        assert [type(m) for m in answers(1)] == [HelloReply]
        got = command(seven, 501, 2)  # the old sequence, the same bytes, by chance: it runs
        assert [type(m) for m in got] == [ParamValue, Ack]
        assert isinstance(got[0], ParamValue) and got[0].value == 7.0  # not the old answer
    finally:
        port.close()
        proc.terminate()
        proc.wait(timeout=10)


class _Wire:
    """A port that keeps what the link writes and returns what the test feeds it."""

    name = "wire"

    def __init__(self) -> None:
        self.written = bytearray()
        self.writes = 0
        self.incoming = bytearray()

    def read(self) -> bytes:
        data = bytes(self.incoming)
        self.incoming.clear()
        return data

    def write(self, data: bytes) -> None:
        self.written += data
        self.writes += 1

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        pass

    def sent(self) -> list[tuple[int, Message]]:
        """Every frame written so far, as (sequence, message)."""
        frames = StreamDecoder(accept=Direction.HOST_TO_FW).feed(bytes(self.written))
        return [(f.seq, f.message) for f in frames]


def test_a_lost_command_is_resent_when_a_later_one_is_answered() -> None:
    """The firmware answers in order: an ACK of the second command while the first has none
    resends the first in the same poll, long before its timeout; both end ACKED, each once."""
    wire = _Wire()
    lk = Link(lambda: wire, LinkConfig(command_timeout_us=50_000))
    lk._transport = wire
    lk._state = LinkState.UP
    first = lk.send_command(Torque(1), 0)
    second = lk.send_command(Stop(0), 0)
    third = lk.send_command(SetParam(ParamId.STATUS_HZ, 50.0), 0)
    # The first frame was damaged on the way (the firmware never took it); the second's ACK.
    wire.incoming += b"\x00" + encode_frame(Ack(second, Stop.MSG_ID), 1)
    r = lk.poll(1_000)  # 1 ms: far inside the 50 ms timeout
    assert [c.seq for c in r.commands] == [second]
    commands = [s for s, m in wire.sent() if not isinstance(m, Heartbeat)]
    assert commands == [first, second, third, first]  # the first again, the third not
    assert lk.stats().fast_resends == 1 and lk.stats().retries == 1
    wire.incoming += b"\x00" + encode_frame(Ack(third, SetParam.MSG_ID), 2)
    wire.incoming += b"\x00" + encode_frame(Ack(first, Torque.MSG_ID), 3)
    r = lk.poll(2_000)
    assert {c.seq: (c.outcome, c.attempts) for c in r.commands} == {
        third: (Outcome.ACKED, 1), first: (Outcome.ACKED, 2)
    }  # fmt: skip
    assert [s for s, m in wire.sent() if not isinstance(m, Heartbeat)].count(first) == 2
    assert lk.stats().command_timeouts == 0 and lk.stats().fast_resends == 1


def test_a_lost_ack_is_resent_when_a_heartbeat_after_it_is_answered() -> None:
    """A TIME_SYNC is an answer too: the HEARTBEAT it answers was written after the command,
    so the command's answer was lost; the resend gets the recorded ACK (the fake peer here)."""
    wire = _Wire()
    lk = Link(lambda: wire, LinkConfig(command_timeout_us=50_000))
    lk._transport = wire
    lk._state = LinkState.UP
    lk._next_heartbeat_us = 1 << 62
    cmd = lk.send_command(Torque(1), 0)
    lk._next_heartbeat_us = 500
    lk.poll(500)  # the HEARTBEAT goes out, after the command
    ((hb_seq, hb),) = [(s, m) for s, m in wire.sent() if isinstance(m, Heartbeat)]
    assert hb_seq != cmd
    wire.incoming += b"\x00" + encode_frame(TimeSync(hb_seq, hb.host_time_us, 100, 110), 7)
    r = lk.poll(1_000)
    assert r.commands == ()
    assert [s for s, _ in wire.sent()] == [cmd, hb_seq, cmd]
    wire.incoming += b"\x00" + encode_frame(Ack(cmd, Torque.MSG_ID), 8)
    (done,) = lk.poll(1_500).commands
    assert done.outcome is Outcome.ACKED and done.attempts == 2
