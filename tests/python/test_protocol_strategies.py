"""Hypothesis strategies for protocol messages and byte streams (shared by the protocol tests)."""

from hypothesis import given
from hypothesis import strategies as st

from uavarm.protocol import messages as M

INT_RANGES = {
    "u8": (0, 0xFF),
    "u16": (0, 0xFFFF),
    "u32": (0, 0xFFFFFFFF),
    "i8": (-0x80, 0x7F),
    "i16": (-0x8000, 0x7FFF),
    "i32": (-0x80000000, 0x7FFFFFFF),
}

f32s = st.floats(width=32, allow_nan=False)


def scalar(spec: M.FieldSpec) -> st.SearchStrategy[object]:
    if spec.scalar == "f32":
        return f32s
    lo, hi = INT_RANGES[spec.scalar]
    return st.integers(lo, hi)


def field_values(spec: M.FieldSpec) -> st.SearchStrategy[object]:
    if spec.struct is not None:
        return struct_of(M.STRUCTS[spec.struct])
    if spec.text:
        # ASCII without trailing NULs (decode strips the padding).
        return st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=spec.count).map(
            lambda s: s.encode("ascii")
        )
    if spec.count:
        return st.lists(scalar(spec), min_size=spec.count, max_size=spec.count).map(tuple)
    return scalar(spec)


def struct_of(cls: type[M.Struct]) -> st.SearchStrategy[M.Struct]:
    return st.fixed_dictionaries({s.name: field_values(s) for s in cls.FIELDS}).map(
        lambda kw: cls(**kw)
    )


def message_of(cls: type[M.Message]) -> st.SearchStrategy[M.Message]:
    return st.fixed_dictionaries({s.name: field_values(s) for s in cls.FIELDS}).map(
        lambda kw: cls(**kw)
    )


messages = st.sampled_from(sorted(M.MESSAGES.values(), key=lambda c: c.MSG_ID)).flatmap(
    message_of
)
seqs = st.integers(0, 0xFFFF)


@given(messages)
def test_strategy_builds_encodable_messages(message):
    # Every generated message fits its schema types (else the round-trip tests test nothing).
    assert len(message.encode_body()) == message.BODY_BYTES
