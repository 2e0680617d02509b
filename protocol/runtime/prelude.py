"""What every generated message class shares: errors, field and parameter specs, the codec.

The generated ``protocol/messages.py`` imports this module; a generated class only states its
layout (``_STRUCT``, ``FIELDS``) and how its fields flatten to the ``struct`` values and back
(``_flat``, ``_from_values``).
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Self


class EncodeError(ValueError):
    """A message cannot be encoded: a value does not fit its field."""


class DecodeError(ValueError):
    """A body cannot be decoded: its length is wrong for the message."""


class Direction(enum.IntEnum):
    """Who sends a message."""

    HOST_TO_FW = 0
    FW_TO_HOST = 1


class OpenEnum(enum.IntEnum):
    """Base of the schema's enums: an IntEnum that also holds the values it does not name.

    A message field typed with an enum holds a member of it; a value the schema does not name
    (a bad value sent on purpose to test a refusal, a newer peer's value) becomes a
    pseudo-member ``UNKNOWN_<value>``: it encodes as its number, compares equal to it and is
    not among the members (``value in set(Mode)`` is False), so checks keep working and
    decoding never fails on it.
    """

    @classmethod
    def _missing_(cls, value: object) -> OpenEnum | None:
        if not isinstance(value, int) or isinstance(value, bool):
            return None
        member = int.__new__(cls, value)
        member._name_ = f"UNKNOWN_{value}"
        member._value_ = value
        return member

    @classmethod
    def is_member(cls, value: int) -> bool:
        """Tell whether ``value`` is one the schema names."""
        return value in cls._value2member_map_


@dataclass(frozen=True)
class FieldSpec:
    """Description of one message field, from the schema."""

    name: str
    scalar: str  # u8 u16 u32 i8 i16 i32 f32
    count: int  # 0: scalar; N: fixed array of N
    unit: str
    doc: str
    enum: str | None
    flags: str | None
    text: bool
    offset: int  # byte offset in the body or struct (the C++ codec's k<Field>Offset)
    struct: str | None = None  # a nested struct's name (STRUCTS); scalar "" and count 0


@dataclass(frozen=True)
class ParamSpec:
    """One firmware parameter, from the schema (values travel as float32)."""

    id: int
    name: str
    type: enum.IntEnum  # a ParamType member
    unit: str
    default: float  # exactly as the schema writes it (the firmware holds float32 of it)
    min: float  # float32 values
    max: float
    doc: str
    enum: str | None
    struct: str  # where it goes: "arm", "motion", "uav" or "app"
    field: str  # the field there: "joint1.min_rad", "max_vel_rad_s[0]"
    policy: str  # when SET_PARAM may change it: "any_time" or "torque_off_only"
    nonzero: bool = False  # 0 is refused although within min..max
    less_than: str | None = None  # the parameter it must stay below


def field_value(obj: object, path: str) -> Any:
    """Read ``path`` (``joint1.min_rad``, ``max_vel_rad_s[0]``) from ``obj``'s attributes."""
    value: Any = obj
    for part in path.split("."):
        name, _, index = part.partition("[")
        value = getattr(value, name)
        if index:
            value = value[int(index.rstrip("]"))]
    return value


def param_defaults(fields: Mapping[str, ParamSpec]) -> dict[str, Any]:
    """Return each field path's default (a ``PARAM_FIELDS`` entry: one destination's)."""
    return {path: spec.default for path, spec in fields.items()}


def param_values(
    fields: Mapping[str, ParamSpec], obj: object, policy: str | None = None
) -> list[tuple[int, float]]:
    """Return ``(parameter id, value)`` for each field of ``obj`` a parameter maps to.

    ``fields`` is one destination's ``PARAM_FIELDS`` entry; ``policy`` keeps only the
    parameters with that policy (``"any_time"``: those SET_PARAM takes with torque on).
    In parameter-id order: what a SET_PARAM sequence that configures ``obj`` sends.
    """
    specs = sorted(fields.values(), key=lambda s: s.id)
    return [
        (s.id, float(field_value(obj, s.field)))
        for s in specs
        if policy is None or s.policy == policy
    ]


def check_array(msg: str, name: str, value: tuple[Any, ...], count: int) -> None:
    """Raise :class:`EncodeError` unless ``value`` is a tuple or list of ``count`` items."""
    if not isinstance(value, tuple | list) or len(value) != count:
        raise EncodeError(f"{msg}.{name}: needs exactly {count} values, got {value!r}")


def check_text(msg: str, name: str, value: bytes, count: int) -> None:
    """Raise :class:`EncodeError` unless ``value`` is at most ``count`` bytes."""
    if not isinstance(value, bytes | bytearray) or len(value) > count:
        raise EncodeError(f"{msg}.{name}: needs at most {count} bytes, got {value!r}")


class Struct:
    """Base of the schema's structs: a group of fields a message holds as one value.

    On the wire a struct is its fields in place; the enclosing message packs and unpacks
    them with its own ``_STRUCT``, through ``_flat`` and ``_from_values``.
    """

    NAME: ClassVar[str]
    SIZE: ClassVar[int]
    FIELDS: ClassVar[tuple[FieldSpec, ...]]

    def _flat(self) -> tuple[Any, ...]:
        raise NotImplementedError

    @classmethod
    def _from_values(cls, v: tuple[Any, ...], i: int) -> Self:
        """Build the struct from the unpacked values ``v[i:]``."""
        raise NotImplementedError


class Message:
    """Base of every message: the body codec, driven by each class's ``_STRUCT``."""

    MSG_ID: ClassVar[int]
    NAME: ClassVar[str]
    DIRECTION: ClassVar[Direction]
    REPLY: ClassVar[str | None]
    BODY_BYTES: ClassVar[int]
    FIELDS: ClassVar[tuple[FieldSpec, ...]]
    _STRUCT: ClassVar[struct.Struct]

    def _flat(self) -> tuple[Any, ...]:
        raise NotImplementedError

    @classmethod
    def _from_values(cls, v: tuple[Any, ...]) -> Self:
        raise NotImplementedError

    def encode_body(self) -> bytes:
        """Encode the body (little-endian, packed).

        Returns
        -------
        bytes
            Exactly ``BODY_BYTES`` bytes.

        Raises
        ------
        EncodeError
            A value does not fit its field (wrong array length, integer out of range, a float
            too large for float32, a wrong type).
        """
        try:
            return self._STRUCT.pack(*self._flat())
        except (struct.error, OverflowError, TypeError) as exc:
            raise EncodeError(f"{self.NAME}: {exc}") from exc

    @classmethod
    def decode_body(cls, body: bytes | bytearray | memoryview) -> Self:
        """Decode a body.

        Parameters
        ----------
        body
            Exactly ``BODY_BYTES`` bytes.

        Returns
        -------
        Self
            The message; floats are the float32 values widened to Python floats.

        Raises
        ------
        DecodeError
            The body has the wrong length.
        """
        if len(body) != cls.BODY_BYTES:
            raise DecodeError(f"{cls.NAME}: body is {len(body)} bytes, expected {cls.BODY_BYTES}")
        return cls._from_values(cls._STRUCT.unpack(bytes(body)))
