"""Golden frames: one fixed message per message type, as hex files and as a C++ include.

The values come from a fixed recipe (not random), cover negative numbers, zero bytes (so COBS
has work to do) and, for WRENCH_PREVIEW, a frame longer than one 254-byte COBS block. The frame
is built here straight from the schema (struct + crc32c + cobs), independently of the generated
``messages.py`` and of the C++ codec, which the tests then hold to these bytes.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

from cobs import cobs

from .crc import crc32c
from .gen_cpp import BANNER as CPP_BANNER
from .gen_cpp import cpp_float
from .gen_python import struct_format
from .schema import SCALARS, Field, Message, Schema


@dataclass(frozen=True)
class GoldenVector:
    """One golden frame: the message, its field values and its bytes."""

    message: Message
    seq: int
    values: dict[str, Any]  # field name -> int | float | list | str (text)
    frame: bytes  # before COBS
    wire: bytes  # COBS + 0x00

    @property
    def file_name(self) -> str:
        """Name of the ``.hex`` file."""
        return f"{self.message.name.lower()}.hex"


def _int_value(f: Field, seed: int) -> int:
    lo, hi = SCALARS[f.scalar][3] or (0, 0)
    span = hi - lo + 1
    if seed % 5 == 0:
        return 0  # zero bytes exercise COBS
    raw = (seed * 2654435761) % span
    return lo + raw if lo < 0 else raw


def _value(schema: Schema, m: Message, k: int, f: Field, j: int) -> int | float:
    seed = m.id * 131 + k * 17 + j * 7 + 3
    if f.enum:
        members = schema.enum(f.enum).values
        return members[seed % len(members)].value
    if f.flags:
        members = schema.enum(f.flags).values
        return members[seed % len(members)].value | members[(seed // 3) % len(members)].value
    if f.scalar == "f32":
        return ((seed % 97) - 48) / 8.0  # multiples of 1/8: exact in float32 and in decimal
    return _int_value(f, seed)


def _overrides(schema: Schema, m: Message) -> dict[str, Any]:
    """Values that keep the golden messages meaningful, not only well-formed."""
    consts = {c.name: c.value for c in schema.constants}
    table: dict[str, dict[str, Any]] = {
        "HELLO": {"host_schema_hash": schema.schema_hash},
        "HELLO_REPLY": {"schema_hash": schema.schema_hash, "protocol_version": schema.version,
                        "max_frame_bytes": schema.max_frame_bytes},
        "ENTER_BOOTLOADER": {"magic": consts.get("BOOTLOADER_MAGIC", 0)},
        "TORQUE": {"enable": 1},
        "WRENCH_PREVIEW": {"count": consts.get("PREVIEW_CHUNK_SAMPLES", 0), "start_index": 16,
                           "total_samples": 32, "dt_us": 10000},
    }
    return table.get(m.name, {})


def _leaf_values(values: dict[str, Any], path: str) -> tuple[dict[str, Any], str]:
    """Return the dict a dotted ``path`` lives in (created on the way) and its last name."""
    *outer, name = path.split(".")
    for part in outer:
        values = values.setdefault(part, {})
    return values, name


def golden_values(schema: Schema, m: Message) -> dict[str, Any]:
    """Field values of the golden message ``m`` (arrays as lists, text as ``str``).

    Structs are nested dicts; the recipe runs over the leaves, so grouping fields into a
    struct keeps the bytes.
    """
    values: dict[str, Any] = {}
    for k, leaf in enumerate(m.leaves):
        f = leaf.field
        where, name = _leaf_values(values, leaf.path)
        if f.text:
            where[name] = f"golden {m.name.lower()} frame, id 0x{m.id:02X}"[: f.count]
        elif f.count:
            where[name] = [_value(schema, m, k, f, j) for j in range(f.count)]
        else:
            where[name] = _value(schema, m, k, f, 0)
    values.update(_overrides(schema, m))
    text_fields = [f for f in m.fields if f.text]
    if text_fields and "text_len" in values:
        values["text_len"] = len(values[text_fields[0].name])
    return values


def _flat(m: Message, values: dict[str, Any]) -> list[Any]:
    flat: list[Any] = []
    for leaf in m.leaves:
        f = leaf.field
        where, name = _leaf_values(values, leaf.path)
        v = where[name]
        if f.text:
            flat.append(v.encode("ascii"))
        elif f.count:
            flat.extend(v)
        else:
            flat.append(v)
    return flat


def build_vectors(schema: Schema) -> list[GoldenVector]:
    """One golden vector per message, in id order."""
    vectors = []
    for m in schema.messages:
        values = golden_values(schema, m)
        body = struct.pack(struct_format(m), *_flat(m, values))
        seq = (m.id * 0x9E37 + 0x0100) & 0xFFFF
        head = struct.pack("<BBH", schema.version, m.id, seq) + body
        frame = head + struct.pack("<I", crc32c(head))
        wire = cobs.encode(frame) + b"\x00"
        vectors.append(GoldenVector(m, seq, values, frame, wire))
    return vectors


def hex_file(v: GoldenVector) -> str:
    """Text of one ``protocol/vectors/<name>.hex`` file."""
    banner = CPP_BANNER.replace("//", "#")
    m = v.message
    return (
        banner
        + f"# {m.name} (id 0x{m.id:02X}, {m.direction}), seq 0x{v.seq:04X}: {m.body_bytes}-byte"
        f" body, {len(v.frame)}-byte frame, {len(v.wire)} bytes on the wire\n"
        + f"# fields: {json.dumps(v.values, separators=(',', ':'))}\n"
        + f"# frame (before COBS): {v.frame.hex()}\n"
        + "# wire (COBS, then 0x00):\n"
        + v.wire.hex()
        + "\n"
    )


def _cpp_value(f: Field, v: Any) -> str:
    if f.scalar == "f32":
        return cpp_float(float(v))
    if f.enum:
        return f"static_cast<{f.enum}>({v})"
    if f.scalar.startswith("u"):
        return f"{v}u"
    if f.scalar == "i32" and v == -0x80000000:
        return "(-2147483647 - 1)"
    return str(v)


def _cpp_bytes(data: bytes, indent: str) -> list[str]:
    lines = []
    for i in range(0, len(data), 16):
        chunk = ", ".join(f"0x{b:02X}" for b in data[i : i + 16])
        lines.append(f"{indent}{chunk},")
    return lines


def cpp_include(schema: Schema, vectors: list[GoldenVector]) -> str:
    """Text of ``uavarm_protocol_vectors.inc`` (the golden frames compiled into C++ tests)."""
    out = [
        CPP_BANNER.rstrip("\n"),
        "//",
        "// The golden frames of protocol/vectors/*.hex for tests that cannot read files (the",
        "// Cortex-M3 build). Include after uavarm_protocol.hpp.",
        "#pragma once",
        "",
        "namespace uavarm::proto::golden {",
        "",
    ]
    for v in vectors:
        m = v.message
        n = m.class_name
        out.append(f"inline {n} {m.name.lower()}_message() {{")
        out.append(f"    {n} m{{}};")
        for leaf in m.leaves:
            f = leaf.field
            where, name = _leaf_values(v.values, leaf.path)
            value = where[name]
            if f.text:
                raw = value.encode("ascii")
                for i, b in enumerate(raw):
                    out.append(f"    m.{leaf.path}[{i}] = 0x{b:02X}u;")
            elif f.count:
                for i, item in enumerate(value):
                    out.append(f"    m.{leaf.path}[{i}] = {_cpp_value(f, item)};")
            else:
                out.append(f"    m.{leaf.path} = {_cpp_value(f, value)};")
        out.append("    return m;")
        out.append("}")
        out.append(f"inline constexpr uint16_t k{n}Seq = 0x{v.seq:04X}u;")
        out.append(f"inline constexpr uint8_t k{n}Wire[] = {{")
        out += _cpp_bytes(v.wire, "    ")
        out.append("};")
        out.append("")
    out.append(f"inline constexpr size_t kVectorCount = {len(vectors)};")
    out.append("")
    out.append("// Calls fn(name, seq, message, wire, wire_len) once per golden vector.")
    out.append("template <class Fn>")
    out.append("void for_each_vector(Fn&& fn) {")
    for v in vectors:
        n = v.message.class_name
        out.append(f'    fn("{v.message.name}", k{n}Seq, {v.message.name.lower()}_message(), '
                   f"k{n}Wire, sizeof(k{n}Wire));")
    out.append("}")
    out.append("")
    out.append("}  // namespace uavarm::proto::golden")
    return "\n".join(out) + "\n"
