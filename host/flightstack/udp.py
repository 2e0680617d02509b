"""Flight stack over UDP datagrams (format in :mod:`.wire`; who is heard: :mod:`.guard`).

The daemon binds the loopback unless allowed otherwise, hears one peer (``peer=`` or the
first that sends a well-formed datagram), and with ``key=`` takes only authenticated
datagrams (format 2), each once (:class:`~uavarm.host.flightstack.guard.ReplayWindow`).
Corrections go to ``reply=`` if given, else to that peer. Everything dropped is counted in
:class:`AdapterStats` by reason; what the daemon should log (the first datagram from a
foreign sender, a new peer, a remote bind) waits in :attr:`AdapterStats.notices`.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

from uavarm.host.cycle import AttitudeSetpoint, UavStateEstimate
from uavarm.host.flightstack import wire
from uavarm.host.flightstack.adapter import AdapterStats
from uavarm.host.flightstack.guard import (
    Address,
    GuardError,
    PeerFilter,
    ReplayWindow,
    check_bind_address,
    load_key,
)
from uavarm.host.flightstack.types import CorrectionOutput, FlightStackInput

DEFAULT_HOST = "127.0.0.1"
# Datagrams taken per poll: bounds the work of one cycle if a sender floods the port.
MAX_DATAGRAMS_PER_POLL = 256
OPTIONS = ("reply", "peer", "key")


class FlightStackSpecError(ValueError):
    """A ``--flight-stack`` value that cannot be used."""


@dataclass(frozen=True)
class UdpSpec:
    """Where the daemon listens, whom it hears, where it sends, and the shared key."""

    bind: Address
    reply_to: Address | None
    peer: Address | None = None  # None: the first sender
    key_file: str | None = None  # None: format 1 (unauthenticated)


def _host_port(text: str, what: str) -> Address:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise FlightStackSpecError(f"{what}: expected HOST:PORT, got {text!r}")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]  # an IPv6 address: udp://[::1]:14650
    return (host or DEFAULT_HOST, int(port))


def parse_udp_spec(spec: str) -> UdpSpec:
    """Parse ``udp://HOST:PORT[?reply=HOST:PORT][&peer=HOST:PORT][&key=FILE]``."""
    parts = urlsplit(spec)
    if parts.scheme != "udp" or not parts.netloc:
        raise FlightStackSpecError(f"expected udp://HOST:PORT[?reply=HOST:PORT], got {spec!r}")
    query = parse_qs(parts.query)
    unknown = sorted(set(query) - set(OPTIONS))
    if unknown:
        raise FlightStackSpecError(
            f"{spec}: unknown option(s) {', '.join(unknown)}; options: {', '.join(OPTIONS)}"
        )
    reply = _host_port(query["reply"][-1], "reply") if "reply" in query else None
    peer = _host_port(query["peer"][-1], "peer") if "peer" in query else None
    key = query["key"][-1] if "key" in query else None
    return UdpSpec(_host_port(parts.netloc, spec), reply, peer, key)


class UdpFlightStack:
    """Receives setpoints and state on a bound UDP socket, sends corrections back.

    Parameters
    ----------
    spec
        Bind address, peer, fixed reply address and key file.
    allow_remote
        Bind an address other than the loopback (a notice says so).

    Raises
    ------
    FlightStackSpecError
        A non-loopback address without ``allow_remote``, an unusable key file, a port that
        cannot be bound.
    """

    def __init__(self, spec: UdpSpec, allow_remote: bool = False) -> None:
        self._spec = spec
        self._stats = AdapterStats()
        try:
            warning = check_bind_address(spec.bind[0], allow_remote)
            self._key = load_key(spec.key_file) if spec.key_file is not None else None
        except GuardError as exc:
            raise FlightStackSpecError(str(exc)) from None
        if warning:
            self._stats.notice(warning)
        family = socket.AF_INET6 if ":" in spec.bind[0] else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self._sock.setblocking(False)
            self._sock.bind(spec.bind)
        except OSError as exc:
            self._sock.close()
            where = f"{spec.bind[0]}:{spec.bind[1]}"
            raise FlightStackSpecError(f"cannot bind UDP {where}: {exc}") from exc
        self._peers = PeerFilter(spec.peer)
        self._replay = {
            wire.TYPE_ATTITUDE_SETPOINT: ReplayWindow(),
            wire.TYPE_UAV_STATE: ReplayWindow(),
        }
        self._foreign: set[Address] = set()
        self._told_past = False
        self._input = FlightStackInput()
        self._seq = 0

    @property
    def name(self) -> str:
        """``udp://HOST:PORT`` actually bound (and ``+key`` when authenticated)."""
        host, port = self._sock.getsockname()[:2]
        return f"udp://{host}:{port}" + (" (authenticated)" if self._key is not None else "")

    @property
    def address(self) -> Address:
        """The bound address (useful with port 0)."""
        host, port = self._sock.getsockname()[:2]
        return (str(host), int(port))

    @property
    def peer(self) -> Address | None:
        """The peer heard now (None: nobody yet)."""
        return self._peers.peer

    @property
    def stats(self) -> AdapterStats:
        """Traffic counters."""
        return self._stats

    def _heard(self, sender: Address, now_us: int) -> bool:
        if self._peers.accept(sender, now_us):
            taken = self._peers.taken
            if taken is not None:
                self._peers.taken = None
                self._stats.notice(f"flight stack peer {taken[0]}:{taken[1]}")
            return True
        self._stats.reject("foreign_peer")
        if sender not in self._foreign and len(self._foreign) < 64:
            self._foreign.add(sender)
            peer = self._peers.peer
            assert peer is not None
            self._stats.notice(
                f"datagrams from {sender[0]}:{sender[1]} dropped: the flight stack is "
                f"{peer[0]}:{peer[1]}"
            )
        return False

    def poll(self, now_us: int) -> FlightStackInput:
        """Drain the socket (bounded); keep the latest setpoint and state from the peer."""
        sp, sp_rx = self._input.setpoint, self._input.setpoint_rx_us
        st, st_rx = self._input.state, self._input.state_rx_us
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, raw_sender = self._sock.recvfrom(2048)
            except BlockingIOError:
                break
            except OSError:
                # e.g. ICMP port unreachable from an earlier send: nobody listens yet.
                self._stats.reject("socket_error")
                continue
            sender = (str(raw_sender[0]), int(raw_sender[1]))
            msg = wire.decode(data, self._key)
            if isinstance(msg, wire.Rejected):
                self._stats.reject(msg.reason)
                continue
            if not isinstance(msg, AttitudeSetpoint | UavStateEstimate):
                self._stats.reject("direction")  # a correction sent to the daemon
                continue
            if not self._heard(sender, now_us):
                continue
            kind = (
                wire.TYPE_ATTITUDE_SETPOINT
                if isinstance(msg, AttitudeSetpoint)
                else wire.TYPE_UAV_STATE
            )
            if self._key is not None and not self._replay[kind].accept(msg.t_us, msg.seq):
                self._stats.reject("replay")
                newest = self._replay[kind].newest_us or 0
                if msg.t_us < newest - 60_000_000 and not self._told_past:
                    self._told_past = True
                    self._stats.notice(
                        f"authenticated datagrams from {(newest - msg.t_us) / 1e6:.0f} s in "
                        "the past refused: if the flight stack's computer restarted, restart "
                        "the daemon"
                    )
                continue
            if isinstance(msg, AttitudeSetpoint):
                sp, sp_rx = msg, now_us
            else:
                st, st_rx = msg, now_us
            self._stats.inputs += 1
        self._input = FlightStackInput(sp, sp_rx, st, st_rx)
        return self._input

    def publish(self, out: CorrectionOutput) -> None:
        """Send the correction to the reply address or the peer (dropped until one is known)."""
        to = self._spec.reply_to or self._peers.peer
        if to is None:
            return
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        try:
            self._sock.sendto(wire.encode_correction(out, self._seq, self._key), to)
            self._stats.outputs += 1
        except OSError:
            self._stats.send_errors += 1

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

