"""Byte transports under the link: a non-blocking pyserial port, and the seam to replace it.

The link never blocks on I/O: :meth:`ByteTransport.read` returns what has arrived (maybe
nothing), :meth:`ByteTransport.write` queues and sends what the OS takes now. Every failure
is a :class:`TransportError`, which the link answers by closing and reopening.

A serial port is opened for one program at a time: :class:`SerialTransport` takes an
exclusive ``flock`` on the device (what pyserial's ``exclusive=True`` does; a pty in the
simulation the same way) and sets ``TIOCEXCL`` (further opens fail with EBUSY, except for
root). A second opener (another daemon, ``uavarm monitor --port``, ``uavarm loopback`` on
the same port) gets :class:`PortBusyError` naming the holder: the pid from ``/proc/locks``
and its command line, where the system shows them.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import select
import termios
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import serial

# Bytes read per poll at most: bounds one poll's work (about 40 ms of a saturated 1 MB/s port).
MAX_READ_BYTES = 1 << 16
# Unsent bytes kept when the peer stops reading; beyond this they are dropped and counted.
MAX_PENDING_TX_BYTES = 1 << 16


class TransportError(Exception):
    """The port failed, vanished or could not be opened."""


class PortBusyError(TransportError):
    """Another process holds the port (``holder``: who, when the system says)."""

    def __init__(self, port: str, holder: str | None) -> None:
        who = f"pid {holder}" if holder else "another process"
        super().__init__(
            f"cannot open {port}: the port is in use by {who}; one program at a time talks "
            "to the firmware (uavarm monitor --log DIR follows a running daemon)"
        )
        self.port = port
        self.holder = holder


def _describe_pid(pid: int) -> str:
    """Return ``"1234 (python uavarm daemon --port)"`` (the command line, short)."""
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return str(pid)
    args = [a.decode(errors="replace") for a in raw.split(b"\0") if a]
    short = " ".join(os.path.basename(a) if "/" in a else a for a in args[:4])
    return f"{pid} ({short})" if short else str(pid)


def lock_holder(device: str | int) -> str | None:
    """Return who holds a ``flock`` on ``device`` (a path or an open descriptor), if visible.

    Read from ``/proc/locks`` (hidden under systemd's ``ProcSubset=pid``: then None).
    """
    try:
        st = os.fstat(device) if isinstance(device, int) else os.stat(device)
        text = Path("/proc/locks").read_text()
    except OSError:
        return None
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    own = os.getpid()
    for line in text.splitlines():
        parts = line.split()
        # "1: FLOCK  ADVISORY  WRITE 4242 00:1e:4 0 EOF"; waiters are marked "->".
        if len(parts) >= 6 and parts[1] == "FLOCK" and parts[5] == key and parts[4].isdigit():
            pid = int(parts[4])
            if pid != own:
                return _describe_pid(pid)
    return None


def lock_exclusive(fd: int, port: str) -> None:
    """Take the port for this process (``flock`` and ``TIOCEXCL``).

    Raises
    ------
    PortBusyError
        When another process holds it.
    """
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise PortBusyError(port, lock_holder(fd)) from None
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.ENOLCK):
            raise TransportError(f"cannot lock {port}: {exc}") from exc
    with contextlib.suppress(OSError):
        fcntl.ioctl(fd, termios.TIOCEXCL)


def unlock_exclusive(fd: int) -> None:
    """Give the port back (the ``flock`` also goes with the descriptor)."""
    with contextlib.suppress(OSError):
        fcntl.ioctl(fd, termios.TIOCNXCL)
    with contextlib.suppress(OSError):
        fcntl.flock(fd, fcntl.LOCK_UN)


class ByteTransport(Protocol):
    """What the link needs from a port."""

    @property
    def name(self) -> str:
        """The port's name for messages (device path or URL)."""
        ...

    def read(self) -> bytes:
        """Return the bytes that have arrived (maybe none) without waiting."""
        ...

    def write(self, data: bytes) -> None:
        """Queue ``data`` and send as much as the OS takes now."""
        ...

    def fileno(self) -> int | None:
        """Return a file descriptor to wait on with ``select``, or None when there is none."""
        ...

    def close(self) -> None:
        """Close the port; idempotent."""
        ...


TransportOpener = Callable[[], ByteTransport]


class SerialTransport:
    """A pyserial port (device path or any ``serial_for_url`` URL, e.g. ``loop://``).

    Parameters
    ----------
    url
        Device path (``/dev/ttyACM0``, a pty) or pyserial URL.
    baudrate
        Line coding; irrelevant for USB CDC. Never 1200: the ROBOTIS firmware takes
        SET_LINE_CODING 1200 as "reset into the bootloader".
    """

    def __init__(self, url: str, baudrate: int = 115200) -> None:
        if baudrate == 1200:
            raise ValueError("1200 baud resets the OpenCM 9.04 into its bootloader")
        try:
            self._port = serial.serial_for_url(url, baudrate=baudrate, timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            if getattr(exc, "errno", None) == errno.EBUSY or "Errno 16]" in str(exc):
                raise PortBusyError(url, lock_holder(url)) from exc  # TIOCEXCL'd by another
            raise TransportError(f"cannot open {url}: {exc}") from exc
        self._url = url
        self._pending = bytearray()
        self.tx_dropped_bytes = 0
        self._fd: int | None
        try:
            self._fd = int(self._port.fileno())
        except (AttributeError, NotImplementedError, serial.SerialException, OSError):
            self._fd = None  # a URL handler without a descriptor: use pyserial's calls
        if self._fd is not None:
            try:
                lock_exclusive(self._fd, url)
            except TransportError:
                with contextlib.suppress(serial.SerialException, OSError):
                    self._port.close()
                raise

    @property
    def name(self) -> str:
        """The URL or device path."""
        return self._url

    def fileno(self) -> int | None:
        """Return the port's descriptor (None for URL handlers such as ``loop://``)."""
        return self._fd

    def read(self) -> bytes:
        """Return what has arrived; raises TransportError when the port is gone."""
        if not self._port.is_open:
            raise TransportError(f"{self._url}: port is closed")
        if self._fd is None:
            try:
                return bytes(self._port.read(min(self._port.in_waiting, MAX_READ_BYTES)))
            except (serial.SerialException, OSError) as exc:
                raise TransportError(f"{self._url}: read failed: {exc}") from exc
        # os.read on pyserial's non-blocking descriptor: pyserial's own read() spins on EAGAIN.
        chunks: list[bytes] = []
        total = 0
        while total < MAX_READ_BYTES:
            # pyserial sets VMIN = VTIME = 0, so an empty read means "nothing yet" unless
            # select said the descriptor was readable: then it is a hang-up.
            try:
                readable, _, _ = select.select([self._fd], [], [], 0.0)
                if not readable:
                    break
                chunk = os.read(self._fd, MAX_READ_BYTES - total)
            except BlockingIOError:
                break
            except (OSError, ValueError) as exc:
                raise TransportError(f"{self._url}: read failed: {exc}") from exc
            if not chunk:
                raise TransportError(f"{self._url}: port hung up (device gone)")
            chunks.append(chunk)
            total += len(chunk)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        """Queue and send without blocking; drops (and counts) a backlog the peer never reads."""
        if len(self._pending) + len(data) > MAX_PENDING_TX_BYTES:
            self.tx_dropped_bytes += len(self._pending)
            self._pending.clear()
        self._pending += data
        self.flush()

    def flush(self) -> None:
        """Send queued bytes the OS takes now."""
        if not self._pending:
            return
        try:
            if self._fd is None:
                n = self._port.write(bytes(self._pending))
            else:
                n = os.write(self._fd, self._pending)
        except BlockingIOError:
            return
        except (serial.SerialException, OSError) as exc:
            raise TransportError(f"{self._url}: write failed: {exc}") from exc
        del self._pending[: n if n is not None else len(self._pending)]

    @property
    def pending_tx_bytes(self) -> int:
        """Bytes queued but not yet taken by the OS."""
        return len(self._pending)

    def close(self) -> None:
        """Close the port (and give up its lock)."""
        if self._fd is not None and self._port.is_open:
            unlock_exclusive(self._fd)
        with contextlib.suppress(serial.SerialException, OSError):
            self._port.close()
