"""Load and validate ``protocol/schema.toml`` into typed, frozen objects; compute the schema hash.

Everything the generators emit comes from the :class:`Schema` returned by :func:`load_schema`,
so a schema error is reported once, here, with the place it occurred.
"""

from __future__ import annotations

import hashlib
import math
import re
import struct
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA_PATH = Path(__file__).resolve().parent / "schema.toml"

HEADER_BYTES = 4  # version u8, message id u8, sequence u16
CRC_BYTES = 4  # CRC-32C

# Scalar wire types: size in bytes, struct format letter, C++ type, integer range (None: float).
SCALARS: dict[str, tuple[int, str, str, tuple[int, int] | None]] = {
    "u8": (1, "B", "uint8_t", (0, 0xFF)),
    "u16": (2, "H", "uint16_t", (0, 0xFFFF)),
    "u32": (4, "I", "uint32_t", (0, 0xFFFFFFFF)),
    "i8": (1, "b", "int8_t", (-0x80, 0x7F)),
    "i16": (2, "h", "int16_t", (-0x8000, 0x7FFF)),
    "i32": (4, "i", "int32_t", (-0x80000000, 0x7FFFFFFF)),
    "f32": (4, "f", "float", None),
}

DIRECTIONS = ("host_to_fw", "fw_to_host")
PARAM_TYPES = ("u8", "i8", "u16", "u32", "f32")
# Where a parameter goes (docs in schema.toml): the groups the generated loaders fill.
PARAM_STRUCTS = ("arm", "motion", "uav", "app")
# When SET_PARAM may change a parameter.
PARAM_POLICIES = ("any_time", "torque_off_only")
_PATH_RE = re.compile(r"^[a-z][a-z0-9_]*(\[[0-9]+\])?(\.[a-z][a-z0-9_]*(\[[0-9]+\])?)*$")
_NAME_RE = re.compile(r"^[A-Z][A-Z0-9_]*$")
_FIELD_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_TYPE_RE = re.compile(r"^(u8|u16|u32|i8|i16|i32|f32)(?:\[([0-9]+)\])?$")


class SchemaError(ValueError):
    """The schema file is malformed or inconsistent."""


@dataclass(frozen=True)
class Constant:
    """A named number both sides share."""

    name: str
    value: int
    type: str
    doc: str


@dataclass(frozen=True)
class EnumValue:
    """One member of an enumeration."""

    name: str
    value: int
    doc: str


@dataclass(frozen=True)
class Enum:
    """An enumeration (or, with ``flags``, a set of bits)."""

    name: str
    type: str
    flags: bool
    doc: str
    values: tuple[EnumValue, ...]


@dataclass(frozen=True)
class Field:
    """One field of a message body or of a struct: a scalar, a fixed array or a struct."""

    name: str
    scalar: str  # u8 ... f32; "" for a struct field
    count: int  # 0: a scalar; N: a fixed array of N
    unit: str
    doc: str
    enum: str | None
    flags: str | None
    text: bool
    struct: Struct | None = None  # a nested struct: on the wire, its fields in place

    @property
    def type_text(self) -> str:
        """The type as written in the schema (``f32[3]``, or the struct's name)."""
        if self.struct is not None:
            return self.struct.name
        return f"{self.scalar}[{self.count}]" if self.count else self.scalar

    @property
    def size(self) -> int:
        """Bytes on the wire."""
        if self.struct is not None:
            return self.struct.size
        return SCALARS[self.scalar][0] * max(self.count, 1)


@dataclass(frozen=True)
class Leaf:
    """A scalar or array field reached through the structs that contain it."""

    path: str  # dotted: "planned.force_b_n"
    field: Field
    offset: int  # in the enclosing message body (or outermost struct)


@dataclass(frozen=True)
class Struct:
    """A group of fields a message may use (more than once): a layout grouping only."""

    name: str
    doc: str
    fields: tuple[Field, ...]

    @property
    def size(self) -> int:
        """Bytes on the wire."""
        return sum(f.size for f in self.fields)

    @property
    def offsets(self) -> tuple[int, ...]:
        """Byte offset of each field from the start of the struct."""
        return field_offsets(self.fields)


@dataclass(frozen=True)
class Message:
    """One message type."""

    id: int
    name: str
    direction: str
    reply: str | None
    doc: str
    fields: tuple[Field, ...]

    @property
    def body_bytes(self) -> int:
        """Exact body length; every message has a fixed length."""
        return sum(f.size for f in self.fields)

    @property
    def offsets(self) -> tuple[int, ...]:
        """Byte offset of each field in the body (packed, in field order)."""
        return field_offsets(self.fields)

    @property
    def leaves(self) -> tuple[Leaf, ...]:
        """Every scalar and array field, structs flattened, in wire order."""
        return leaves(self.fields)

    @property
    def class_name(self) -> str:
        """CamelCase name used for the Python dataclass and the C++ struct."""
        return "".join(part.capitalize() for part in self.name.split("_"))


@dataclass(frozen=True)
class Param:
    """One firmware parameter: its wire identity, limits, the one default, where it goes."""

    id: int
    name: str
    type: str
    unit: str
    default: float  # as written in the schema (the firmware holds float32 of an f32 one)
    min: float  # float32 values for an f32 parameter
    max: float
    doc: str
    enum: str | None
    struct: str  # destination group: one of PARAM_STRUCTS
    field: str  # dotted path in it, [i] for an array element: "joint1.min_rad"
    policy: str  # one of PARAM_POLICIES
    nonzero: bool = False  # 0 is refused although within min..max
    less_than: str | None = None  # the parameter this one must stay below


@dataclass(frozen=True)
class Schema:
    """The whole validated schema."""

    version: int
    max_body_bytes: int
    constants: tuple[Constant, ...]
    enums: tuple[Enum, ...]
    structs: tuple[Struct, ...]
    messages: tuple[Message, ...]
    params: tuple[Param, ...]

    @property
    def max_frame_bytes(self) -> int:
        """Largest frame before COBS: header, body, CRC."""
        return HEADER_BYTES + self.max_body_bytes + CRC_BYTES

    @property
    def max_encoded_bytes(self) -> int:
        """Largest COBS encoding of a frame (one overhead byte per 254 plus one), no 0x00."""
        return cobs_max_encoded(self.max_frame_bytes)

    @property
    def max_wire_bytes(self) -> int:
        """Largest frame on the wire, with its 0x00 delimiter."""
        return self.max_encoded_bytes + 1

    def canonical_text(self) -> str:
        """Return the text the schema hash covers (what changes the meaning of bytes)."""
        lines = [f"uavarm-protocol {self.version} max_body {self.max_body_bytes} crc32c"]
        for c in self.constants:
            lines.append(f"const {c.name} {c.type} {c.value}")
        for e in self.enums:
            lines.append(f"enum {e.name} {e.type} {'flags' if e.flags else 'values'}")
            lines.extend(f" {v.name} {v.value}" for v in e.values)
        for st in self.structs:
            lines.append(f"struct {st.name}")
            lines.extend(_canonical_field(f) for f in st.fields)
        for m in self.messages:
            lines.append(f"msg {m.id} {m.name} {m.direction}")
            lines.extend(_canonical_field(f) for f in m.fields)
        for p in self.params:
            lines.append(f"param {p.id} {p.name} {p.type}")
        return "\n".join(lines) + "\n"

    @property
    def schema_hash(self) -> int:
        """Low 32 bits of SHA-256 of :meth:`canonical_text` (the digest as a big-endian number)."""
        digest = hashlib.sha256(self.canonical_text().encode("ascii")).digest()
        return int.from_bytes(digest[-4:], "big")

    def enum(self, name: str) -> Enum:
        """Return the enumeration called ``name``."""
        for e in self.enums:
            if e.name == name:
                return e
        raise KeyError(name)


def _canonical_field(f: Field) -> str:
    if f.struct is not None:
        return f" {f.name} struct={f.struct.name}"
    kind = f" enum={f.enum}" if f.enum else (f" flags={f.flags}" if f.flags else "")
    return f" {f.name} {f.type_text}{kind}"


def leaves(fields: tuple[Field, ...], prefix: str = "", base: int = 0) -> tuple[Leaf, ...]:
    """Flatten ``fields`` (structs recursively) into their scalar and array leaves."""
    out: list[Leaf] = []
    for f, at in zip(fields, field_offsets(fields), strict=True):
        if f.struct is not None:
            out.extend(leaves(f.struct.fields, f"{prefix}{f.name}.", base + at))
        else:
            out.append(Leaf(f"{prefix}{f.name}", f, base + at))
    return tuple(out)


def _struct_names(fields: tuple[Field, ...]) -> set[str]:
    """Names of the structs ``fields`` use, directly or through other structs."""
    out: set[str] = set()
    for f in fields:
        if f.struct is not None:
            out |= {f.struct.name} | _struct_names(f.struct.fields)
    return out


def field_offsets(fields: tuple[Field, ...]) -> tuple[int, ...]:
    """Byte offset of each of ``fields`` laid out packed, in order, from 0."""
    out: list[int] = []
    at = 0
    for f in fields:
        out.append(at)
        at += f.size
    return tuple(out)


def cobs_max_encoded(n: int) -> int:
    """Worst-case COBS output length for ``n`` input bytes, without the delimiter."""
    return n + 1 + n // 254


def f32(x: float) -> float:
    """``x`` rounded to the nearest float32."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def f32_text(x: float) -> str:
    """Return the shortest decimal text that reads back as the same float32 as ``x``."""
    target = f32(x)
    for digits in range(1, 10):
        text = f"{target:.{digits}g}"
        if f32(float(text)) == target:
            return text
    return f"{target:.9g}"


def _req(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise SchemaError(f"{where}: missing key '{key}'")
    value = table[key]
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise SchemaError(f"{where}.{key}: wrong type {type(value).__name__}")
    return value


def _check_keys(table: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SchemaError(f"{where}: unknown key(s) {', '.join(unknown)}")


def _parse_enum(raw: dict[str, Any], where: str) -> Enum:
    _check_keys(raw, {"name", "type", "flags", "doc", "values"}, where)
    name = _req(raw, "name", str, where)
    if not re.match(r"^[A-Z][A-Za-z0-9]*$", name):
        raise SchemaError(f"{where}: enum name '{name}' must be CamelCase")
    typ = _req(raw, "type", str, where)
    if typ not in ("u8", "u16", "u32"):
        raise SchemaError(f"{where}: enum type must be u8, u16 or u32")
    flags = bool(raw.get("flags", False))
    values: list[EnumValue] = []
    hi = SCALARS[typ][3]
    assert hi is not None
    for i, rv in enumerate(_req(raw, "values", list, where)):
        w = f"{where}.values[{i}]"
        _check_keys(rv, {"name", "value", "doc"}, w)
        vname = _req(rv, "name", str, w)
        value = _req(rv, "value", int, w)
        if not _NAME_RE.match(vname):
            raise SchemaError(f"{w}: value name '{vname}' must be UPPER_CASE")
        if not hi[0] <= value <= hi[1]:
            raise SchemaError(f"{w}: {value} does not fit {typ}")
        if flags and (value == 0 or value & (value - 1)):
            raise SchemaError(f"{w}: a flag must be a single bit")
        values.append(EnumValue(vname, value, _req(rv, "doc", str, w)))
    if len({v.name for v in values}) != len(values) or len({v.value for v in values}) != len(
        values
    ):
        raise SchemaError(f"{where}: duplicate value names or numbers")
    return Enum(name, typ, flags, _req(raw, "doc", str, where), tuple(values))


def _parse_field(
    raw: dict[str, Any], enums: dict[str, Enum], structs: dict[str, Struct], where: str
) -> Field:
    if "struct" in raw:
        _check_keys(raw, {"name", "struct", "doc"}, where)
        name = _req(raw, "name", str, where)
        if not _FIELD_RE.match(name):
            raise SchemaError(f"{where}: field name '{name}' must be snake_case")
        ref = _req(raw, "struct", str, where)
        if ref not in structs:
            raise SchemaError(f"{where}: unknown struct '{ref}' (structs are declared first)")
        return Field(name, "", 0, "", _req(raw, "doc", str, where), None, None, False,
                     structs[ref])
    _check_keys(raw, {"name", "type", "unit", "doc", "enum", "flags", "text"}, where)
    name = _req(raw, "name", str, where)
    if not _FIELD_RE.match(name):
        raise SchemaError(f"{where}: field name '{name}' must be snake_case")
    typ = _req(raw, "type", str, where)
    match = _TYPE_RE.match(typ)
    if not match:
        raise SchemaError(f"{where}: unknown type '{typ}'")
    scalar, count_text = match.group(1), match.group(2)
    count = int(count_text) if count_text else 0
    if count_text is not None and count < 1:
        raise SchemaError(f"{where}: array length must be at least 1")
    enum = raw.get("enum")
    flags = raw.get("flags")
    text = bool(raw.get("text", False))
    for ref in (enum, flags):
        if ref is not None:
            if ref not in enums:
                raise SchemaError(f"{where}: unknown enum '{ref}'")
            if enums[ref].type != scalar or count:
                raise SchemaError(f"{where}: '{ref}' needs a scalar {enums[ref].type}")
    if enum is not None and enums[enum].flags:
        raise SchemaError(f"{where}: '{enum}' is a flags enum: use flags =")
    if flags is not None and not enums[flags].flags:
        raise SchemaError(f"{where}: '{flags}' is not a flags enum: use enum =")
    if text and (scalar != "u8" or not count):
        raise SchemaError(f"{where}: text needs a u8[N] field")
    return Field(
        name,
        scalar,
        count,
        _req(raw, "unit", str, where),
        _req(raw, "doc", str, where),
        enum,
        flags,
        text,
    )


def _parse_fields(
    raw: dict[str, Any], enums: dict[str, Enum], structs: dict[str, Struct], where: str
) -> tuple[Field, ...]:
    fields = tuple(
        _parse_field(rf, enums, structs, f"{where}.fields[{i}]")
        for i, rf in enumerate(_req(raw, "fields", list, where))
    )
    if len({f.name for f in fields}) != len(fields):
        raise SchemaError(f"{where}: duplicate field names")
    return fields


def _parse_struct(
    raw: dict[str, Any], enums: dict[str, Enum], structs: dict[str, Struct], where: str
) -> Struct:
    _check_keys(raw, {"name", "doc", "fields"}, where)
    name = _req(raw, "name", str, where)
    if not re.match(r"^[A-Z][A-Za-z0-9]*$", name):
        raise SchemaError(f"{where}: struct name '{name}' must be CamelCase")
    if name in structs or name in enums:
        raise SchemaError(f"{where}: '{name}' is already an enum or a struct")
    fields = _parse_fields(raw, enums, structs, where)
    if not fields:
        raise SchemaError(f"{where}: a struct needs fields")
    return Struct(name, _req(raw, "doc", str, where), fields)


def _parse_message(
    raw: dict[str, Any], enums: dict[str, Enum], structs: dict[str, Struct], where: str
) -> Message:
    _check_keys(raw, {"id", "name", "direction", "reply", "doc", "fields"}, where)
    mid = _req(raw, "id", int, where)
    if not 1 <= mid <= 0xFF:
        raise SchemaError(f"{where}: id {mid} must be 1..255")
    name = _req(raw, "name", str, where)
    if not _NAME_RE.match(name):
        raise SchemaError(f"{where}: message name '{name}' must be UPPER_CASE")
    direction = _req(raw, "direction", str, where)
    if direction not in DIRECTIONS:
        raise SchemaError(f"{where}: direction must be one of {DIRECTIONS}")
    # Commands live below 0x80 and telemetry above, so a byte alone tells the direction.
    if (direction == "host_to_fw") != (mid < 0x80):
        raise SchemaError(f"{where}: host_to_fw ids are < 0x80, fw_to_host ids >= 0x80")
    reply = raw.get("reply")
    if direction == "host_to_fw" and reply is None:
        raise SchemaError(f"{where}: a host_to_fw message needs reply =")
    fields = _parse_fields(raw, enums, structs, where)
    return Message(mid, name, direction, reply, _req(raw, "doc", str, where), fields)


def _parse_param(raw: dict[str, Any], enums: dict[str, Enum], where: str) -> Param:
    _check_keys(
        raw,
        {"id", "name", "type", "unit", "default", "min", "max", "doc", "enum", "struct", "field",
         "policy", "nonzero", "less_than"},
        where,
    )
    pid = _req(raw, "id", int, where)
    if not 0 <= pid < 0xFFFF:
        raise SchemaError(f"{where}: id must be 0..0xFFFE (0xFFFF means all)")
    name = _req(raw, "name", str, where)
    if not _FIELD_RE.match(name):
        raise SchemaError(f"{where}: parameter name '{name}' must be snake_case")
    typ = _req(raw, "type", str, where)
    if typ not in PARAM_TYPES:
        raise SchemaError(f"{where}: parameter type must be one of {PARAM_TYPES}")
    nums = [float(_req(raw, k, (int, float), where)) for k in ("default", "min", "max")]
    default, lo, hi = nums
    if not all(math.isfinite(v) for v in nums) or not lo <= default <= hi:
        raise SchemaError(f"{where}: need finite min <= default <= max")
    rng = SCALARS[typ][3]
    if rng is not None:
        if any(v != int(v) for v in nums):
            raise SchemaError(f"{where}: integer parameter with a fractional number")
        if lo < rng[0] or hi > rng[1]:
            raise SchemaError(f"{where}: min/max do not fit {typ}")
    else:
        # Limits as the firmware holds them; the default as written (Python keeps the exact
        # number, C++ its float32), which must be within the limits both ways.
        lo, hi = f32(lo), f32(hi)
        if not lo <= f32(default) <= hi:
            raise SchemaError(f"{where}: need finite min <= default <= max")
    enum = raw.get("enum")
    if enum is not None:
        if enum not in enums:
            raise SchemaError(f"{where}: unknown enum '{enum}'")
        members = {v.value for v in enums[enum].values}
        if set(range(int(lo), int(hi) + 1)) != members:
            raise SchemaError(f"{where}: min..max must cover exactly the values of {enum}")
    struct = _req(raw, "struct", str, where)
    if struct not in PARAM_STRUCTS:
        raise SchemaError(f"{where}: struct must be one of {PARAM_STRUCTS}")
    field = _req(raw, "field", str, where)
    if not _PATH_RE.match(field):
        raise SchemaError(f"{where}: field '{field}' must be a dotted path (a.b, a[0])")
    policy = _req(raw, "policy", str, where)
    if policy not in PARAM_POLICIES:
        raise SchemaError(f"{where}: policy must be one of {PARAM_POLICIES}")
    nonzero = raw.get("nonzero", False)
    if not isinstance(nonzero, bool) or (nonzero and not lo <= 0.0 <= hi):
        raise SchemaError(f"{where}: nonzero = true needs 0 within min..max")
    less_than = raw.get("less_than")
    if less_than is not None and not isinstance(less_than, str):
        raise SchemaError(f"{where}.less_than: wrong type {type(less_than).__name__}")
    return Param(
        pid,
        name,
        typ,
        _req(raw, "unit", str, where),
        default,
        lo,
        hi,
        _req(raw, "doc", str, where),
        enum,
        struct,
        field,
        policy,
        nonzero,
        less_than,
    )


def parse_schema(data: dict[str, Any]) -> Schema:
    """Validate a parsed schema table and build a :class:`Schema`."""
    _check_keys(data, {"protocol", "constants", "enum", "struct", "message", "param"}, "schema")
    proto = _req(data, "protocol", dict, "schema")
    _check_keys(proto, {"version", "max_body_bytes"}, "protocol")
    version = _req(proto, "version", int, "protocol")
    if not 1 <= version <= 0xFF:
        raise SchemaError("protocol.version must be 1..255")
    max_body = _req(proto, "max_body_bytes", int, "protocol")
    constants: list[Constant] = []
    for cname, raw in data.get("constants", {}).items():
        where = f"constants.{cname}"
        if not _NAME_RE.match(cname):
            raise SchemaError(f"{where}: constant name must be UPPER_CASE")
        _check_keys(raw, {"value", "type", "doc"}, where)
        ctype = _req(raw, "type", str, where)
        value = _req(raw, "value", int, where)
        rng = SCALARS.get(ctype, (0, "", "", None))[3]
        if rng is None or not rng[0] <= value <= rng[1]:
            raise SchemaError(f"{where}: needs an integer type that holds {value}")
        constants.append(Constant(cname, value, ctype, _req(raw, "doc", str, where)))
    enums_list = [_parse_enum(r, f"enum[{i}]") for i, r in enumerate(data.get("enum", []))]
    enums = {e.name: e for e in enums_list}
    if len(enums) != len(enums_list):
        raise SchemaError("duplicate enum names")
    structs: dict[str, Struct] = {}
    for i, r in enumerate(data.get("struct", [])):
        st = _parse_struct(r, enums, structs, f"struct[{i}]")
        structs[st.name] = st
    messages = sorted(
        (_parse_message(r, enums, structs, f"message[{i}]") for i, r in enumerate(data["message"])),
        key=lambda m: m.id,
    )
    for kind, items in (("message ids", [m.id for m in messages]), ("message names", [
        m.name for m in messages
    ])):
        if len(set(items)) != len(items):
            raise SchemaError(f"duplicate {kind}")
    names = {m.name for m in messages}
    for m in messages:
        if m.reply is not None and m.reply != "ACK" and m.reply not in names:
            raise SchemaError(f"message {m.name}: reply '{m.reply}' is not a message")
        if m.body_bytes > max_body:
            raise SchemaError(f"message {m.name}: body {m.body_bytes} B > max_body_bytes")
    used = set().union(*(_struct_names(m.fields) for m in messages))
    unused = [n for n in structs if n not in used]
    if unused:
        raise SchemaError(f"struct {unused[0]}: no message uses it")
    for required in ("HELLO", "HELLO_REPLY", "ACK", "NACK"):
        if required not in names:
            raise SchemaError(f"the protocol needs a {required} message")
    params = sorted(
        (_parse_param(r, enums, f"param[{i}]") for i, r in enumerate(data.get("param", []))),
        key=lambda p: p.id,
    )
    if len({p.id for p in params}) != len(params) or len({p.name for p in params}) != len(
        params
    ):
        raise SchemaError("duplicate parameter ids or names")
    by_name = {p.name: p for p in params}
    destinations: set[tuple[str, str]] = set()
    for p in params:
        if (p.struct, p.field) in destinations:
            raise SchemaError(f"param {p.name}: {p.struct}.{p.field} is another's destination")
        destinations.add((p.struct, p.field))
        if p.less_than is not None:
            other = by_name.get(p.less_than)
            if other is None or other is p:
                raise SchemaError(f"param {p.name}: less_than '{p.less_than}' is no other param")
            if p.default >= other.default:
                raise SchemaError(f"param {p.name}: default not below {other.name}'s")
    return Schema(version, max_body, tuple(constants), tuple(enums_list), tuple(structs.values()),
                  tuple(messages), tuple(params))


def load_schema(path: str | Path = SCHEMA_PATH) -> Schema:
    """Read and validate the schema file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError as exc:
        raise SchemaError(f"schema not found: {p}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SchemaError(f"{p}: {exc}") from exc
    return parse_schema(data)
