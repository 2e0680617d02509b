"""What the generators emit beyond the codec itself: explicit byte offsets in both languages
agree with the packed layout the struct format (and the wire) has; enum fields hold their
enum; a nested struct is only a grouping of the same bytes."""

import re
import struct
import typing
from pathlib import Path

import pytest

from uavarm.protocol import codegen
from uavarm.protocol import messages as M
from uavarm.protocol.gen_python import struct_format
from uavarm.protocol.schema import SCALARS, load_schema

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = load_schema()
CLASSES = sorted(M.MESSAGES.values(), key=lambda c: c.MSG_ID)


def _letters(spec: M.FieldSpec) -> str:
    if spec.struct is not None:  # a struct is its fields in place
        return "".join(_letters(s) for s in M.STRUCTS[spec.struct].FIELDS)
    letter = "s" if spec.text else SCALARS[spec.scalar][1]
    return f"{spec.count}{letter}" if spec.count else letter


def _nonzero(spec: M.FieldSpec) -> object:
    if spec.struct is not None:
        cls = M.STRUCTS[spec.struct]
        return cls(**{s.name: _nonzero(s) for s in cls.FIELDS})
    if spec.text:
        return b"\x7f"
    return tuple([1] * spec.count) if spec.count else 1


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.NAME)
def test_offsets_agree_with_struct_packing(cls):
    # Each field's offset is the packed size of the fields before it, as struct computes it.
    prefix = "<"
    for spec in cls.FIELDS:
        assert spec.offset == struct.calcsize(prefix), spec.name
        prefix += _letters(spec)
    assert struct.calcsize(prefix) == cls.BODY_BYTES == cls._STRUCT.size


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.NAME)
def test_a_field_lands_at_its_offset(cls):
    # Encode a message with one field set away from its zero default: its bytes, and only
    # its bytes, change, at the field's offset.
    zero = cls().encode_body()
    for spec in cls.FIELDS:
        size = struct.calcsize("<" + _letters(spec))
        body = cls(**{spec.name: _nonzero(spec)}).encode_body()
        changed = [i for i, (a, b) in enumerate(zip(zero, body, strict=True)) if a != b]
        assert changed and spec.offset <= changed[0] and changed[-1] < spec.offset + size


def test_cpp_offsets_are_the_python_ones():
    header = (ROOT / codegen.CPP_OUT).read_text()
    records = [(m.class_name, m.fields, M.MESSAGES[m.id]) for m in SCHEMA.messages]
    records += [(st.name, st.fields, M.STRUCTS[st.name]) for st in SCHEMA.structs]
    for name, fields, cls in records:
        block = header.split(f"struct {name} {{", 1)[1].split("};", 1)[0]
        found = dict(re.findall(r"static constexpr size_t (k\w+Offset) = (\d+);", block))
        assert len(found) == len(cls.FIELDS)
        for f, spec in zip(fields, cls.FIELDS, strict=True):
            camel = "".join(p[:1].upper() + p[1:] for p in f.name.split("_"))
            assert int(found[f"k{camel}Offset"]) == spec.offset
    for m in SCHEMA.messages:
        assert struct_format(m) == M.MESSAGES[m.id]._STRUCT.format


def test_a_struct_used_twice_is_one_type_with_the_flat_layout():
    # WRENCH's halves: one WrenchState each, the bytes exactly the flat fields' bytes.
    names = [s.name for s in M.Wrench.FIELDS]
    assert names == [
        "t_us", "planned", "measured", "model",
        "payload_kg", "payload_rev", "payload_changes", "payload_events",
    ]
    assert {s.struct for s in M.Wrench.FIELDS if s.struct} == {"WrenchState"}
    half = M.STRUCTS["WrenchState"]
    assert half.SIZE == 96 and M.Wrench.BODY_BYTES == 4 + 2 * half.SIZE + 1 + 4 + 3 * 2
    assert [s.offset for s in M.Wrench.FIELDS] == [0, 4, 100, 196, 197, 201, 203, 205]
    w = M.Wrench(
        t_us=7,
        planned=M.WrenchState(force_b_n=(1.0, 2.0, 3.0), combined_inertia_kgm2=(0.5,) * 6),
        measured=M.WrenchState(torque_b_nm=(-1.0, 0.0, 4.0)),
        model=M.WrenchModel.THESIS,
        payload_kg=0.25,
        payload_events=3,
    )
    body = w.encode_body()
    flat = struct.pack("<I3f3f3f3f6f6f3f3f3f3f6f6fBfHHH", 7, 1.0, 2.0, 3.0, *[0.0] * 15,
                       *[0.5] * 6, 0.0, 0.0, 0.0, -1.0, 0.0, 4.0, *[0.0] * 18, 1,
                       0.25, 0, 0, 3)
    assert body == flat
    back = M.Wrench.decode_body(body)
    assert back == w and isinstance(back.planned, M.WrenchState)
    assert back.measured.torque_b_nm == (-1.0, 0.0, 4.0)
    with pytest.raises(M.EncodeError, match=r"WrenchState\.force_b_n"):
        M.Wrench(planned=M.WrenchState(force_b_n=(1.0,))).encode_body()


def _enum_fields() -> list[tuple[type[M.Message], M.FieldSpec]]:
    return [(cls, s) for cls in CLASSES for s in cls.FIELDS if s.enum or s.flags]


@pytest.mark.parametrize(("cls", "spec"), _enum_fields(), ids=lambda x: getattr(x, "name", ""))
def test_enum_fields_are_typed_with_their_enum(cls, spec):
    enum_cls = getattr(M, spec.enum or spec.flags)
    assert typing.get_type_hints(cls)[spec.name] is enum_cls
    # The default, a literal and a decoded value all hold the enum (an int is converted).
    assert isinstance(getattr(cls(), spec.name), enum_cls)
    first = next(iter(enum_cls))
    literal = cls(**{spec.name: int(first)})
    assert type(getattr(literal, spec.name)) is enum_cls
    decoded = cls.decode_body(literal.encode_body())
    assert getattr(decoded, spec.name) is first or getattr(decoded, spec.name) == first
    assert type(getattr(decoded, spec.name)) is enum_cls


def test_enum_values_the_schema_does_not_name_stay_representable():
    # A refused value (the loopback sends them on purpose) round-trips as a pseudo-member
    # that is not among the members.
    stop = M.Stop(M.StopKind(7))
    assert stop.kind == 7 and stop.kind not in set(M.StopKind)
    assert stop.kind.name == "UNKNOWN_7" and not M.StopKind.is_member(7)
    assert M.StopKind.is_member(1)
    back = M.Stop.decode_body(stop.encode_body())
    assert back == stop and isinstance(back.kind, M.StopKind) and back.kind == 7
    assert M.Nack().code == 0 and M.Nack().encode_body() == bytes(M.Nack.BODY_BYTES)
    # Flags keep every bit, named or not.
    s = M.Status(fault_bits=M.FaultBit.SERVO1_NO_REPLY | 0x8000_0000)
    assert isinstance(s.fault_bits, M.FaultBit)
    assert M.FaultBit.SERVO1_NO_REPLY in s.fault_bits and int(s.fault_bits) & 0x8000_0000
    assert M.Status.decode_body(s.encode_body()).fault_bits == s.fault_bits
    with pytest.raises(ValueError, match="not a valid"):
        M.StopKind(1.5)  # type: ignore[arg-type]


def test_dispatch_covers_every_host_to_firmware_message():
    # The generated dispatch calls one handler per host -> firmware message and none for the
    # other direction; the firmware's App declares each (the C++ test calls each one).
    header = (ROOT / codegen.CPP_OUT).read_text()
    body = header.split("R dispatch(", 1)[1].split("\n}\n", 1)[0]
    app = (ROOT / "firmware/core/app/app.hpp").read_text()
    inbound = [m for m in SCHEMA.messages if m.direction == "host_to_fw"]
    assert body.count("return h.on_") == len(inbound)
    for m in SCHEMA.messages:
        call = f"return h.on_{m.name.lower()}(m,"
        if m.direction == "host_to_fw":
            assert call in body, m.name
            assert f"on_{m.name.lower()}(const proto::{m.class_name}& m, Incoming& in)" in app
        else:
            assert call not in body, m.name
    commands = header.split("constexpr bool is_command(", 1)[1].split("\n}\n", 1)[0]
    assert {int(x, 16) for x in re.findall(r"case 0x([0-9A-F]{2}):", commands)} == {
        m.id for m in inbound if m.reply == "ACK"}
