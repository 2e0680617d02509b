"""Talking to a running daemon's control socket (see :mod:`uavarm.host.daemon.control`).

:func:`control_request` sends one request and waits for its reply; :func:`find_control_socket`
picks the socket a client should use when none is named: the daemon's default path for this
environment, else the systemd unit's ``/run/uavarm/control.sock``.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uavarm.host.daemon.control import (
    MAX_MESSAGE_BYTES,
    SYSTEM_SOCKET,
    default_control_socket,
)


class ControlClientError(Exception):
    """No daemon answered (not running, no permission, no reply in time)."""


def control_socket_candidates(env: Mapping[str, str] | None = None) -> list[Path]:
    """Return the paths a client tries, in order, when no socket is named."""
    out = [default_control_socket(env)]
    if SYSTEM_SOCKET not in out:
        out.append(SYSTEM_SOCKET)
    return out


def find_control_socket(env: Mapping[str, str] | None = None) -> Path:
    """Return the first candidate that exists (the first candidate when none does)."""
    candidates = control_socket_candidates(env)
    return next((p for p in candidates if p.exists()), candidates[0])


def control_request(
    request: Mapping[str, Any], path: str | Path, timeout_s: float = 10.0
) -> dict[str, Any]:
    """Send one request to the daemon at ``path`` and return its reply.

    Parameters
    ----------
    request
        The request object (``{"op": ...}``).
    path
        The daemon's control socket.
    timeout_s
        How long to wait for the connection and the reply (the daemon answers a command
        when the firmware does, or when the link gives up on it).

    Returns
    -------
    dict
        The reply object.

    Raises
    ------
    ControlClientError
        When nothing listens there, access is denied, or no reply comes in time.
    """
    p = Path(path)
    data = json.dumps(dict(request)).encode("utf-8")
    with socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET) as sock:
        sock.settimeout(timeout_s)
        try:
            sock.connect(str(p))
        except (FileNotFoundError, ConnectionRefusedError):
            raise ControlClientError(
                f"no uavarm daemon is listening on {p} (is `uavarm daemon` running? "
                "--daemon SOCKET names another socket)"
            ) from None
        except PermissionError:
            raise ControlClientError(
                f"permission denied on {p}: the socket is for the daemon's user and group"
            ) from None
        except OSError as exc:
            raise ControlClientError(f"cannot connect to {p}: {exc}") from None
        try:
            sock.send(data)
            reply = sock.recv(MAX_MESSAGE_BYTES + 1)
        except TimeoutError:
            raise ControlClientError(
                f"no reply from the daemon on {p} within {timeout_s:g} s"
            ) from None
        except OSError as exc:
            raise ControlClientError(f"the daemon on {p} closed the connection: {exc}") from None
    if not reply:
        raise ControlClientError(f"the daemon on {p} closed the connection without a reply")
    try:
        out = json.loads(reply.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ControlClientError(f"unreadable reply from {p}: {exc}") from None
    if not isinstance(out, dict):
        raise ControlClientError(f"unreadable reply from {p}: not an object")
    return out
