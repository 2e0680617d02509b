"""The daemon's local control channel: move, stop or torque the arm while the daemon runs.

The daemon holds the only serial link to the firmware, so every arm command from outside
goes through it. :class:`ControlServer` listens on a Unix-domain ``SOCK_SEQPACKET`` socket
(one JSON object per message each way) and is polled from the daemon's cycle: no threads,
a bounded amount of work per poll. A move becomes the protocol's command, sent with the
link's :meth:`~uavarm.host.link.session.Link.send_command`; the client gets its reply only
once the firmware ACKs or NACKs it, the link gives up on it (timed out, link lost), or the
daemon stops, never silently.

Requests (``op`` and its fields; ``id`` is echoed back when given):

- ``{"op": "move_joints", "joint_angle_rad": [t1, t2], "duration_s": 0, "max_speed_rad_s": 0}``
- ``{"op": "move_point", "point_m_m": [x, y, z], "ik_branch": "nearest", "duration_s": 0,
  "max_speed_rad_s": 0}`` (point in frame M, as SET_CARTESIAN_TARGET carries it)
- ``{"op": "stop", "kind": "decelerate"}`` (or ``"freeze"``)
- ``{"op": "torque", "enable": true}``
- ``{"op": "clear_faults"}`` (every latched fault whose cause has gone; or ``"faults": [names]``)
- ``{"op": "status"}``

Replies carry ``v`` (this format's version), ``ok``, ``op`` and ``outcome`` (``acked``,
``nacked``, ``timed_out``, ``link_lost``, ``link_down``, ``daemon_stopping``, ``bad_request``,
``busy``, ``error``; ``status`` for status), and ``error`` (one line) whenever ``ok`` is false.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import socket
import stat
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavarm.config import ConfigError
from uavarm.host.link.commands import CommandResult, Outcome
from uavarm.host.link.session import LinkDownError
from uavarm.protocol.messages import (
    ClearFaults,
    FaultBit,
    IkBranch,
    Message,
    Mode,
    NackCode,
    SetCartesianTarget,
    SetJointTarget,
    Stop,
    StopKind,
    Torque,
)

if TYPE_CHECKING:
    from uavarm.host.daemon.loop import DaemonLoop

#: Version of the request/reply format (``v`` in every reply).
CONTROL_FORMAT_VERSION = 1
#: Largest request or reply, bytes.
MAX_MESSAGE_BYTES = 4096
SOCKET_NAME = "control.sock"
#: Where the systemd unit's socket is (``RuntimeDirectory=uavarm``).
SYSTEM_SOCKET = Path("/run/uavarm") / SOCKET_NAME
SOCKET_MODE = 0o660

_F32_MAX = 3.4028234663852886e38
_PEERCRED = struct.Struct("3i")  # struct ucred: pid, uid, gid
COMMAND_OPS = ("move_joints", "move_point", "stop", "torque", "clear_faults")
OPS = (*COMMAND_OPS, "status")

_NACK_HINTS = {
    NackCode.WRONG_MODE: (
        "torque off, or a fault latched: see `uavarm arm status`, then "
        "`uavarm arm clear-faults` and `uavarm arm torque on`"
    ),
    NackCode.OVER_LIMIT: "outside the joint limits",
    NackCode.UNREACHABLE: "no inverse-kinematics solution within the limits",
    NackCode.SERVO_FAULT: "a servo is faulted or not answering",
    NackCode.BUSY: "the firmware cannot plan it now",
}


class ControlSocketError(ConfigError):
    """The control socket cannot be created (path in use, unsafe directory, ...)."""


class BadRequest(ValueError):
    """A request that is not valid JSON or not one of the known requests."""


def default_control_socket(env: Mapping[str, str] | None = None, uid: int | None = None) -> Path:
    """Return the default control-socket path.

    ``$RUNTIME_DIRECTORY/control.sock`` when systemd sets ``RUNTIME_DIRECTORY`` (its first
    entry), else ``$XDG_RUNTIME_DIR/uavarm/control.sock``, else ``/tmp/uavarm-$UID/control.sock``.

    Parameters
    ----------
    env
        The environment (default: this process's).
    uid
        The user id for the last fallback (default: this process's).

    Returns
    -------
    pathlib.Path
        The socket's path.
    """
    e = os.environ if env is None else env
    runtime = e.get("RUNTIME_DIRECTORY", "").split(":")[0]
    if runtime:
        return Path(runtime) / SOCKET_NAME
    xdg = e.get("XDG_RUNTIME_DIR", "")
    if xdg:
        return Path(xdg) / "uavarm" / SOCKET_NAME
    return Path(f"/tmp/uavarm-{os.getuid() if uid is None else uid}") / SOCKET_NAME


# ---------------------------------------------------------------------------- requests (pure)
@dataclass(frozen=True)
class ControlRequest:
    """One parsed request: the command to send (None for ``status``) and a description."""

    op: str
    message: Message | None
    summary: str
    request_id: Any = None


def _number(req: Mapping[str, Any], key: str, default: float | None = None) -> float:
    value = req.get(key, default)
    if value is None:
        raise BadRequest(f"{key}: required")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BadRequest(f"{key}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or abs(v) > _F32_MAX:
        raise BadRequest(f"{key}: {value!r} is not a finite 32-bit float")
    return v


def _vector(req: Mapping[str, Any], key: str, n: int) -> tuple[float, ...]:
    value = req.get(key)
    if not isinstance(value, list) or len(value) != n:
        raise BadRequest(f"{key}: expected a list of {n} numbers, got {value!r}")
    return tuple(_number({key: v}, key) for v in value)


def _timing(req: Mapping[str, Any]) -> tuple[float, float]:
    duration_s = _number(req, "duration_s", 0.0)
    speed_rad_s = _number(req, "max_speed_rad_s", 0.0)
    if duration_s < 0.0 or speed_rad_s < 0.0:
        raise BadRequest("duration_s and max_speed_rad_s must be >= 0")
    return duration_s, speed_rad_s


def _timing_text(duration_s: float, speed_rad_s: float) -> str:
    parts = [f"in {duration_s:g} s"] if duration_s else []
    parts += [f"at most {speed_rad_s:g} rad/s"] if speed_rad_s else []
    return ", ".join(parts) if parts else "as fast as the joint limits allow"


def _enum_choice(req: Mapping[str, Any], key: str, cls: type[Any], default: str) -> Any:
    value = req.get(key, default)
    names = [m.name.lower() for m in cls]
    if not isinstance(value, str) or value.lower() not in names:
        raise BadRequest(f"{key}: expected one of {', '.join(names)}, got {value!r}")
    return cls[value.upper()]


def _fault_mask(value: Any) -> tuple[int, str]:
    if value == "all":
        return 0xFFFFFFFF, "all"
    names = {b.name: b for b in FaultBit if b.name}
    if not isinstance(value, list) or not value or not all(v in names for v in value):
        raise BadRequest("faults: expected 'all' or a list of " + ", ".join(names))
    mask = 0
    for v in value:
        mask |= int(names[v])
    return mask, ", ".join(value)


def parse_request(data: bytes) -> ControlRequest:
    """Parse one request message into the command it asks for.

    Parameters
    ----------
    data
        The message as received (UTF-8 JSON object).

    Returns
    -------
    ControlRequest
        The request.

    Raises
    ------
    BadRequest
        Not JSON, not an object, an unknown ``op`` or a bad field.
    """
    try:
        req = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise BadRequest(f"not a JSON request: {exc}") from None
    if not isinstance(req, dict):
        raise BadRequest("a request is a JSON object")
    op = req.get("op")
    rid = req.get("id")
    if op == "status":
        return ControlRequest("status", None, "status", rid)
    if op == "move_joints":
        t1, t2 = _vector(req, "joint_angle_rad", 2)
        d, s = _timing(req)
        msg: Message = SetJointTarget((t1, t2), d, s)
        text = f"move joints to {t1:.4f} {t2:.4f} rad {_timing_text(d, s)}"
        return ControlRequest(op, msg, text, rid)
    if op == "move_point":
        x, y, z = _vector(req, "point_m_m", 3)
        branch = _enum_choice(req, "ik_branch", IkBranch, "nearest")
        d, s = _timing(req)
        msg = SetCartesianTarget((x, y, z), branch, d, s)
        text = (
            f"move to point {x:.4f} {y:.4f} {z:.4f} m (frame M, IK {branch.name.lower()}) "
            f"{_timing_text(d, s)}"
        )
        return ControlRequest(op, msg, text, rid)
    if op == "stop":
        kind = _enum_choice(req, "kind", StopKind, "decelerate")
        return ControlRequest(op, Stop(kind), f"stop ({kind.name.lower()})", rid)
    if op == "torque":
        enable = req.get("enable")
        if not isinstance(enable, bool):
            raise BadRequest(f"enable: expected true or false, got {enable!r}")
        return ControlRequest(op, Torque(int(enable)), f"torque {'on' if enable else 'off'}", rid)
    if op == "clear_faults":
        mask, text = _fault_mask(req.get("faults", "all"))
        return ControlRequest(op, ClearFaults(FaultBit(mask)), f"clear faults ({text})", rid)
    raise BadRequest(f"op: expected one of {', '.join(OPS)}, got {op!r}")


# ---------------------------------------------------------------------------- replies (pure)
def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def encode_reply(reply: Mapping[str, Any]) -> bytes:
    """Encode a reply (non-finite numbers become ``null``), at most MAX_MESSAGE_BYTES."""
    data = json.dumps(_json_safe(dict(reply)), allow_nan=False).encode("utf-8")
    if len(data) > MAX_MESSAGE_BYTES:
        cut = {k: reply[k] for k in ("v", "ok", "op", "outcome", "id") if k in reply}
        data = json.dumps({**cut, "error": "reply too long"}).encode("utf-8")
    return data


def _base(op: str | None, request_id: Any, ok: bool, outcome: str) -> dict[str, Any]:
    out: dict[str, Any] = {"v": CONTROL_FORMAT_VERSION, "ok": ok, "op": op, "outcome": outcome}
    if request_id is not None:
        out["id"] = request_id
    return out


def error_reply(op: str | None, request_id: Any, outcome: str, error: str) -> dict[str, Any]:
    """Make a failure reply with a one-line reason."""
    return {**_base(op, request_id, False, outcome), "error": error}


def nack_text(name: str, code: int | None, detail: int | None) -> str:
    """Describe a NACK in one line: code name, what it means, the detail."""
    try:
        nack = NackCode(code) if code is not None else None
    except ValueError:
        nack = None
    label = nack.name if nack is not None else str(code)
    hint = _NACK_HINTS.get(nack) if nack is not None else None
    text = f"firmware refused {name}: {label}"
    if hint:
        text += f" ({hint})"
    if detail:
        text += f", detail {detail}"
    return text


def command_reply(req: ControlRequest, result: CommandResult) -> dict[str, Any]:
    """Make the reply to a command from how it ended on the link."""
    ok = result.outcome is Outcome.ACKED
    out = _base(req.op, req.request_id, ok, result.outcome.value)
    out.update(
        command=result.name,
        seq=result.seq,
        attempts=result.attempts,
        rtt_ms=result.rtt_us / 1000.0,
        # When the answer came, host CLOCK_MONOTONIC µs (the flight log's t_us clock).
        done_us=result.done_us,
    )
    if result.outcome is Outcome.NACKED:
        try:
            code_name = NackCode(result.nack_code).name if result.nack_code is not None else None
        except ValueError:
            code_name = str(result.nack_code)
        out.update(
            nack_code=code_name,
            nack_detail=result.nack_detail,
            error=nack_text(result.name, result.nack_code, result.nack_detail),
        )
    elif result.outcome is Outcome.TIMED_OUT:
        out["error"] = f"no answer from the firmware to {result.name} after {result.attempts} sends"
    elif result.outcome is Outcome.LINK_LOST:
        out["error"] = f"the firmware link went down before {result.name} was answered"
    return out


def _flag_names(bits: int) -> list[str]:
    return [b.name or hex(b.value) for b in FaultBit if bits & b.value]


def _enum_name(cls: type[Any], value: int) -> str:
    try:
        return str(cls(value).name)
    except ValueError:
        return str(value)


def status_reply(loop: DaemonLoop, now_us: int, request_id: Any = None) -> dict[str, Any]:
    """Describe the link, the firmware, the joints and the last correction."""
    link = loop.link
    stats = link.stats(now_us)
    fw = link.firmware
    out = _base("status", request_id, True, "status")
    out["link"] = {
        "state": link.state.value,
        "port": stats.port,
        "firmware": fw.describe() if fw is not None else None,
        "reconnects": stats.reconnects,
        "reboots": stats.reboots,
        "last_rx_age_ms": stats.last_rx_age_us / 1000.0
        if stats.last_rx_age_us is not None
        else None,
        "rtt_p50_ms": stats.rtt.p50_us / 1000.0 if stats.rtt is not None else None,
    }
    st = loop.store.status
    out["firmware"] = (
        {
            "mode": _enum_name(Mode, st.mode),
            "torque_on": bool(st.torque_on),
            "faults_active": _flag_names(st.fault_bits),
            "faults_latched": _flag_names(st.fault_latched),
            "uptime_s": st.uptime_s,
        }
        if st is not None
        else None
    )
    j = loop.store.joint
    out["joints"] = (
        {
            "measured_angle_rad": list(j.measured_angle_rad),
            "planned_angle_rad": list(j.planned_angle_rad),
            "trajectory_id": j.trajectory_id,
            "mode": _enum_name(Mode, j.mode),
            "age_ms": (now_us - j.rx_us) / 1000.0,
        }
        if j is not None
        else None
    )
    c = loop.last_cycle
    out["correction"] = (
        {
            "method": c.correction.method,
            "status": c.correction.status_text,
            "roll_rad": c.output.roll_rad,
            "pitch_rad": c.output.pitch_rad,
            "yaw_rad": c.output.yaw_rad,
            "offset_w_m": list(c.output.offset_w_m),
            "mass_kg": c.output.mass_kg,
            "flags": [f.name for f in type(c.output.flags) if f and f in c.output.flags],
            "age_ms": (now_us - c.output.t_us) / 1000.0,
        }
        if c is not None
        else None
    )
    ls = loop.stats()
    out["loop"] = {
        "cycles": ls.cycles,
        "stale_cycles": ls.stale_cycles,
        "step_errors": ls.step_errors,
    }
    return out


# ---------------------------------------------------------------------------- the socket (shell)
def _check_directory(directory: Path) -> None:
    if not directory.exists():
        try:
            directory.mkdir(mode=0o700)
        except OSError as exc:
            raise ControlSocketError(f"control socket: cannot create {directory}: {exc}") from exc
    st = directory.stat()
    if not stat.S_ISDIR(st.st_mode):
        raise ControlSocketError(f"control socket: {directory} is not a directory")
    if st.st_uid not in (os.geteuid(), 0) or st.st_mode & 0o022:
        raise ControlSocketError(
            f"control socket: {directory} is writable by others or not ours "
            f"(mode {stat.S_IMODE(st.st_mode):04o}, owner uid {st.st_uid}): "
            "use a directory of mode 0700 or 0750"
        )


def _peer(sock: socket.socket) -> tuple[int, int] | None:
    """Return the peer's (pid, uid), or None when the system cannot tell."""
    try:
        pid, uid, _gid = _PEERCRED.unpack(
            sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, _PEERCRED.size)
        )
    except (OSError, AttributeError, struct.error):
        return None
    return pid, uid


def _refuse_live_or_remove_stale(path: Path) -> None:
    try:
        st = path.lstat()
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(st.st_mode):
        raise ControlSocketError(f"control socket: {path} exists and is not a socket")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    probe.settimeout(0.5)
    try:
        probe.connect(str(path))
    except ConnectionRefusedError:
        path.unlink(missing_ok=True)  # a dead daemon's socket: take the path over
        return
    except OSError as exc:
        if exc.errno in (errno.ECONNREFUSED, errno.ENOENT):
            path.unlink(missing_ok=True)
            return
        raise ControlSocketError(f"control socket: {path} is in use ({exc})") from exc
    else:
        peer = _peer(probe)
        who = f" (pid {peer[0]})" if peer is not None else ""
        raise ControlSocketError(
            f"control socket: another uavarm daemon{who} is listening on {path}; "
            "stop it first, or give this one another [daemon] control_socket"
        )
    finally:
        probe.close()


@dataclass
class _Client:
    sock: socket.socket
    peer: tuple[int, int] | None
    active_us: int  # last request or reply
    busy: bool = False  # over max_clients: its request is answered "busy"
    pending: _Pending | None = None


@dataclass
class _Pending:
    request: ControlRequest
    seq: int
    sent_us: int
    deadline_us: int
    who: str = field(default="")


class ControlServer:
    """The control socket, polled from the daemon's cycle.

    Parameters
    ----------
    path
        Where to listen. Its directory is created (mode 0700) when missing and must not be
        writable by others; a stale socket there is replaced, a live one refused.
    max_clients
        Connections served at once; as many again get their request answered ``busy``,
        further ones wait in the listen queue.
    max_accepts_per_poll, max_requests_per_poll
        Bounds on one poll's work.
    idle_timeout_us
        A connection with no request in flight is closed after this long without one.
    safety_timeout_us
        A command unanswered by the link this long after sending is reported ``timed_out``
        by the daemon itself (the link normally ends it much sooner).

    Raises
    ------
    ControlSocketError
        When the socket cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        max_clients: int = 8,
        max_accepts_per_poll: int = 4,
        max_requests_per_poll: int = 8,
        safety_timeout_us: int = 2_000_000,
        idle_timeout_us: int = 10_000_000,
    ) -> None:
        self.path = Path(path)
        self._idle_timeout_us = idle_timeout_us
        self._max_clients = max_clients
        self._max_accepts = max_accepts_per_poll
        self._max_requests = max_requests_per_poll
        self._safety_timeout_us = safety_timeout_us
        self._clients: dict[int, _Client] = {}
        self._results_seen = 0
        self.requests = 0
        self.rejected = 0
        _check_directory(self.path.parent)
        _refuse_live_or_remove_stale(self.path)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            sock.bind(str(self.path))
            os.chmod(self.path, SOCKET_MODE)
            sock.listen(self._max_clients)
            sock.setblocking(False)
        except OSError as exc:
            sock.close()
            raise ControlSocketError(
                f"control socket: cannot listen on {self.path}: {exc}"
            ) from exc
        self._sock: socket.socket | None = sock
        st = self.path.stat()
        self._identity = (st.st_dev, st.st_ino)

    def fileno(self) -> int:
        """Return the listening descriptor (-1 once closed)."""
        return self._sock.fileno() if self._sock is not None else -1

    @property
    def pending(self) -> int:
        """Commands sent and not answered yet."""
        return sum(1 for c in self._clients.values() if c.pending is not None)

    # ------------------------------------------------------------------ polling
    def poll(self, loop: DaemonLoop, now_us: int) -> None:
        """Do this cycle's share: answer finished commands, accept, read requests.

        Never blocks; at most ``max_accepts_per_poll`` connections and
        ``max_requests_per_poll`` requests per call.
        """
        if self._sock is None:
            return
        self._collect_results(loop, now_us)
        self._expire(loop, now_us)
        self._accept(now_us)
        self._read(loop, now_us)

    def _collect_results(self, loop: DaemonLoop, now_us: int) -> None:
        results = loop.command_results
        if len(results) < self._results_seen:  # the loop dropped old results
            self._results_seen = 0
        fresh = results[self._results_seen :]
        self._results_seen = len(results)
        if not fresh or self.pending == 0:
            return
        for client in list(self._clients.values()):
            p = client.pending
            if p is None:
                continue
            for r in fresh:
                if r.seq == p.seq and r.sent_us == p.sent_us:
                    client.pending = None
                    self._log(loop, now_us, p, r.outcome.value + _detail(r))
                    self._send(client, command_reply(p.request, r))
                    break

    def _expire(self, loop: DaemonLoop, now_us: int) -> None:
        for fd, client in list(self._clients.items()):
            p = client.pending
            if p is None:
                if now_us - client.active_us > self._idle_timeout_us:
                    self._drop(fd)
                continue
            if now_us < p.deadline_us:
                continue
            client.pending = None
            self._log(loop, now_us, p, "no outcome from the link: reported timed_out")
            self._send(
                client,
                error_reply(
                    p.request.op,
                    p.request.request_id,
                    Outcome.TIMED_OUT.value,
                    f"no answer from the firmware within {self._safety_timeout_us / 1e6:g} s",
                ),
            )

    def _accept(self, now_us: int) -> None:
        assert self._sock is not None
        for _ in range(self._max_accepts):
            served = sum(1 for c in self._clients.values() if not c.busy)
            if len(self._clients) >= 2 * self._max_clients:
                return  # the rest wait in the listen queue
            try:
                conn, _addr = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. EMFILE: try again next poll
            conn.setblocking(False)
            busy = served >= self._max_clients
            self._clients[conn.fileno()] = _Client(conn, _peer(conn), now_us, busy)

    def _read(self, loop: DaemonLoop, now_us: int) -> None:
        budget = self._max_requests
        for fd, client in list(self._clients.items()):
            if budget <= 0:
                return
            if client.pending is not None:
                continue  # one request at a time per connection; the rest waits in the kernel
            try:
                data = client.sock.recv(MAX_MESSAGE_BYTES + 1)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop(fd)
                continue
            if not data:
                self._drop(fd)  # the client hung up
                continue
            budget -= 1
            client.active_us = now_us
            if client.busy:  # answered only once its request is read: no reset on close
                self.rejected += 1
                self._send(client, error_reply(None, None, "busy", "too many clients"))
                self._drop(fd)
                continue
            self.requests += 1
            self._handle(loop, now_us, client, data)

    def _handle(self, loop: DaemonLoop, now_us: int, client: _Client, data: bytes) -> None:
        if len(data) > MAX_MESSAGE_BYTES:
            self._send(client, error_reply(None, None, "bad_request", "request too long"))
            return
        try:
            req = parse_request(data)
        except BadRequest as exc:
            self._send(client, error_reply(None, None, "bad_request", str(exc)))
            return
        if req.message is None:
            self._send(client, status_reply(loop, now_us, req.request_id))
            return
        who = _who(client.peer)
        try:
            seq = loop.link.send_command(req.message, now_us)
        except LinkDownError:
            text = f"firmware link is {loop.link.state.value}: {req.summary} not sent"
            loop.event(now_us, "control", f"{who}{text}")
            self._send(client, error_reply(req.op, req.request_id, "link_down", text))
            return
        except Exception as exc:  # a client's request must never take the daemon down
            text = f"{req.summary} not sent: {type(exc).__name__}: {exc}"
            loop.event(now_us, "control", f"{who}{text}")
            self._send(client, error_reply(req.op, req.request_id, "error", text))
            return
        client.pending = _Pending(req, seq, now_us, now_us + self._safety_timeout_us, who)

    # ------------------------------------------------------------------ helpers
    def _log(self, loop: DaemonLoop, now_us: int, p: _Pending, outcome: str) -> None:
        assert p.request.message is not None
        name = p.request.message.NAME
        loop.event(now_us, "control", f"{p.who}{p.request.summary}: {name} seq {p.seq} {outcome}")

    def _send(self, client: _Client, reply: Mapping[str, Any]) -> None:
        try:
            client.sock.send(encode_reply(reply))
        except OSError:  # gone, or not reading: it loses its reply, the daemon goes on
            self._drop(client.sock.fileno())

    def _drop(self, fd: int) -> None:
        client = self._clients.pop(fd, None)
        if client is not None:
            client.sock.close()

    def close(self, reason: str = "the daemon stopped before the firmware answered") -> None:
        """Answer what is pending, close every connection and remove the socket (once)."""
        if self._sock is None:
            return
        for fd, client in list(self._clients.items()):
            p = client.pending
            if p is not None:
                self._send(
                    client,
                    error_reply(p.request.op, p.request.request_id, "daemon_stopping", reason),
                )
            self._drop(fd)
        self._sock.close()
        self._sock = None
        with contextlib.suppress(OSError):
            st = self.path.stat()
            if (st.st_dev, st.st_ino) == self._identity:  # still ours, not a successor's
                self.path.unlink()


def _who(peer: tuple[int, int] | None) -> str:
    return f"uid {peer[1]} pid {peer[0]}: " if peer is not None else ""


def _detail(r: CommandResult) -> str:
    if r.outcome is Outcome.NACKED:
        return " " + nack_text(r.name, r.nack_code, r.nack_detail).removeprefix(
            f"firmware refused {r.name}: "
        )
    return f" after {r.attempts} send(s), {r.rtt_us / 1000.0:.1f} ms"
