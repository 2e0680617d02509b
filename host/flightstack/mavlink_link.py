"""The MAVLink adapter's links: sockets and serial ports, and pymavlink's codec on them.

Every byte of MAVLink framing (MAVLink 2 frames, CRC extra, signing) is pymavlink's: the
generated ``ardupilotmega`` dialect (a superset of ``common``, so both PX4 and ArduPilot
messages decode; a message it does not know arrives as ``MAVLink_unknown`` with its bytes and
is forwarded as it came). This module only moves bytes:

- ``udpin`` binds HOST:PORT (the loopback unless allowed) and hears one peer, the first that
  sends (:class:`~uavarm.host.flightstack.guard.PeerFilter`); pymavlink's own ``udpin``
  answers whoever sent last, which would let any process on the computer take the link;
- ``udpout`` sends to HOST:PORT from an ephemeral port and hears only that address;
- ``tcp`` connects (non-blocking), ``serial`` opens the device with pyserial (non-blocking).

:class:`MavCodec` wraps one pymavlink ``MAVLink`` object: parsing (robust: garbage comes back
as bad data and is counted), encoding with the daemon's ids, MAVLink 2 signing with a 32-byte
key (pymavlink checks incoming signatures and their timestamps, which are its replay counter),
and re-signing forwarded messages with their own source ids.
"""

from __future__ import annotations

import errno
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from uavarm.host.flightstack.guard import (
    Address,
    GuardError,
    PeerFilter,
    check_bind_address,
    is_loopback,
    load_key,
)
from uavarm.host.flightstack.mavlink_spec import Endpoint, MavlinkSpecError

MAVLINK_KEY_BYTES = 32  # MAVLink 2 signing's secret key
MAX_READS_PER_POLL = 256  # datagrams or reads per poll: bounds one cycle under a flood
# pymavlink's signing timestamps count 10 µs units since 2015-01-01.
SIGNING_EPOCH_S = 1420070400

MavMessage = Any  # a pymavlink message object (the library is untyped)


class LinkError(OSError):
    """A link that cannot be opened or has gone (the message names it)."""


class Transport(Protocol):
    """Bytes to and from one peer, non-blocking."""

    name: str

    def read(self, now_us: int) -> list[bytes]:
        """Return what arrived (bounded), as chunks in arrival order."""
        ...

    def write(self, data: bytes) -> bool:
        """Send ``data``; False when it could not be sent (nobody to send to, an error)."""
        ...

    def fileno(self) -> int:
        """Return the descriptor to wait on."""
        ...

    def close(self) -> None:
        """Release the socket or port; idempotent."""
        ...


class UdpTransport:
    """``udpin`` (bind, hear the first sender) or ``udpout`` (send to a fixed address).

    Parameters
    ----------
    endpoint
        The connection.
    allow_remote
        Bind (udpin) or send to (udpout) an address other than the loopback.
    on_notice
        Called with a line for the daemon's log (a new peer, a foreign sender).
    """

    def __init__(
        self,
        endpoint: Endpoint,
        allow_remote: bool = False,
        on_notice: Callable[[str], None] | None = None,
    ) -> None:
        assert endpoint.address is not None
        self.kind = endpoint.kind
        self.name = endpoint.describe()
        self._notice = on_notice or (lambda text: None)
        host = endpoint.address[0]
        try:
            warning = check_bind_address(host, allow_remote)
        except GuardError as exc:
            raise MavlinkSpecError(f"{self.name}: {exc}") from None
        if warning:
            self._notice(f"{self.name}: {warning}")
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self.rejected_foreign = 0
        self._foreign: set[Address] = set()
        try:
            if self.kind == "udpin":
                self._sock.bind(endpoint.address)
                self._peers = PeerFilter(None)
            else:
                self._sock.bind(("::1" if family == socket.AF_INET6 else "127.0.0.1", 0)
                                if is_loopback(host) else ("", 0))  # fmt: skip
                self._peers = PeerFilter(endpoint.address)
        except OSError as exc:
            self._sock.close()
            raise MavlinkSpecError(f"cannot bind {self.name}: {exc.strerror or exc}") from None

    @property
    def address(self) -> Address:
        """The local address bound (useful with port 0)."""
        host, port = self._sock.getsockname()[:2]
        return (str(host), int(port))

    @property
    def peer(self) -> Address | None:
        """Whom the link talks to (udpin: None until someone sends)."""
        return self._peers.peer

    def fileno(self) -> int:
        """Return the socket's descriptor."""
        return self._sock.fileno()

    def read(self, now_us: int) -> list[bytes]:
        """Datagrams from the peer; others are dropped, counted and reported once."""
        out: list[bytes] = []
        for _ in range(MAX_READS_PER_POLL):
            try:
                data, raw = self._sock.recvfrom(65535)
            except BlockingIOError:
                break
            except OSError:
                continue  # e.g. ICMP port unreachable from an earlier send
            sender = (str(raw[0]), int(raw[1]))
            if self._peers.accept(sender, now_us):
                taken = self._peers.taken
                if taken is not None:
                    self._peers.taken = None
                    self._notice(f"{self.name}: peer {taken[0]}:{taken[1]}")
                out.append(data)
                continue
            self.rejected_foreign += 1
            if sender not in self._foreign and len(self._foreign) < 64:
                self._foreign.add(sender)
                peer = self._peers.peer
                assert peer is not None
                self._notice(
                    f"{self.name}: datagrams from {sender[0]}:{sender[1]} dropped: the peer "
                    f"is {peer[0]}:{peer[1]}"
                )
        return out

    def write(self, data: bytes) -> bool:
        """Send one datagram to the peer (nothing before a udpin peer is known)."""
        to = self._peers.peer
        if to is None:
            return False
        try:
            self._sock.sendto(data, to)
        except OSError:
            return False
        return True

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()


class TcpTransport:
    """A TCP client (ArduPilot SITL's ``tcp:127.0.0.1:5760``), non-blocking."""

    def __init__(self, endpoint: Endpoint, allow_remote: bool = False) -> None:
        assert endpoint.address is not None
        self.name = endpoint.describe()
        if not is_loopback(endpoint.address[0]) and not allow_remote:
            raise MavlinkSpecError(
                f"{self.name}: not a loopback address; allow it with --allow-remote"
            )
        self._sock = socket.create_connection(endpoint.address, timeout=2.0)
        self._sock.setblocking(False)

    def fileno(self) -> int:
        """Return the socket's descriptor."""
        return self._sock.fileno()

    def read(self, now_us: int) -> list[bytes]:
        """Bytes that arrived."""
        out: list[bytes] = []
        for _ in range(MAX_READS_PER_POLL):
            try:
                data = self._sock.recv(65536)
            except BlockingIOError:
                break
            if not data:
                raise LinkError(errno.ECONNRESET, f"{self.name}: the autopilot closed the link")
            out.append(data)
        return out

    def write(self, data: bytes) -> bool:
        """Send (a full socket buffer drops the message: it is a 100 Hz stream)."""
        try:
            self._sock.send(data)
        except OSError:
            return False
        return True

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()


class SerialTransport:
    """A serial port (``/dev/ttyACM0:921600``) with pyserial, non-blocking."""

    def __init__(self, endpoint: Endpoint) -> None:
        import serial

        self.name = endpoint.describe()
        try:
            self._port = serial.Serial(endpoint.device, endpoint.baud, timeout=0,
                                       write_timeout=0, exclusive=True)  # fmt: skip
        except (serial.SerialException, OSError) as exc:
            raise LinkError(errno.EIO, f"cannot open {endpoint.device}: {exc}") from None

    def fileno(self) -> int:
        """Return the port's descriptor."""
        return int(self._port.fileno())

    def read(self, now_us: int) -> list[bytes]:
        """Bytes that arrived."""
        waiting = self._port.in_waiting
        return [bytes(self._port.read(waiting))] if waiting else []

    def write(self, data: bytes) -> bool:
        """Write (what does not fit the driver's buffer is lost: a 100 Hz stream)."""
        try:
            self._port.write(data)
        except Exception:  # pyserial's write timeout and OSError alike
            return False
        return True

    def close(self) -> None:
        """Close the port."""
        self._port.close()


def open_transport(
    endpoint: Endpoint, allow_remote: bool = False, on_notice: Callable[[str], None] | None = None
) -> Transport:
    """Open the link a connection string names.

    Raises
    ------
    MavlinkSpecError
        A non-loopback address without ``allow_remote``, an address that cannot be bound.
    LinkError
        A serial device or TCP peer that cannot be opened.
    """
    if endpoint.kind in ("udpin", "udpout"):
        return UdpTransport(endpoint, allow_remote, on_notice)
    if endpoint.kind == "tcp":
        try:
            return TcpTransport(endpoint, allow_remote)
        except OSError as exc:
            raise LinkError(errno.ECONNREFUSED, f"cannot connect {endpoint.describe()}: "
                            f"{exc.strerror or exc}") from None  # fmt: skip
    return SerialTransport(endpoint)


def load_signing_key(path: str | Path) -> bytes:
    """Read a MAVLink 2 signing key: 32 bytes, as 64 hex digits or raw, not readable by others.

    Raises
    ------
    MavlinkSpecError
        A missing, unreadable, world-readable or wrongly sized key.
    """
    try:
        key = load_key(path)
    except GuardError as exc:
        raise MavlinkSpecError(str(exc)) from None
    if len(key) != MAVLINK_KEY_BYTES:
        raise MavlinkSpecError(
            f"key file {path}: {len(key)} bytes; MAVLink 2 signing needs a 32-byte secret key "
            "(64 hex digits)"
        )
    return key


def signing_timestamp_now() -> int:
    """MAVLink 2 signing's timestamp for now: 10 µs units since 2015-01-01 (as pymavlink)."""
    return int(max(time.time() - SIGNING_EPOCH_S, 0.0) * 100_000)


class _Outbox:
    """The file pymavlink's ``send`` writes into: one frame per call, kept for the caller."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


class MavCodec:
    """pymavlink's MAVLink object for one link: parse, encode, sign, re-sign.

    Parameters
    ----------
    sysid, compid
        The daemon's own ids (what it sends carries them).
    key
        The signing key: outgoing messages are signed, incoming ones must be (None: neither).
    link_id
        MAVLink 2 signing's link id of the daemon's messages on this link.
    """

    def __init__(self, sysid: int, compid: int, key: bytes | None = None, link_id: int = 0):
        self._out = _Outbox()
        self.mav = mavlink2.MAVLink(self._out, sysid, compid)
        self.mav.robust_parsing = True
        self._resign = mavlink2.MAVLink(_Outbox(), sysid, compid)
        self.signed = key is not None
        self.rejects: dict[str, int] = {}
        if key is not None:
            s = self.mav.signing
            s.secret_key = key
            s.sign_outgoing = True
            s.link_id = link_id
            s.timestamp = signing_timestamp_now()
            s.allow_unsigned_callback = None
            self._resign.signing = s  # one timestamp counter for everything signed here

    @property
    def dialect(self) -> Any:
        """The pymavlink dialect module (message classes, enums)."""
        return mavlink2

    def _reject(self, reason: str) -> None:
        self.rejects[reason] = self.rejects.get(reason, 0) + 1

    def parse(self, data: bytes) -> list[MavMessage]:
        """Decode every complete frame in ``data`` (partial ones wait for more bytes)."""
        out: list[MavMessage] = []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink2.MAVError:
            self._reject("bad_frame")
            return out
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                if "signature" in reason.lower():
                    buf = m.get_msgbuf()
                    unsigned = len(buf) > 2 and buf[0] == 0xFD and not buf[2] & 0x01
                    self._reject("unsigned" if unsigned else "bad_signature")
                elif "crc" in reason.lower():
                    self._reject("bad_crc")
                else:
                    self._reject("bad_data")
                continue
            out.append(m)
        return out

    def encode(self, msg: MavMessage) -> bytes:
        """Return the frame of a message the daemon sends (its ids, signed with a key)."""
        self.mav.send(msg)
        return self._out.frames.pop()

    def reencode(self, msg: MavMessage) -> bytes:
        """Return a forwarded message signed with the key, its source ids and sequence kept."""
        if msg.get_type().startswith("UNKNOWN"):
            return bytes(msg.get_msgbuf())  # undecodable here: as it came
        r = self._resign
        r.srcSystem = msg.get_srcSystem()
        r.srcComponent = msg.get_srcComponent()
        r.seq = msg.get_seq()
        return bytes(msg.pack(r))
