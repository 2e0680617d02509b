"""``--flight-stack mavlink://CONNECTION[?OPTIONS]``: what the MAVLink adapter is told (pure).

``CONNECTION`` follows pymavlink's connection strings: ``udpin:HOST:PORT`` (listen; PX4 SITL's
offboard link is ``udpin:127.0.0.1:14540``), ``udpout:HOST:PORT`` (send there), ``udp:`` (as
``udpin:``), ``tcp:HOST:PORT`` (connect; ArduPilot SITL ``tcp:127.0.0.1:5760``), or a serial
device ``/dev/ttyACM0:921600`` (also ``/dev/ttyACM0,921600``; baud rate 921600 when omitted).

Options (``&``-separated):

``user=CONNECTION``
    The user's offboard application or ground station (MAVSDK, mavros, QGroundControl), in
    the same conventions: proxy mode. Every message is forwarded both ways; the setpoints
    are corrected.
``hold=1``
    Hold mode: the daemon itself streams a position hold at the autopilot's current target
    with the feed-forward (no offboard application needed). Either ``user=`` or ``hold=1``.
``autopilot=px4|ardupilot``
    Which semantics (modes, parameters); default: from the autopilot's HEARTBEAT.
``sysid=N``, ``compid=N``
    The daemon's own MAVLink ids (default 1 and 191, MAV_COMP_ID_ONBOARD_COMPUTER).
``target=SYS[:COMP]``
    The autopilot's ids (default: the first HEARTBEAT of an autopilot on the link).
``key=FILE``
    MAVLink 2 signing with the 32-byte secret key in FILE (hex or raw; mode 0600/0640):
    what the daemon sends to the autopilot is signed, what it takes from it must be.
``thrust_n=N``
    The airframe's collective thrust at full command, N: turns the application's
    SET_ATTITUDE_TARGET thrust (attitude mode) into newtons (without it the desired thrust is
    not used; the tilt comes from the mass parameter).
``mass=auto|off|param``
    The mass update (thesis 8.4): ``auto`` sends the hover-thrust parameter only when the
    autopilot does not learn it itself, ``off`` never, ``param`` always.
``offboard=1``, ``arm=1``
    Switch the autopilot into offboard / Guided (and arm) after streaming for 1.5 s. Never
    done without being asked.
``user_timeout_ms=N``
    The user's latest setpoint is re-sent with the fresh feed-forward every cycle for this
    long (default 500: PX4's 2 Hz minimum); after that nothing is sent, so the autopilot's
    own offboard-loss failsafe runs.
``rates=0``
    Do not ask the autopilot for its state messages at 100 Hz (MAV_CMD_SET_MESSAGE_INTERVAL).
"""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import parse_qs

from uavarm.host.flightstack.guard import Address

SCHEME = "mavlink://"
DEFAULT_BAUD = 921600
DEFAULT_SYSID = 1
DEFAULT_COMPID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
DEFAULT_USER_TIMEOUT_MS = 500.0
OPTIONS = (
    "user", "hold", "autopilot", "sysid", "compid", "target", "key", "thrust_n", "mass",
    "offboard", "arm", "user_timeout_ms", "rates",
)  # fmt: skip
AUTOPILOTS = ("px4", "ardupilot")
MASS_MODES = ("auto", "off", "param")


class MavlinkSpecError(ValueError):
    """A ``mavlink://`` value that cannot be used (the message says what and why)."""


@dataclass(frozen=True)
class Endpoint:
    """One link in pymavlink's conventions: ``udpin``, ``udpout``, ``tcp`` or ``serial``."""

    kind: str
    address: Address | None = None  # udpin: bind; udpout, tcp: the peer
    device: str = ""  # serial
    baud: int = DEFAULT_BAUD

    def describe(self) -> str:
        """Return the connection string."""
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        assert self.address is not None
        return f"{self.kind}:{self.address[0]}:{self.address[1]}"


@dataclass(frozen=True)
class MavlinkSpec:
    """Everything ``mavlink://...`` says."""

    autopilot_link: Endpoint
    user_link: Endpoint | None = None
    hold: bool = False
    autopilot: str | None = None  # None: from the HEARTBEAT
    sysid: int = DEFAULT_SYSID
    compid: int = DEFAULT_COMPID
    target: tuple[int, int] | None = None
    key_file: str | None = None
    thrust_n: float | None = None
    mass: str = "auto"
    offboard: bool = False
    arm: bool = False
    user_timeout_ms: float = DEFAULT_USER_TIMEOUT_MS
    request_rates: bool = True


def _host_port(text: str, what: str) -> Address:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise MavlinkSpecError(f"{what}: expected HOST:PORT, got {text!r}")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    return (host or "127.0.0.1", int(port))


def parse_endpoint(text: str, what: str = "connection") -> Endpoint:
    """Parse one pymavlink-style connection string.

    Raises
    ------
    MavlinkSpecError
        For an unknown kind, a bad address or baud rate.
    """
    for prefix, kind in (("udpin:", "udpin"), ("udp:", "udpin"), ("udpout:", "udpout"),
                         ("tcp:", "tcp")):  # fmt: skip
        if text.startswith(prefix):
            return Endpoint(kind, _host_port(text[len(prefix) :], f"{what} {text}"))
    if text.startswith("/") or text.startswith("COM"):
        device, baud_text = text, ""
        for sep in (",", ":"):
            head, found, tail = text.rpartition(sep)
            if found and tail.isdigit():
                device, baud_text = head, tail
                break
        baud = int(baud_text) if baud_text else DEFAULT_BAUD
        if baud <= 0:
            raise MavlinkSpecError(f"{what} {text}: baud rate must be positive")
        return Endpoint("serial", device=device, baud=baud)
    raise MavlinkSpecError(
        f"{what} {text!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a "
        "serial device such as /dev/ttyACM0:921600"
    )


def _flag(values: dict[str, list[str]], name: str) -> bool:
    if name not in values:
        return False
    v = values[name][-1].lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    raise MavlinkSpecError(f"{name}={v}: expected 1 or 0")


def _int(values: dict[str, list[str]], name: str, default: int, lo: int, hi: int) -> int:
    if name not in values:
        return default
    v = values[name][-1]
    if not v.isdigit() or not lo <= int(v) <= hi:
        raise MavlinkSpecError(f"{name}={v}: expected an integer {lo}..{hi}")
    return int(v)


def _float(values: dict[str, list[str]], name: str) -> float | None:
    if name not in values:
        return None
    v = values[name][-1]
    try:
        f = float(v)
    except ValueError:
        raise MavlinkSpecError(f"{name}={v}: expected a number") from None
    if not 0.0 < f < 1e6:
        raise MavlinkSpecError(f"{name}={v}: expected a positive number")
    return f


def parse_mavlink_spec(spec: str) -> MavlinkSpec:
    """Parse ``mavlink://CONNECTION[?OPTIONS]`` (module docstring).

    Raises
    ------
    MavlinkSpecError
        For anything that cannot be used, named.
    """
    if not spec.startswith(SCHEME):
        raise MavlinkSpecError(f"expected mavlink://CONNECTION, got {spec!r}")
    body = spec[len(SCHEME) :]
    conn, _, query = body.partition("?")
    if not conn:
        raise MavlinkSpecError(f"{spec}: no connection (e.g. mavlink://udpin:127.0.0.1:14540)")
    values = parse_qs(query, keep_blank_values=True) if query else {}
    unknown = sorted(set(values) - set(OPTIONS))
    if unknown:
        raise MavlinkSpecError(
            f"{spec}: unknown option(s) {', '.join(unknown)}; options: {', '.join(OPTIONS)}"
        )
    link = parse_endpoint(conn, "mavlink://")
    user = parse_endpoint(values["user"][-1], "user=") if "user" in values else None
    hold = _flag(values, "hold")
    if hold and user is not None:
        raise MavlinkSpecError(
            f"{spec}: hold=1 streams the daemon's own setpoints; with user= the offboard "
            "application's are corrected instead: give one of them"
        )
    if not hold and user is None:
        raise MavlinkSpecError(
            f"{spec}: say where the setpoints come from: user=CONNECTION (the offboard "
            "application or ground station, proxy mode) or hold=1 (the daemon holds position)"
        )
    autopilot = values["autopilot"][-1] if "autopilot" in values else None
    if autopilot is not None and autopilot not in AUTOPILOTS:
        raise MavlinkSpecError(f"autopilot={autopilot}: expected one of {', '.join(AUTOPILOTS)}")
    target = None
    if "target" in values:
        text = values["target"][-1]
        parts = text.split(":")
        if len(parts) > 2 or not all(p.isdigit() and 0 < int(p) < 256 for p in parts):
            raise MavlinkSpecError(f"target={text}: expected SYS or SYS:COMP (1..255)")
        target = (int(parts[0]), int(parts[1]) if len(parts) == 2 else 1)
    mass = values["mass"][-1] if "mass" in values else "auto"
    if mass not in MASS_MODES:
        raise MavlinkSpecError(f"mass={mass}: expected one of {', '.join(MASS_MODES)}")
    timeout = _float(values, "user_timeout_ms")
    key = values["key"][-1] if "key" in values else None
    if key == "":
        raise MavlinkSpecError("key=: expected the path of a key file")
    return MavlinkSpec(
        autopilot_link=link,
        user_link=user,
        hold=hold,
        autopilot=autopilot,
        sysid=_int(values, "sysid", DEFAULT_SYSID, 1, 255),
        compid=_int(values, "compid", DEFAULT_COMPID, 1, 255),
        target=target,
        key_file=key,
        thrust_n=_float(values, "thrust_n"),
        mass=mass,
        offboard=_flag(values, "offboard"),
        arm=_flag(values, "arm"),
        user_timeout_ms=DEFAULT_USER_TIMEOUT_MS if timeout is None else timeout,
        request_rates=not ("rates" in values and not _flag(values, "rates")),
    )
