"""The single TOML configuration format shared by ``uavarm sim`` and ``uavarm arm``.

This module owns the ``[arm]`` section (geometry, masses, joints); the simulator adds its
sections (``[uav]``, ``[controller]``, ``[sensors]``, ``[maneuvers]``...) next to it.
:class:`ArmParams` has the fields of the firmware's parameters with ``struct = "arm"`` in
``protocol/schema.toml``, and their defaults are the schema's, read from the generated
parameter table (the thesis's numbers where it gives them: base 0.125 kg, joint-2 belt stage
3:8). The one spelling that differs is kept for the files users already write: ``[arm]
base_size_m = [width, depth, height]`` sets ``base_width_m``, ``base_depth_m`` and
``base_height_m`` (:data:`TOML_ALIASES`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

from uavarm.protocol.messages import PARAM_FIELDS, param_defaults

# The schema's defaults of the [arm] fields, by field path ("l1_m", "joint1.min_rad").
_ARM = param_defaults(PARAM_FIELDS["arm"])


class ConfigError(ValueError):
    """A configuration file is malformed or holds an out-of-range value."""


@dataclass(frozen=True)
class JointParams:
    """One joint: limits in joint radians and how the servo drives it.

    ``ArmParams`` gives each joint the schema's defaults (``joint1.*``, ``joint2.*``).
    """

    servo_id: int
    min_rad: float
    max_rad: float
    # Servo shaft angle per joint angle (joint 2: 8/3 for the thesis's 3:8 belt stage).
    gear_ratio: float
    # Joint angle when the servo is at mid-travel (tick 512 of 0..1023 = 0..300 deg).
    center_rad: float
    # +1 when servo ticks grow with the joint angle, -1 otherwise.
    direction: int


def _joint_defaults(name: str) -> JointParams:
    """Return joint ``name`` ("joint1") with the schema's defaults."""
    prefix = f"{name}."
    return JointParams(**{k[len(prefix):]: v for k, v in _ARM.items() if k.startswith(prefix)})


@dataclass(frozen=True)
class ArmParams:
    """Geometry and masses of the 2-DOF arm (thesis fig. 4); SI units, frame B is z-up.

    Frame M has the axes of the UAV body frame B and its origin ``l1_m`` below B's origin
    (the arm hangs under the UAV). Joint 1 turns about z_M, joint 2 swings the link; the
    link points straight down at ``theta2 = pi``.
    """

    l1_m: float = _ARM["l1_m"]
    l2_m: float = _ARM["l2_m"]
    m1_kg: float = _ARM["m1_kg"]  # base and first link (thesis)
    m2_kg: float = _ARM["m2_kg"]  # second link: a rod, centre of mass at l2/2
    m3_kg: float = _ARM["m3_kg"]  # payload at the end-effector
    payload_radius_m: float = _ARM["payload_radius_m"]  # 0: point mass; > 0: solid sphere
    link_radius_m: float = _ARM["link_radius_m"]
    base_width_m: float = _ARM["base_width_m"]  # base box along x_M
    base_depth_m: float = _ARM["base_depth_m"]  # along y_M
    base_height_m: float = _ARM["base_height_m"]  # along z_M
    joint1: JointParams = field(default_factory=lambda: _joint_defaults("joint1"))
    # 300 deg of servo travel through the 8/3 stage: 112.5 deg of joint travel about pi.
    joint2: JointParams = field(default_factory=lambda: _joint_defaults("joint2"))


# [arm] keys users write that are spelled otherwise in ArmParams (and the schema): the key and
# the fields its values set, in order. Mapped here only.
TOML_ALIASES: dict[str, tuple[str, ...]] = {
    "base_size_m": ("base_width_m", "base_depth_m", "base_height_m"),
}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _checked(hint: Any, value: Any, where: str) -> Any:
    """Return ``value`` converted to the field type ``hint``; ConfigError when it is not one.

    Numbers are TOML integers or floats (never booleans, never strings) and finite; an
    ``int`` field takes integers only; a tuple of numbers is an array of that length.
    """
    if hint is float:
        if not _is_number(value):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if get_origin(hint) is tuple:
        items = get_args(hint)
        if not isinstance(value, list) or len(value) != len(items):
            raise ConfigError(f"{where}: expected an array of {len(items)} numbers, got {value!r}")
        pairs = enumerate(zip(items, value, strict=True))
        return tuple(_checked(h, v, f"{where}[{i}]") for i, (h, v) in pairs)
    return value


def _build(cls: Any, table: dict[str, Any], where: str, base: Any = None) -> Any:
    """Return ``base`` (default: ``cls()``) with the values of ``table``, type-checked."""
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}")
    hints = get_type_hints(cls)
    values: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            raise ConfigError(f"{where}.{key}: expected a value, got a table")
        values[key] = _checked(hints[key], value, f"{where}.{key}")
    start = cls() if base is None else base
    try:
        return replace(start, **values) if values else start
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _unalias(table: dict[str, Any]) -> dict[str, Any]:
    """``table`` with each :data:`TOML_ALIASES` key replaced by the fields it sets."""
    out = dict(table)
    for key, names in TOML_ALIASES.items():
        if key not in out:
            continue
        both = sorted(set(names) & set(out))
        if both:
            raise ConfigError(f"arm.{key}: give it or {', '.join(both)}, not both")
        hint = tuple.__class_getitem__((float,) * len(names))  # tuple[float, float, ...]
        values = _checked(hint, out.pop(key), f"arm.{key}")
        out.update(zip(names, values, strict=True))
    return out


def arm_params_from_table(table: dict[str, Any]) -> ArmParams:
    """Build :class:`ArmParams` from the ``[arm]`` table of a config file."""
    base = ArmParams()
    scalars = _unalias({k: v for k, v in table.items() if k not in ("joint1", "joint2")})
    arm: ArmParams = _build(ArmParams, scalars, "arm")
    for name in ("joint1", "joint2"):
        if name in table:
            joint_table = table[name]
            if not isinstance(joint_table, dict):
                raise ConfigError(f"arm.{name}: expected a table")
            default: JointParams = getattr(base, name)
            joint = _build(JointParams, joint_table, f"arm.{name}", default)
            arm = replace(arm, joint1=joint) if name == "joint1" else replace(arm, joint2=joint)
    _validate_arm(arm)
    return arm


def _validate_arm(arm: ArmParams) -> None:
    positive = ("l2_m", "m1_kg", "m2_kg")
    for name in positive:
        value = getattr(arm, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"arm.{name} must be a positive number, got {value!r}")
    for name in ("l1_m", "m3_kg", "payload_radius_m", "link_radius_m"):
        value = getattr(arm, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise ConfigError(f"arm.{name} must be >= 0, got {value!r}")
    for jname in ("joint1", "joint2"):
        joint: JointParams = getattr(arm, jname)
        if not joint.min_rad < joint.max_rad:
            raise ConfigError(f"arm.{jname}: min_rad must be below max_rad")
        if joint.direction not in (-1, 1):
            raise ConfigError(f"arm.{jname}.direction must be +1 or -1")
        if joint.gear_ratio <= 0.0:
            raise ConfigError(f"arm.{jname}.gear_ratio must be positive")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file, with a clear error for a missing or malformed file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ConfigError(f"config file not found: {p}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a TOML file (not UTF-8 text: {exc.reason})") from exc


def load_arm_params(path: str | Path | None) -> ArmParams:
    """Arm parameters from a config file's ``[arm]`` table, or the defaults when ``None``."""
    if path is None:
        return ArmParams()
    table = load_toml(path).get("arm", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [arm] must be a table")
    return arm_params_from_table(table)
