"""The serial link to the firmware: handshake, heartbeats, time sync, commands, reconnects.

:class:`Link` is driven by :meth:`Link.poll` with the current host time: no threads, so the
daemon's real-time loop and the simulator's lockstep both drive it. Each poll reads what has
arrived, decodes frames, answers the protocol (HELLO_REPLY, TIME_SYNC, ACK/NACK), sends due
heartbeats and retries, and notices a dead or reset peer:

- read or write errors, or the port vanishing: close, reopen every ``reopen_interval_us``;
- nothing received for ``silence_timeout_us``: close and reopen;
- no TIME_SYNC for ``heartbeat_reply_timeout_us`` while other frames arrive, a NACK
  NO_SESSION, or STATUS saying the session is closed: handshake again on the same port (a
  command NACKed NO_SESSION with :data:`NO_SESSION_NOT_RUN` ends refused, did not run; every
  other command in flight ends LINK_LOST, may have run);
- the firmware clock jumping (a reset), seen in HELLO_REPLY or TIME_SYNC: count a reboot,
  restart the clock fit, handshake again.

Counters survive every reconnect. A firmware built from another schema is refused for good
with :class:`SchemaMismatchError`.
"""

from __future__ import annotations

import contextlib
import enum
import os
import select
import time
from collections.abc import Iterator
from dataclasses import dataclass

from uavarm.host.link.commands import CommandResult, CommandTracker, Outcome
from uavarm.host.link.stats import LinkStats, RttWindow, add_decoder_stats
from uavarm.host.link.timesync import ClockFit, FirmwareClock, SyncSample, TimeSyncFilter
from uavarm.host.link.transport import ByteTransport, TransportError, TransportOpener
from uavarm.protocol.framing import Frame, StreamDecoder, encode_frame
from uavarm.protocol.messages import (
    PROTOCOL_VERSION,
    SCHEMA_HASH,
    Ack,
    Direction,
    FaultBit,
    Heartbeat,
    Hello,
    HelloReply,
    HelloResult,
    Log,
    LogLevel,
    Message,
    Nack,
    NackCode,
    Status,
    Target,
    TimeSync,
    WrenchPreview,
)

U32 = 1 << 32
_DELIMITER = b"\x00"
# Heartbeats per heartbeat-reply timeout at least: one answer may be lost without a link drop.
HEARTBEATS_PER_REPLY_TIMEOUT = 2
# NACK NO_SESSION's detail when the firmware vouches that the command never ran: it looked
# the frame up in the record of the session last open and the frame is not there, nor as
# old as an entry the record dropped (docs/protocol.md, *NO_SESSION*; the firmware's
# app::kNoSessionNotRun). Any other detail (0: a firmware that restarted since, or one from
# before the check) leaves it open whether an earlier copy ran.
NO_SESSION_NOT_RUN = 1
_COUNTERS = (
    "frames_out",
    "bytes_out",
    "ignored",
    "commands",
    "acks",
    "nacks",
    "timeouts",
    "lost",
    "heartbeats",
    "sync_samples",
    "handshakes",
    "reconnects",
    "link_downs",
    "reboots",
    "open_failures",
    "tx_dropped_closed",
)


class LinkError(Exception):
    """Base of the link's errors."""


class SchemaMismatchError(LinkError):
    """Host and firmware were built from different protocol schemas (or versions)."""


class LinkDownError(LinkError):
    """A command was sent while the link was not up."""


class LinkState(enum.Enum):
    """Where the link is."""

    DISCONNECTED = "disconnected"  # no port open; reopening
    HANDSHAKING = "handshaking"  # port open, HELLO sent
    UP = "up"  # session open: telemetry flows, commands allowed
    REFUSED = "refused"  # schema mismatch: stopped for good


@dataclass(frozen=True)
class LinkConfig:
    """Timing of the link (host µs)."""

    heartbeat_hz: float = 20.0
    command_timeout_us: int = 50_000
    command_retries: int = 3
    hello_interval_us: int = 100_000
    handshake_timeout_us: int = 400_000
    silence_timeout_us: int = 300_000
    heartbeat_reply_timeout_us: int = 250_000
    reopen_interval_us: int = 100_000
    clock_jump_us: int = 200_000  # firmware clock off its fit by more: the firmware restarted

    def __post_init__(self) -> None:
        if not 0.1 <= self.heartbeat_hz <= 1000.0:
            raise ValueError(f"heartbeat_hz must be within 0.1..1000, got {self.heartbeat_hz}")
        period_us = 1e6 / self.heartbeat_hz
        if HEARTBEATS_PER_REPLY_TIMEOUT * period_us > self.heartbeat_reply_timeout_us:
            raise ValueError(
                f"heartbeat_hz = {self.heartbeat_hz:g} (one every {period_us / 1000:g} ms) "
                f"is too slow for the link's heartbeat reply timeout of "
                f"{self.heartbeat_reply_timeout_us / 1000:g} ms: it would take the link down "
                f"between two heartbeats (at least {HEARTBEATS_PER_REPLY_TIMEOUT} per timeout)"
            )


@dataclass(frozen=True)
class LinkEvent:
    """Something worth a line in the flight log's events."""

    t_us: int
    kind: str  # link_up, link_down, reboot, refused, open_failed, fault, fw_log
    text: str


@dataclass(frozen=True)
class FirmwareInfo:
    """Who answered the last HELLO."""

    fw_version: tuple[int, int, int]
    build_id: int
    target: str
    schema_hash: int
    protocol_version: int
    max_frame_bytes: int
    reset_cause: int
    crash_pc: int
    crash_lr: int

    def describe(self) -> str:
        """One line for logs."""
        major, minor, patch = self.fw_version
        return (
            f"firmware {major}.{minor}.{patch} build {self.build_id:08x} on {self.target}, "
            f"schema 0x{self.schema_hash:08X}"
        )


@dataclass(frozen=True)
class Received:
    """One telemetry message, with its firmware timestamp mapped to host time."""

    rx_us: int  # host time the bytes were read
    seq: int
    message: Message
    fw_t_us: int | None  # the message's own firmware timestamp, unwrapped
    host_t_us: float | None  # fw_t_us on the host clock (None before any clock fit)


@dataclass(frozen=True)
class PollResult:
    """What one poll produced."""

    received: tuple[Received, ...]
    events: tuple[LinkEvent, ...]
    commands: tuple[CommandResult, ...]


def _raw_timestamp(msg: Message) -> int | None:
    if isinstance(msg, WrenchPreview):
        return msg.t0_us
    t = getattr(msg, "t_us", None)
    return int(t) if isinstance(t, int) else None


def printable(text: str) -> str:
    r"""Return ``text`` safe for a terminal and a log line: control characters escaped.

    C0 (0x00-0x1F, ESC among them), DEL and C1 (0x80-0x9F: CSI, OSC in 8-bit form) become
    ``\xNN``, so no escape sequence, carriage return or new line survives; a backslash is
    doubled so that an escape in the text cannot be mistaken for one of ours.
    """
    out = []
    for ch in text:
        code = ord(ch)
        if code < 0x20 or 0x7F <= code <= 0x9F:
            out.append(f"\\x{code:02x}")
        elif ch == "\\":
            out.append("\\\\")
        else:
            out.append(ch)
    return "".join(out)


def _enum_name(cls: type[enum.IntEnum], value: int | None) -> str:
    if value is None:
        return "none"
    try:
        return cls(value).name
    except ValueError:
        return str(value)


def _signed32(value: int) -> int:
    value %= U32
    return value - U32 if value >= U32 // 2 else value


class Link:
    """The firmware link over a reopenable byte transport.

    Parameters
    ----------
    opener
        Opens the port; called again for every reconnect (so ``--port auto`` finds a board
        that came back under another name). Raises TransportError when it cannot.
    config
        Timing.
    schema_hash
        The host's schema hash (tests pass another one to provoke a refusal).
    """

    def __init__(
        self,
        opener: TransportOpener,
        config: LinkConfig | None = None,
        schema_hash: int = SCHEMA_HASH,
    ) -> None:
        self._opener = opener
        self._cfg = config or LinkConfig()
        self._schema_hash = schema_hash
        self._heartbeat_period_us = round(1e6 / self._cfg.heartbeat_hz)
        self._state = LinkState.DISCONNECTED
        self._transport: ByteTransport | None = None
        self._decoder = StreamDecoder(accept=Direction.FW_TO_HOST)
        self._decoder_base: dict[str, int] = {}
        # A random first sequence: a firmware that outlived a host restart must not take our
        # first commands for duplicates of the previous session's.
        self._seq = int.from_bytes(os.urandom(2), "little")
        self._tracker = CommandTracker(self._cfg.command_timeout_us, self._cfg.command_retries)
        self._clock = FirmwareClock()
        self._sync = TimeSyncFilter()
        self._rtt = RttWindow()
        self._hello_tx: dict[int, int] = {}
        self._heartbeat_tx: dict[int, int] = {}
        self._firmware: FirmwareInfo | None = None
        self._last_status: Status | None = None
        self._last_fault_latched = 0
        self._ever_up = False
        self._handshake_start_us = 0
        self._last_hello_us = 0
        self._next_heartbeat_us = 0
        self._next_open_us = 0
        self._open_failed_reported = False
        self._last_open_error: TransportError | None = None
        self._last_rx_us: int | None = None
        self._last_time_sync_us = 0
        self._events: list[LinkEvent] = []
        self._results: list[CommandResult] = []
        self._refusal: str | None = None
        self._n: dict[str, int] = dict.fromkeys(_COUNTERS, 0)
        self._nack_codes: dict[str, int] = {}
        self._down_reasons: dict[str, int] = {}
        # Frames written while a batch is open (poll, batch()): sent in one write at its end.
        self._held: bytearray | None = None
        self._held_frames = 0

    # ------------------------------------------------------------------ public state
    @property
    def state(self) -> LinkState:
        """Current state."""
        return self._state

    @property
    def is_up(self) -> bool:
        """True while the session is open."""
        return self._state is LinkState.UP

    @property
    def firmware(self) -> FirmwareInfo | None:
        """The firmware of the last successful handshake."""
        return self._firmware

    @property
    def last_status(self) -> Status | None:
        """The last STATUS received."""
        return self._last_status

    @property
    def open_error(self) -> TransportError | None:
        """Why the last attempt to open the port failed (None once it opened).

        A :class:`~uavarm.host.link.transport.PortBusyError` means another process holds
        the port: a command that cannot wait (``uavarm monitor``, ``uavarm loopback``) says
        so and stops; the daemon keeps trying.
        """
        return self._last_open_error

    @property
    def refusal(self) -> str | None:
        """Why the link refused to operate, once it has."""
        return self._refusal

    @property
    def clock_fit(self) -> ClockFit | None:
        """Current firmware-to-host clock fit."""
        return self._sync.estimate()

    @property
    def port_name(self) -> str | None:
        """Name of the open port."""
        return self._transport.name if self._transport is not None else None

    def fw_to_host_us(self, fw_raw_us: int) -> float | None:
        """Map a raw (wrapping u32) firmware timestamp to host time; None without a fit."""
        fit = self._sync.estimate()
        return fit.to_host_us(self._clock.unwrap(fw_raw_us)) if fit is not None else None

    def host_to_fw_us(self, host_us: float) -> int | None:
        """Map a host time to the firmware clock as it goes on the wire (u32, wrapping).

        For commands that name a firmware time (PAYLOAD_EVENT ``AT_TIME``); None without a
        clock fit.
        """
        fit = self._sync.estimate()
        return round(fit.to_fw_us(host_us)) & 0xFFFFFFFF if fit is not None else None

    def stats(self, now_us: int | None = None) -> LinkStats:
        """Return a snapshot of every counter (kept across reconnects)."""
        dec = add_decoder_stats(self._decoder_base, self._decoder.stats)
        fit = self._sync.estimate()
        n = self._n
        tx_dropped = n["tx_dropped_closed"] + int(getattr(self._transport, "tx_dropped_bytes", 0))
        return LinkStats(
            state=self._state.value,
            port=self.port_name,
            frames_in=dec["frames_ok"],
            frames_out=n["frames_out"],
            bytes_in=dec["bytes_in"],
            bytes_out=n["bytes_out"],
            rejects={k: dec[k] for k in dec if k not in ("frames_ok", "resyncs", "bytes_in")},
            resyncs=dec["resyncs"],
            ignored_frames=n["ignored"],
            commands=n["commands"],
            retries=self._tracker.retries,
            fast_resends=self._tracker.fast_resends,
            acks=n["acks"],
            nacks=n["nacks"],
            nack_codes=dict(self._nack_codes),
            command_timeouts=n["timeouts"],
            commands_lost=n["lost"],
            late_answers=self._tracker.late_answers,
            heartbeats=n["heartbeats"],
            time_sync_samples=n["sync_samples"],
            time_sync_rejected=self._sync.rejected,
            handshakes=n["handshakes"],
            reconnects=n["reconnects"],
            link_downs=n["link_downs"],
            reboots=n["reboots"],
            open_failures=n["open_failures"],
            tx_dropped_bytes=tx_dropped,
            rtt=self._rtt.percentiles(),
            clock_offset_us=fit.offset_us if fit else None,
            clock_drift_ppm=fit.drift_ppm if fit else None,
            clock_uncertainty_us=fit.uncertainty_us if fit else None,
            last_rx_age_us=(
                now_us - self._last_rx_us
                if now_us is not None and self._last_rx_us is not None
                else None
            ),
            down_reasons=dict(self._down_reasons),
        )

    # ------------------------------------------------------------------ driving
    def poll(self, now_us: int) -> PollResult:
        """Do everything due at host time ``now_us``; never blocks.

        Raises
        ------
        SchemaMismatchError
            Once, when the firmware's schema hash or protocol version differs from ours.
        """
        received: list[Received] = []
        with self.batch(now_us):
            if self._state is LinkState.DISCONNECTED and now_us >= self._next_open_us:
                self._open(now_us)
            if self._transport is not None:
                self._read(now_us, received)
            if self._transport is not None:
                self._timers(now_us)
        return self._drain(received)

    @contextlib.contextmanager
    def batch(self, now_us: int) -> Iterator[None]:
        """Hold the frames written inside (commands, resends, heartbeats) for one write.

        A burst of commands then reaches the firmware in one piece: one write here, one
        wake-up and one loop pass there, instead of one each per frame. Nested batches join
        the outer one; frames held when the port closes are dropped with it.
        """
        if self._held is not None:
            yield
            return
        self._held = bytearray()
        self._held_frames = 0
        try:
            yield
        finally:
            data, frames = self._held, self._held_frames
            self._held = None
            if data and self._transport is not None:
                self._send_bytes(bytes(data), frames, now_us)

    def send_command(self, message: Message, now_us: int) -> int:
        """Send an acknowledged command; returns its sequence number.

        The outcome arrives in a later :attr:`PollResult.commands`. Retries reuse the
        sequence; after a link loss the command ends as ``LINK_LOST`` and is not resent.

        Raises
        ------
        LinkDownError
            When the link is not up.
        ValueError
            For a message that is not an acknowledged host-to-firmware command.
        """
        if message.DIRECTION is not Direction.HOST_TO_FW or message.REPLY != "ACK":
            raise ValueError(f"{message.NAME} is not an acknowledged command")
        if self._state is not LinkState.UP:
            raise LinkDownError(f"cannot send {message.NAME}: link is {self._state.value}")
        seq = self._next_seq()
        frame = encode_frame(message, seq)
        self._tracker.add(seq, message.MSG_ID, message.NAME, frame, now_us)
        self._n["commands"] += 1
        self._write(frame, now_us)
        return seq

    def wait_readable(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` until bytes can be read; True if they can.

        Lets a real-time loop sleep until telemetry arrives (so arrival times are precise)
        instead of polling on a fixed grid. Without a descriptor it just sleeps.
        """
        if timeout_s <= 0.0:
            return False
        fd = self._transport.fileno() if self._transport is not None else None
        if fd is None:
            time.sleep(min(timeout_s, 0.001))
            return False
        try:
            ready, _, _ = select.select([fd], [], [], timeout_s)
        except (OSError, ValueError):
            return True  # let the next read report what is wrong
        return bool(ready)

    def close(self) -> None:
        """Close the port (the link stays closed)."""
        self._close_transport()
        if self._state is not LinkState.REFUSED:
            self._state = LinkState.DISCONNECTED
        self._next_open_us = 1 << 62

    # ------------------------------------------------------------------ internals
    def _drain(self, received: list[Received]) -> PollResult:
        out = PollResult(tuple(received), tuple(self._events), tuple(self._results))
        self._events.clear()
        self._results.clear()
        return out

    def _event(self, now_us: int, kind: str, text: str) -> None:
        self._events.append(LinkEvent(now_us, kind, text))

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq

    def _open(self, now_us: int) -> None:
        try:
            self._transport = self._opener()
        except TransportError as exc:
            self._last_open_error = exc
            self._n["open_failures"] += 1
            self._next_open_us = now_us + self._cfg.reopen_interval_us
            if not self._open_failed_reported:
                self._event(now_us, "open_failed", str(exc))
                self._open_failed_reported = True
            return
        self._open_failed_reported = False
        self._last_open_error = None
        self._decoder = StreamDecoder(accept=Direction.FW_TO_HOST)
        self._last_rx_us = None
        self._start_handshake(now_us)

    def _start_handshake(self, now_us: int) -> None:
        self._state = LinkState.HANDSHAKING
        self._handshake_start_us = now_us
        self._hello_tx.clear()
        self._heartbeat_tx.clear()
        self._send_hello(now_us)

    def _send_hello(self, now_us: int) -> None:
        seq = self._next_seq()
        self._hello_tx[seq] = now_us
        self._last_hello_us = now_us
        self._write(encode_frame(Hello(self._schema_hash, now_us % U32), seq), now_us)

    def _write(self, frame: bytes, now_us: int) -> None:
        if self._transport is None:
            return
        # A 0x00 first closes whatever came before (line noise, half a frame from before a
        # reset) so it cannot merge into this frame; the decoders skip an empty segment.
        data = _DELIMITER + frame
        if self._held is not None:
            self._held += data
            self._held_frames += 1
            return
        self._send_bytes(data, 1, now_us)

    def _send_bytes(self, data: bytes, frames: int, now_us: int) -> None:
        assert self._transport is not None
        try:
            self._transport.write(data)
        except TransportError as exc:
            self._down(now_us, "write_error", str(exc), close=True)
            return
        self._n["frames_out"] += frames
        self._n["bytes_out"] += len(data)

    def _close_transport(self) -> None:
        if self._transport is None:
            return
        self._n["tx_dropped_closed"] += int(getattr(self._transport, "tx_dropped_bytes", 0))
        if self._held is not None:  # frames of a batch still open: gone with the port
            self._held.clear()
            self._held_frames = 0
        self._transport.close()
        self._transport = None
        self._decoder_base = add_decoder_stats(self._decoder_base, self._decoder.stats)
        self._decoder = StreamDecoder(accept=Direction.FW_TO_HOST)

    def _down(self, now_us: int, reason: str, text: str, close: bool) -> None:
        """Leave UP (or a failed handshake); close the port or handshake again on it."""
        if self._state is LinkState.UP:
            self._n["link_downs"] += 1
            self._down_reasons[reason] = self._down_reasons.get(reason, 0) + 1
            self._event(now_us, "link_down", f"{reason}: {text}")
        lost = self._tracker.drop_all(now_us)
        self._n["lost"] += len(lost)
        self._results.extend(lost)
        if close:
            self._close_transport()
            self._state = LinkState.DISCONNECTED
            self._next_open_us = now_us  # first reopen attempt right away
        else:
            self._start_handshake(now_us)

    def _refuse(self, now_us: int, text: str) -> None:
        self._refusal = text
        self._event(now_us, "refused", text)
        self._tracker.drop_all(now_us)
        self._close_transport()
        self._state = LinkState.REFUSED
        raise SchemaMismatchError(text)

    def _read(self, now_us: int, received: list[Received]) -> None:
        assert self._transport is not None
        try:
            data = self._transport.read()
        except TransportError as exc:
            self._down(now_us, "read_error", str(exc), close=True)
            return
        if not data:
            return
        before = self._decoder.stats.wrong_version
        frames = self._decoder.feed(data)
        if frames:
            self._last_rx_us = now_us
        for frame in frames:
            self._handle(frame, now_us, received)
            if self._transport is None:
                return
        stats = self._decoder.stats
        if self._state is LinkState.HANDSHAKING and stats.wrong_version > before:
            self._refuse(
                now_us,
                f"firmware on {self.port_name} speaks protocol version "
                f"{stats.last_wrong_version}, this host speaks {PROTOCOL_VERSION}: "
                "update the host or flash a matching firmware",
            )

    def _timers(self, now_us: int) -> None:
        cfg = self._cfg
        if self._state is LinkState.HANDSHAKING:
            if now_us - self._handshake_start_us >= cfg.handshake_timeout_us:
                self._down(now_us, "handshake_timeout", "no HELLO_REPLY", close=True)
                return
            if now_us - self._last_hello_us >= cfg.hello_interval_us:
                self._send_hello(now_us)
            return
        if self._state is not LinkState.UP:
            return
        last_rx = self._last_rx_us if self._last_rx_us is not None else self._handshake_start_us
        if now_us - last_rx >= cfg.silence_timeout_us:
            self._down(now_us, "silence", f"nothing received for {now_us - last_rx} us", True)
            return
        if now_us - self._last_time_sync_us >= cfg.heartbeat_reply_timeout_us:
            self._down(now_us, "heartbeat_replies", "no TIME_SYNC answers", close=False)
            return
        if now_us >= self._next_heartbeat_us:
            self._send_heartbeat(now_us)
        resend, failed = self._tracker.due(now_us, self._seq)
        for r in resend:
            self._write(r.frame, now_us)
        self._n["timeouts"] += len(failed)
        self._results.extend(failed)

    def _send_heartbeat(self, now_us: int) -> None:
        seq = self._next_seq()
        if len(self._heartbeat_tx) > 64:  # answers that never came: forget the oldest
            for old in sorted(self._heartbeat_tx, key=self._heartbeat_tx.__getitem__)[:32]:
                del self._heartbeat_tx[old]
        self._heartbeat_tx[seq] = now_us
        self._n["heartbeats"] += 1
        # Stay on the grid; after a stall, restart it instead of sending a burst.
        self._next_heartbeat_us += self._heartbeat_period_us
        if self._next_heartbeat_us <= now_us:
            self._next_heartbeat_us = now_us + self._heartbeat_period_us
        self._write(encode_frame(Heartbeat(now_us % U32), seq), now_us)

    def _handle(self, frame: Frame, now_us: int, received: list[Received]) -> None:
        msg = frame.message
        if isinstance(msg, HelloReply):
            if msg.hello_seq in self._hello_tx and self._state is LinkState.HANDSHAKING:
                self._on_hello_reply(msg, now_us)
            else:
                self._n["ignored"] += 1
            return
        if self._state is not LinkState.UP:
            self._n["ignored"] += 1  # nothing but HELLO_REPLY means anything before the session
            return
        if isinstance(msg, TimeSync):
            self._on_time_sync(msg, now_us)
        elif isinstance(msg, Ack):
            self._on_answer(msg.ack_seq, msg.ack_msg_id, now_us, None, None)
        elif isinstance(msg, Nack):
            if msg.code == NackCode.NO_SESSION:
                # The firmware's session closed (its heartbeat timeout) since the command was
                # first sent. A retry of a copy that ran gets that copy's ACK or NACK instead,
                # so with NO_SESSION_NOT_RUN the firmware vouches that the command did not
                # run: NACKED. Without it an earlier copy may have run with its ACK lost
                # (the firmware restarted since, or predates the check): LINK_LOST with every
                # other command in flight, never NACKED.
                if msg.detail == NO_SESSION_NOT_RUN:
                    self._on_answer(
                        msg.nack_seq, msg.nack_msg_id, now_us, msg.code, msg.detail, False
                    )
                self._down(now_us, "no_session", "firmware answered NO_SESSION", close=False)
                return
            self._on_answer(msg.nack_seq, msg.nack_msg_id, now_us, msg.code, msg.detail)
        else:
            raw = _raw_timestamp(msg)
            fw = self._clock.unwrap(raw) if raw is not None else None
            fit = self._sync.estimate()
            host = fit.to_host_us(fw) if fit is not None and fw is not None else None
            received.append(Received(now_us, frame.seq, msg, fw, host))
            if isinstance(msg, Status):
                self._on_status(msg, now_us)
            elif isinstance(msg, Log):
                level = _enum_name(LogLevel, msg.level)
                # The firmware's text goes to a terminal and the log: nothing it holds may
                # move the cursor, recolour, retitle or fake a line there.
                text = printable(msg.text[: msg.text_len].decode("ascii", "replace"))
                more = f" ({msg.suppressed} suppressed)" if msg.suppressed else ""
                self._event(now_us, "fw_log", f"{level}: {text}{more}")

    def _on_answer(
        self,
        seq: int,
        msg_id: int,
        now_us: int,
        code: int | None,
        detail: int | None,
        resend: bool = True,
    ) -> None:
        result = self._tracker.answer(seq, msg_id, now_us, code, detail)
        if result is None:
            return
        if resend:  # not when the session is closing: every other command ends LINK_LOST
            self._resend_passed(seq, now_us)
        self._rtt.add(result.rtt_us)
        if result.outcome is Outcome.ACKED:
            self._n["acks"] += 1
        else:
            self._n["nacks"] += 1
            name = _enum_name(NackCode, code)
            self._nack_codes[name] = self._nack_codes.get(name, 0) + 1
        self._results.append(result)

    def _resend_passed(self, answered_seq: int, now_us: int) -> None:
        """Resend at once the copies the firmware's answer to ``answered_seq`` shows lost.

        It answers frames in the order they were written (CommandTracker.passed), so a
        command written before ``answered_seq`` and still unanswered lost its frame or its
        answer: no need to wait for its timeout.
        """
        for r in self._tracker.passed(answered_seq, self._seq, now_us):
            self._write(r.frame, now_us)

    def _on_hello_reply(self, msg: HelloReply, now_us: int) -> None:
        if (
            msg.result != HelloResult.OK
            or msg.schema_hash != self._schema_hash
            or msg.protocol_version != PROTOCOL_VERSION
        ):
            self._refuse(
                now_us,
                f"schema mismatch on {self.port_name}: firmware schema hash "
                f"0x{msg.schema_hash:08X} (protocol {msg.protocol_version}), host schema hash "
                f"0x{self._schema_hash:08X} (protocol {PROTOCOL_VERSION}). Host and firmware "
                "were built from different protocol/schema.toml: flash a firmware built from "
                "this checkout (or run the matching host)",
            )
        info = FirmwareInfo(
            fw_version=(msg.fw_version[0], msg.fw_version[1], msg.fw_version[2]),
            build_id=msg.build_id,
            target=_enum_name(Target, msg.target),
            schema_hash=msg.schema_hash,
            protocol_version=msg.protocol_version,
            max_frame_bytes=msg.max_frame_bytes,
            reset_cause=msg.reset_cause,
            crash_pc=msg.crash_pc,
            crash_lr=msg.crash_lr,
        )
        if self._looks_rebooted(msg.fw_time_us, now_us, info):
            self._on_reboot(now_us, info)
        t1 = self._hello_tx[msg.hello_seq]
        t2 = self._clock.unwrap(msg.fw_time_us)
        if self._sync.add(SyncSample(t1, t2, t2, now_us)):
            self._n["sync_samples"] += 1
        self._rtt.add(now_us - t1)
        self._firmware = info
        self._state = LinkState.UP
        self._n["handshakes"] += 1
        if self._ever_up:
            self._n["reconnects"] += 1
        self._ever_up = True
        self._last_time_sync_us = now_us
        self._next_heartbeat_us = now_us
        self._event(now_us, "link_up", f"{info.describe()} on {self.port_name}")

    def _looks_rebooted(self, fw_raw_us: int, now_us: int, info: FirmwareInfo) -> bool:
        old = self._firmware
        if old is None:
            return False
        if old.build_id != info.build_id:
            return True  # another firmware answered: it was flashed, so it restarted
        fit = self._sync.estimate()
        if fit is None:
            return False
        expected = round(fit.to_fw_us(now_us))
        return abs(_signed32(fw_raw_us - expected)) > self._cfg.clock_jump_us

    def _on_reboot(self, now_us: int, info: FirmwareInfo) -> None:
        self._n["reboots"] += 1
        self._last_status = None  # its counters restarted: not comparable any more
        self._clock.reset()
        self._sync.reset()
        self._last_fault_latched = 0
        crash = (
            f", crash pc 0x{info.crash_pc:08x} lr 0x{info.crash_lr:08x}" if info.crash_pc else ""
        )
        self._event(now_us, "reboot", f"firmware restarted (reset cause {info.reset_cause}{crash})")

    def _on_time_sync(self, msg: TimeSync, now_us: int) -> None:
        t1 = self._heartbeat_tx.pop(msg.heartbeat_seq, None)
        if t1 is None or t1 % U32 != msg.host_time_us:
            self._n["ignored"] += 1
            return
        self._last_time_sync_us = now_us
        fit = self._sync.estimate()
        if fit is not None:
            expected = round(fit.to_fw_us(0.5 * (t1 + now_us)))
            if abs(_signed32(msg.fw_rx_us - expected)) > self._cfg.clock_jump_us:
                # The firmware restarted without the port noticing: a new session is needed.
                self._clock.reset()
                self._sync.reset()
                self._last_status = None
                self._n["reboots"] += 1
                self._event(now_us, "reboot", "firmware clock restarted (seen in TIME_SYNC)")
                self._down(now_us, "reboot", "firmware clock restarted", close=False)
                return
        self._resend_passed(msg.heartbeat_seq, now_us)
        t2 = self._clock.unwrap(msg.fw_rx_us)
        t3 = self._clock.unwrap(msg.fw_tx_us)
        if self._sync.add(SyncSample(t1, t2, t3, now_us)):
            self._n["sync_samples"] += 1
        self._rtt.add(now_us - t1)

    def _on_status(self, msg: Status, now_us: int) -> None:
        last = self._last_status
        self._last_status = msg
        if last is not None and (msg.loop_count < last.loop_count or msg.uptime_s < last.uptime_s):
            # A restart the clock did not show (the native build keeps the host's monotonic
            # clock across restarts): its counters since boot went back.
            self._n["reboots"] += 1
            self._last_fault_latched = 0
            self._event(
                now_us,
                "reboot",
                f"firmware restarted (uptime {last.uptime_s} s -> {msg.uptime_s} s, "
                f"loop count {last.loop_count} -> {msg.loop_count})",
            )
        if msg.fault_latched != self._last_fault_latched:
            names = [b.name or hex(b.value) for b in FaultBit if msg.fault_latched & b.value]
            self._event(now_us, "fault", "latched: " + (", ".join(names) if names else "none"))
            self._last_fault_latched = msg.fault_latched
        if not msg.session_open:
            self._down(now_us, "no_session", "STATUS says the session is closed", close=False)
