"""Who may talk to the daemon through a flight-stack seam (pure; no sockets).

Any adapter that receives datagrams from the network (UDP today; a MAVLink adapter with
MAVLink 2 signing later) runs every datagram through the same three checks before it is
decoded into a setpoint or a state:

- :func:`check_bind_address`: a seam listens on the loopback unless told otherwise (an
  address on a network lets anyone on it send setpoints);
- :class:`PeerFilter`: one peer is heard, the configured one or the first that sent a
  well-formed datagram (given up after ``idle_us`` of silence, so that a restarted shim with a
  new port is heard again); datagrams from anyone else are dropped and counted;
- :class:`ReplayWindow`: for authenticated datagrams, each is taken once: newer than the
  newest seen, or at most :data:`REPLAY_SPAN_US` older and not seen yet (an anti-replay
  window like IPsec's, RFC 4303 section 3.4.3, on the 64-bit sender time with the sequence
  number telling apart datagrams of the same microsecond).

:func:`mac` is the authenticator of format version 2 (HMAC-SHA256 truncated to
:data:`MAC_BYTES`), :func:`load_key` reads its shared key.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import os
import stat
from collections import deque
from pathlib import Path

MAC_BYTES = 16  # HMAC-SHA256 truncated to 128 bits (RFC 2104 section 5: at least half)
KEY_MIN_BYTES = 16
# A datagram sent up to this long before the newest one taken is still taken once (reordered
# on the way); older ones are refused.
REPLAY_SPAN_US = 1_000_000
REPLAY_KEEP = 4096  # datagrams remembered (1 s of 100 Hz setpoints and states, with room)
PEER_IDLE_US = 1_000_000  # the first peer is given up after this long without a datagram

Address = tuple[str, int]


class GuardError(ValueError):
    """A seam setting that cannot be used safely (the message says which and why)."""


def is_loopback(host: str) -> bool:
    """Tell whether ``host`` is a loopback address (127.0.0.0/8, ::1, ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind_address(host: str, allow_remote: bool) -> str:
    """Refuse a non-loopback bind address unless allowed; return a warning for an allowed one.

    Raises
    ------
    GuardError
        For an address other than the loopback without ``allow_remote``.
    """
    if is_loopback(host):
        return ""
    if not allow_remote:
        raise GuardError(
            f"{host} is not a loopback address: anyone who reaches it could send setpoints "
            "and receive the corrections; bind 127.0.0.1, or allow it with --allow-remote "
            "([daemon] allow_remote = true), best with a key (docs/flight-stack.md)"
        )
    return (
        f"listening on {host}, not the loopback (allow_remote): only one peer is heard; "
        "without a key, anyone who reaches the address first is that peer"
    )


def mac(key: bytes, data: bytes) -> bytes:
    """Return the authenticator of ``data``: HMAC-SHA256 with ``key``, first 16 bytes."""
    return hmac.new(key, data, hashlib.sha256).digest()[:MAC_BYTES]


def verify(key: bytes, data: bytes, tag: bytes) -> bool:
    """Tell whether ``tag`` authenticates ``data`` (constant-time comparison)."""
    return hmac.compare_digest(mac(key, data), tag)


def load_key(path: str | Path) -> bytes:
    """Read a shared key: a file of hex digits (whitespace ignored) or raw bytes, >= 16 bytes.

    Raises
    ------
    GuardError
        A missing or unreadable file, one others may read or write, or a short key.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
        raw = p.read_bytes()
    except OSError as exc:
        raise GuardError(f"key file {p}: {exc.strerror or exc}") from None
    if mode & (stat.S_IROTH | stat.S_IWOTH):
        raise GuardError(f"key file {p}: readable or writable by others (chmod 0600 or 0640)")
    text = raw.decode("ascii", "replace").split()
    try:
        key = bytes.fromhex("".join(text)) if text else b""
    except ValueError:
        key = raw  # not hex: the bytes themselves
    if len(key) < KEY_MIN_BYTES:
        raise GuardError(f"key file {p}: {len(key)} bytes; at least {KEY_MIN_BYTES}")
    return key


def new_key_hex() -> str:
    """Return a fresh random key as hex (32 bytes), for a key file."""
    return os.urandom(32).hex()


class PeerFilter:
    """The one peer a seam hears.

    Parameters
    ----------
    peer
        The configured peer (None: the first that sends a well-formed datagram).
    idle_us
        A first peer silent this long is given up (a configured one never is).
    """

    def __init__(self, peer: Address | None = None, idle_us: int = PEER_IDLE_US) -> None:
        self.configured = peer
        self.peer: Address | None = peer
        self.idle_us = idle_us
        self._last_us: int | None = None

    def accept(self, sender: Address, now_us: int) -> bool:
        """Tell whether a datagram from ``sender`` is heard (and take it as the peer if free).

        A sender taken as the new peer is left in :attr:`taken` for the adapter to report.
        """
        idle = self._last_us is not None and now_us - self._last_us > self.idle_us
        if self.configured is None and self.peer is not None and idle:
            self.peer = None  # silent too long: the next sender is heard
        if self.peer is None:
            if sender != self._previous:
                self.taken = sender  # a new address: the adapter reports it
            self.peer = self._previous = sender
        if sender != self.peer:
            return False
        self._last_us = now_us
        return True

    taken: Address | None = None
    _previous: Address | None = None


class ReplayWindow:
    """Each authenticated datagram taken once, by its sender time and sequence number.

    Format 2's replay counter is the sender time (i64 µs of a monotonic clock: it keeps
    counting when the shim restarts, where a sequence number would start again). A datagram
    is taken when its time is newer than the newest taken, or at most ``span_us`` older and
    not taken before (same time and sequence number); anything older is refused. A replay
    of a recorded datagram is always one of these. After the sender's computer restarts
    (its clock starts again near zero) everything is refused until the daemon restarts.
    """

    def __init__(self, span_us: int = REPLAY_SPAN_US) -> None:
        self.span_us = span_us
        self.newest_us: int | None = None
        self._recent: deque[tuple[int, int]] = deque()
        self._seen: set[tuple[int, int]] = set()

    def accept(self, t_us: int, seq: int) -> bool:
        """Take a datagram sent at ``t_us`` with ``seq`` if it is new; False for a replay."""
        newest = self.newest_us
        if newest is not None and t_us < newest - self.span_us:
            return False
        key = (t_us, seq & 0xFFFFFFFF)
        if key in self._seen:
            return False
        self._seen.add(key)
        self._recent.append(key)
        if newest is None or t_us > newest:
            self.newest_us = newest = t_us
        while self._recent and (
            self._recent[0][0] < newest - self.span_us or len(self._recent) > REPLAY_KEEP
        ):
            self._seen.discard(self._recent.popleft())
        return True
