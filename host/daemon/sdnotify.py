"""systemd's notification protocol, spoken directly (no dependency): READY, WATCHDOG, STOPPING.

With ``Type=notify`` systemd passes ``NOTIFY_SOCKET`` (a path, or ``@name`` in the abstract
namespace) and, with ``WatchdogSec=``, ``WATCHDOG_USEC`` (and ``WATCHDOG_PID``). A notification
is one datagram of ``KEY=VALUE`` lines. Without ``NOTIFY_SOCKET`` every call is a no-op, so the
daemon behaves the same from a shell.

:class:`SystemdNotifier` is driven from the daemon's cycle: the first cycle sends READY=1,
and cycles send WATCHDOG=1 every quarter of the watchdog interval. A loop that stops cycling
stops pinging, so systemd kills and restarts it.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping


def notify_address(value: str | None) -> str | None:
    """Turn ``NOTIFY_SOCKET`` into a socket address (None when unset or unusable).

    ``@name`` is the abstract-namespace socket (a leading NUL byte instead of the ``@``);
    anything else must be an absolute path.
    """
    if not value:
        return None
    if value.startswith("@"):
        return "\0" + value[1:]
    return value if value.startswith("/") else None


def watchdog_interval_us(env: Mapping[str, str], pid: int) -> int | None:
    """Return the watchdog interval systemd asks for, or None (no watchdog for this process).

    Parameters
    ----------
    env
        The environment (``WATCHDOG_USEC``, ``WATCHDOG_PID``).
    pid
        This process's id: a ``WATCHDOG_PID`` naming another process means "not you".
    """
    try:
        usec = int(env.get("WATCHDOG_USEC", ""))
    except ValueError:
        return None
    if usec <= 0:
        return None
    owner = env.get("WATCHDOG_PID")
    if owner:
        try:
            if int(owner) != pid:
                return None
        except ValueError:
            return None
    return usec


class SystemdNotifier:
    """Sends notifications to systemd; a no-op without a notification socket.

    Parameters
    ----------
    address
        The socket address (see :func:`notify_address`), or None.
    watchdog_us
        The watchdog interval, or None; pings go out every quarter of it.
    """

    def __init__(self, address: str | None, watchdog_us: int | None = None) -> None:
        self._address = address
        self._sock: socket.socket | None = None
        self.watchdog_us = watchdog_us
        self.ping_period_us = watchdog_us // 4 if watchdog_us else None
        self._next_ping_us: int | None = None
        self.ready_sent = False
        self.sent = 0
        self.failed = 0
        if address is not None:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._sock.setblocking(False)

    @classmethod
    def from_env(
        cls, env: Mapping[str, str] | None = None, pid: int | None = None
    ) -> SystemdNotifier:
        """Make the notifier systemd's environment describes."""
        e = os.environ if env is None else env
        me = os.getpid() if pid is None else pid
        return cls(notify_address(e.get("NOTIFY_SOCKET")), watchdog_interval_us(e, me))

    @property
    def enabled(self) -> bool:
        """True when there is a socket to notify."""
        return self._sock is not None

    def notify(self, *fields: str) -> bool:
        """Send ``KEY=VALUE`` fields as one notification; True if it went out."""
        if self._sock is None or self._address is None:
            return False
        try:
            self._sock.sendto("\n".join(fields).encode("utf-8"), self._address)
        except OSError:
            self.failed += 1  # systemd gone or busy: never a reason to stop the daemon
            return False
        self.sent += 1
        return True

    def cycle(self, now_us: int, status: str | None = None) -> None:
        """Call after every completed cycle: READY=1 the first time, WATCHDOG=1 when due."""
        if self._sock is None:
            return
        if not self.ready_sent:
            fields = ["READY=1"] + ([f"STATUS={status}"] if status else [])
            self.ready_sent = self.notify(*fields) or self.ready_sent
        if self.ping_period_us is None:
            return
        if self._next_ping_us is None or now_us >= self._next_ping_us:
            self.notify("WATCHDOG=1")
            self._next_ping_us = now_us + self.ping_period_us

    def stopping(self, status: str | None = None) -> None:
        """Tell systemd the daemon is shutting down (STOPPING=1)."""
        self.notify("STOPPING=1", *([f"STATUS={status}"] if status else []))

    def close(self) -> None:
        """Close the socket."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None
