"""What the generators emit beyond the codec itself: explicit byte offsets in both languages
agree with the packed layout the struct format (and the wire) has."""

import re
import struct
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
    letter = "s" if spec.text else SCALARS[spec.scalar][1]
    return f"{spec.count}{letter}" if spec.count else letter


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
        if spec.text:
            value: object = b"\x7f"
        elif spec.count:
            value = tuple([1] * spec.count)
        else:
            value = 1
        body = cls(**{spec.name: value}).encode_body()
        changed = [i for i, (a, b) in enumerate(zip(zero, body, strict=True)) if a != b]
        assert changed and spec.offset <= changed[0] and changed[-1] < spec.offset + size


def test_cpp_offsets_are_the_python_ones():
    header = (ROOT / codegen.CPP_OUT).read_text()
    for m in SCHEMA.messages:
        block = header.split(f"struct {m.class_name} {{", 1)[1].split("};", 1)[0]
        found = dict(re.findall(r"static constexpr size_t (k\w+Offset) = (\d+);", block))
        cls = M.MESSAGES[m.id]
        assert len(found) == len(cls.FIELDS)
        for f, spec in zip(m.fields, cls.FIELDS, strict=True):
            camel = "".join(p[:1].upper() + p[1:] for p in f.name.split("_"))
            assert int(found[f"k{camel}Offset"]) == spec.offset
        assert struct_format(m) == cls._STRUCT.format
