"""Flight stack over UDP datagrams on the local host (format in :mod:`.wire`)."""

from __future__ import annotations

import socket
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

from uavarm.host.cycle import AttitudeSetpoint, UavStateEstimate
from uavarm.host.flightstack import wire
from uavarm.host.flightstack.adapter import AdapterStats
from uavarm.host.flightstack.types import CorrectionOutput, FlightStackInput

DEFAULT_HOST = "127.0.0.1"
# Datagrams taken per poll: bounds the work of one cycle if a sender floods the port.
MAX_DATAGRAMS_PER_POLL = 256


class FlightStackSpecError(ValueError):
    """A ``--flight-stack`` value that cannot be used."""


@dataclass(frozen=True)
class UdpSpec:
    """Where the daemon listens, and where it sends (None: back to the last sender)."""

    bind: tuple[str, int]
    reply_to: tuple[str, int] | None


def _host_port(text: str, what: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise FlightStackSpecError(f"{what}: expected HOST:PORT, got {text!r}")
    return (host or DEFAULT_HOST, int(port))


def parse_udp_spec(spec: str) -> UdpSpec:
    """Parse ``udp://HOST:PORT[?reply=HOST:PORT]``."""
    parts = urlsplit(spec)
    if parts.scheme != "udp" or not parts.netloc:
        raise FlightStackSpecError(f"expected udp://HOST:PORT[?reply=HOST:PORT], got {spec!r}")
    query = parse_qs(parts.query)
    unknown = sorted(set(query) - {"reply"})
    if unknown:
        raise FlightStackSpecError(f"{spec}: unknown option(s) {', '.join(unknown)}")
    reply = _host_port(query["reply"][-1], "reply") if "reply" in query else None
    return UdpSpec(_host_port(parts.netloc, spec), reply)


class UdpFlightStack:
    """Receives setpoints and state on a bound UDP socket, sends corrections back.

    Parameters
    ----------
    spec
        Bind address and optional fixed reply address.
    """

    def __init__(self, spec: UdpSpec) -> None:
        self._spec = spec
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setblocking(False)
            self._sock.bind(spec.bind)
        except OSError as exc:
            self._sock.close()
            where = f"{spec.bind[0]}:{spec.bind[1]}"
            raise FlightStackSpecError(f"cannot bind UDP {where}: {exc}") from exc
        self._peer: tuple[str, int] | None = spec.reply_to
        self._input = FlightStackInput()
        self._stats = AdapterStats()
        self._seq = 0

    @property
    def name(self) -> str:
        """``udp://HOST:PORT`` actually bound."""
        host, port = self._sock.getsockname()[:2]
        return f"udp://{host}:{port}"

    @property
    def address(self) -> tuple[str, int]:
        """The bound address (useful with port 0)."""
        host, port = self._sock.getsockname()[:2]
        return (str(host), int(port))

    @property
    def stats(self) -> AdapterStats:
        """Traffic counters."""
        return self._stats

    def poll(self, now_us: int) -> FlightStackInput:
        """Drain the socket (bounded); keep the latest setpoint and state."""
        sp, sp_rx = self._input.setpoint, self._input.setpoint_rx_us
        st, st_rx = self._input.state, self._input.state_rx_us
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, sender = self._sock.recvfrom(2048)
            except BlockingIOError:
                break
            except OSError:
                # e.g. ICMP port unreachable from an earlier send: nobody listens yet.
                self._stats.reject("socket_error")
                continue
            msg = wire.decode(data)
            if isinstance(msg, wire.Rejected):
                self._stats.reject(msg.reason)
                continue
            if isinstance(msg, AttitudeSetpoint):
                sp, sp_rx = msg, now_us
            elif isinstance(msg, UavStateEstimate):
                st, st_rx = msg, now_us
            else:
                self._stats.reject("direction")  # a correction sent to the daemon
                continue
            self._stats.inputs += 1
            if self._spec.reply_to is None:
                self._peer = (str(sender[0]), int(sender[1]))
        self._input = FlightStackInput(sp, sp_rx, st, st_rx)
        return self._input

    def publish(self, out: CorrectionOutput) -> None:
        """Send the correction to the reply address (dropped until a peer is known)."""
        if self._peer is None:
            return
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        try:
            self._sock.sendto(wire.encode_correction(out, self._seq), self._peer)
            self._stats.outputs += 1
        except OSError:
            self._stats.send_errors += 1

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()
