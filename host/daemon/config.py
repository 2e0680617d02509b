"""The daemon's settings: one TOML file for everything the command line takes.

``uavarm daemon --config daemon.toml`` reads ``[daemon]``, ``[link]``, ``[correction]`` (handed
to the correction factory whole) and the shared ``[arm]`` section (``uavarm.config``'s format,
checked here and handed to the factory); any other section, or a key outside a section, is
refused by name. Command-line options override the file. See ``configs/daemon.example.toml``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from uavarm.config import ConfigError, arm_params_from_table, load_toml
from uavarm.host.daemon.safety import mass_band_kg
from uavarm.host.link.session import LinkConfig
from uavarm.protocol.messages import PARAMS_BY_NAME

# The firmware's heartbeat_timeout_ms as it ships (protocol/schema.toml).
FIRMWARE_HEARTBEAT_TIMEOUT_MS = float(PARAMS_BY_NAME["heartbeat_timeout_ms"].default)
# Heartbeats per firmware heartbeat timeout at least: two may be lost in a row (a burst of
# line noise, a USB hiccup) without the firmware closing the session.
HEARTBEATS_PER_TIMEOUT = 3


class StopPolicy(enum.Enum):
    """What the daemon tells the arm when it stops."""

    HOLD = "hold"  # STOP (decelerate) and hold position, torque stays on
    TORQUE_OFF = "torque_off"  # servo torque off: the arm hangs limp
    NONE = "none"  # leave the arm as it is (the firmware's heartbeat failsafe applies)


@dataclass(frozen=True)
class DaemonConfig:
    """Everything ``uavarm daemon`` can be told."""

    port: str = "auto"
    baudrate: int = 115200
    model: str | None = None
    flight_stack: str = "udp://127.0.0.1:14650"
    log_dir: str = "flight-logs"
    rate_hz: float = 100.0
    stale_ms: float = 50.0
    on_stop: StopPolicy = StopPolicy.HOLD
    stop_timeout_ms: float = 500.0
    # Cycle as soon as a WRENCH arrives (lowest latency), else on the fixed grid only.
    cycle_on_wrench: bool = True
    # The safety limits on what is published, enforced last by the shell (the methods' own
    # clamps are shaping): the tilt magnitude of roll and pitch together, the yaw addition,
    # each axis of the position offset.
    max_tilt_deg: float = 5.0
    max_yaw_deg: float = 10.0
    max_offset_m: float = 0.5
    # After a switch-off for a non-finite input or a failing step: every input and answer
    # usable this long before the correction resumes.
    recover_s: float = 1.0
    # The flight-stack adapter may bind an address other than the loopback.
    allow_remote: bool = False
    link_log_hz: float = 10.0
    # The control socket (`uavarm arm move` etc.); None: control.default_control_socket().
    control_socket: str | None = None
    heartbeat_hz: float = 20.0
    command_timeout_ms: float = 50.0
    command_retries: int = 3
    # The firmware's heartbeat_timeout_ms parameter (as set on the board): the heartbeat
    # must come at least HEARTBEATS_PER_TIMEOUT times within it.
    firmware_heartbeat_timeout_ms: float = FIRMWARE_HEARTBEAT_TIMEOUT_MS
    correction: Mapping[str, Any] = field(default_factory=dict)
    # The [arm] table as written (checked on loading; empty: the default arm).
    arm: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = (
            ("rate_hz", 1.0 <= self.rate_hz <= 1000.0),
            ("stale_ms", 0.0 < self.stale_ms <= 10_000.0),
            ("stop_timeout_ms", 0.0 <= self.stop_timeout_ms <= 10_000.0),
            ("max_tilt_deg", 0.0 <= self.max_tilt_deg <= 45.0),
            ("max_yaw_deg", 0.0 <= self.max_yaw_deg <= 180.0),
            ("max_offset_m", 0.0 <= self.max_offset_m <= 5.0),
            ("recover_s", 0.0 <= self.recover_s <= 60.0),
            ("firmware_heartbeat_timeout_ms", 20.0 <= self.firmware_heartbeat_timeout_ms <= 1e4),
            ("link_log_hz", 0.0 <= self.link_log_hz <= 100.0),
            ("heartbeat_hz", 0.1 <= self.heartbeat_hz <= 1000.0),
            ("command_timeout_ms", 1.0 <= self.command_timeout_ms <= 10_000.0),
            ("command_retries", 0 <= self.command_retries <= 100),
            ("baudrate", self.baudrate > 0 and self.baudrate != 1200),
        )
        for name, ok in checks:
            value = getattr(self, name)
            if not ok or (isinstance(value, float) and not math.isfinite(value)):
                raise ConfigError(f"daemon: {name} = {value!r} is out of range")
        period_ms = 1000.0 / self.heartbeat_hz
        timeout_ms = self.firmware_heartbeat_timeout_ms
        if period_ms * HEARTBEATS_PER_TIMEOUT > timeout_ms:
            raise ConfigError(
                f"[link] heartbeat_hz = {self.heartbeat_hz:g} (one every {period_ms:g} ms) is "
                f"too slow for the firmware's heartbeat_timeout_ms = {timeout_ms:g}: it closes "
                f"the session unless {HEARTBEATS_PER_TIMEOUT} heartbeats fit in the timeout "
                f"(heartbeat_hz >= {HEARTBEATS_PER_TIMEOUT * 1000.0 / timeout_ms:g})"
            )
        try:
            LinkConfig(heartbeat_hz=self.heartbeat_hz)
        except ValueError as exc:
            raise ConfigError(f"[link] {exc}") from None

    def mass_band_kg(self) -> tuple[float, float] | None:
        """Return the plausible mass parameter from the configured masses (None: no UAV mass).

        ``[correction] uav_mass_kg`` with the arm's masses (``[correction] arm_mass_kg`` and
        ``payload_kg``, else ``[arm]`` m1 + m2 and m3): see
        :func:`uavarm.host.daemon.safety.mass_band_kg`.
        """
        c = self.correction

        def number(key: str) -> float | None:
            v = c.get(key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                return None
            return float(v)

        uav = number("uav_mass_kg")
        if uav is None or uav <= 0.0:
            return None
        arm = arm_params_from_table(dict(self.arm))
        arm_kg = number("arm_mass_kg")
        payload = number("payload_kg")
        return mass_band_kg(
            uav,
            arm.m1_kg + arm.m2_kg if arm_kg is None else arm_kg,
            arm.m3_kg if payload is None else payload,
        )


# TOML section -> keys it may hold (the [correction] table is passed through whole).
_SECTIONS = {
    "daemon": (
        "port",
        "baudrate",
        "model",
        "flight_stack",
        "log_dir",
        "rate_hz",
        "stale_ms",
        "on_stop",
        "stop_timeout_ms",
        "cycle_on_wrench",
        "max_tilt_deg",
        "max_yaw_deg",
        "max_offset_m",
        "recover_s",
        "allow_remote",
        "link_log_hz",
        "control_socket",
    ),
    "link": (
        "heartbeat_hz",
        "command_timeout_ms",
        "command_retries",
        "firmware_heartbeat_timeout_ms",
    ),
}


def _coerce(name: str, value: Any, where: str) -> Any:
    kinds = {f.name: f.type for f in fields(DaemonConfig)}
    kind = str(kinds[name])
    if name == "on_stop":
        try:
            return StopPolicy(value)
        except ValueError:
            choices = ", ".join(p.value for p in StopPolicy)
            raise ConfigError(f"{where}.on_stop: {value!r} is not one of {choices}") from None
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}.{name}: expected true or false, got {value!r}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}.{name}: expected an integer, got {value!r}")
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}.{name}: expected a number, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise ConfigError(f"{where}.{name}: expected text, got {value!r}")
    return value


# Sections handed on whole: to the correction factory, and the shared arm description.
_PASSED_ON = ("correction", "arm")


def _check_layout(table: Mapping[str, Any]) -> None:
    sections = (*_SECTIONS, *_PASSED_ON)
    legal = ", ".join(f"[{name}]" for name in sections)
    for name, value in table.items():
        if name in sections:
            if not isinstance(value, dict):
                raise ConfigError(f"[{name}] must be a table")
        elif isinstance(value, dict):
            raise ConfigError(f"unknown section [{name}]; the daemon's sections: {legal}")
        else:
            raise ConfigError(f"key {name!r} outside any section; the daemon's sections: {legal}")


def config_from_table(table: Mapping[str, Any], base: Path | None = None) -> DaemonConfig:
    """Build the config from a parsed TOML document; paths are relative to ``base``.

    Raises
    ------
    ConfigError
        An unknown section or key, a key outside a section, a wrong type or range.
    """
    _check_layout(table)
    values: dict[str, Any] = {}
    for section, keys in _SECTIONS.items():
        sub = table.get(section, {})
        if not isinstance(sub, dict):
            raise ConfigError(f"[{section}] must be a table")
        unknown = sorted(set(sub) - set(keys))
        if unknown:
            raise ConfigError(f"[{section}]: unknown key(s) {', '.join(unknown)}")
        for key, value in sub.items():
            values[key] = _coerce(key, value, section)
    values["correction"] = dict(table.get("correction", {}))
    arm = dict(table.get("arm", {}))
    arm_params_from_table(arm)  # refuse a bad [arm] now, with its key named
    values["arm"] = arm
    if base is not None:
        for key in ("model", "log_dir", "control_socket"):
            if key in values and not Path(values[key]).is_absolute():
                values[key] = str(base / values[key])
    return DaemonConfig(**values)


def load_daemon_config(path: str | Path | None) -> DaemonConfig:
    """Read a daemon TOML file (None: the defaults)."""
    if path is None:
        return DaemonConfig()
    p = Path(path)
    return config_from_table(load_toml(p), base=p.parent)


def with_overrides(config: DaemonConfig, **overrides: Any) -> DaemonConfig:
    """Apply command-line values; None means "not given"."""
    given = {k: v for k, v in overrides.items() if v is not None}
    if "on_stop" in given and not isinstance(given["on_stop"], StopPolicy):
        given["on_stop"] = _coerce("on_stop", given["on_stop"], "--on-stop")
    return replace(config, **given)


def config_to_tables(config: DaemonConfig) -> dict[str, dict[str, Any]]:
    """Return the settings as the TOML tables :func:`config_from_table` reads back.

    Each key goes into its section, enums by value, paths made absolute (in a file they
    were relative to the file's directory); the passed-on tables go whole.
    """
    section_of = {key: name for name, keys in _SECTIONS.items() for key in keys}
    tables: dict[str, dict[str, Any]] = {name: {} for name in _SECTIONS}
    for f in fields(config):
        value = getattr(config, f.name)
        if isinstance(value, Mapping):
            tables[f.name] = dict(value)
            continue
        if isinstance(value, enum.Enum):
            value = value.value
        if f.name in ("model", "log_dir", "control_socket") and value is not None:
            value = str(Path(value).absolute())
        tables.setdefault(section_of.get(f.name, "daemon"), {})[f.name] = value
    return tables
