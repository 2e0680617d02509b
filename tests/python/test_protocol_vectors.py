"""Golden vectors: the Python codec encodes exactly the bytes in protocol/vectors and decodes
them back (the C++ tests hold the firmware codec to the same bytes)."""

import json
import struct
from pathlib import Path

import pytest
from cobs import cobs

from uavarm.protocol import messages as M
from uavarm.protocol.crc import crc32c
from uavarm.protocol.framing import Frame, StreamDecoder, decode_frame, encode_frame

VECTOR_DIR = Path(__file__).resolve().parents[2] / "protocol" / "vectors"
VECTOR_FILES = sorted(VECTOR_DIR.glob("*.hex"))


def parse_vector(path: Path) -> tuple[str, int, dict[str, object], bytes, bytes]:
    name = seq = fields = frame = None
    wire = b""
    for line in path.read_text().splitlines():
        if line.startswith("# fields: "):
            fields = json.loads(line[len("# fields: ") :])
        elif line.startswith("# frame (before COBS): "):
            frame = bytes.fromhex(line.split(": ", 1)[1])
        elif line.startswith("# ") and "(id 0x" in line and ", seq 0x" in line:
            name = line[2:].split(" ", 1)[0]
            seq = int(line.split(", seq 0x", 1)[1].split(":", 1)[0], 16)
        elif line and not line.startswith("#"):
            wire = bytes.fromhex(line)
    assert name and seq is not None and fields is not None and frame is not None and wire
    return name, seq, fields, frame, wire


def build_message(name: str, fields: dict[str, object]) -> M.Message:
    return build(M.MESSAGES_BY_NAME[name], fields)


def build(cls, fields: dict[str, object]):  # type: ignore[no-untyped-def]
    """A message or struct from the vector's field values (a struct: a nested dict)."""
    kwargs: dict[str, object] = {}
    for spec in cls.FIELDS:
        value = fields[spec.name]
        if spec.struct is not None:
            assert isinstance(value, dict)
            kwargs[spec.name] = build(M.STRUCTS[spec.struct], value)
        elif spec.text:
            assert isinstance(value, str)
            kwargs[spec.name] = value.encode("ascii")
        elif spec.count:
            assert isinstance(value, list)
            kwargs[spec.name] = tuple(value)
        else:
            kwargs[spec.name] = value
    assert set(fields) == {s.name for s in cls.FIELDS}
    return cls(**kwargs)


def test_one_vector_per_message():
    names = {parse_vector(p)[0] for p in VECTOR_FILES}
    assert names == set(M.MESSAGES_BY_NAME)
    assert len(VECTOR_FILES) == len(M.MESSAGES)


@pytest.mark.parametrize("path", VECTOR_FILES, ids=lambda p: p.stem)
def test_vector_encodes_to_exactly_its_bytes(path):
    name, seq, fields, frame, wire = parse_vector(path)
    message = build_message(name, fields)
    assert encode_frame(message, seq) == wire
    # The file's own layers agree: wire = COBS(frame) 00, frame = header body CRC-32C.
    assert wire[-1] == 0 and 0 not in wire[:-1]
    assert cobs.decode(wire[:-1]) == frame
    version, msg_id, frame_seq = struct.unpack_from("<BBH", frame)
    assert (version, msg_id, frame_seq) == (M.PROTOCOL_VERSION, message.MSG_ID, seq)
    assert frame[4:-4] == message.encode_body()
    assert struct.unpack("<I", frame[-4:])[0] == crc32c(frame[:-4])


@pytest.mark.parametrize("path", VECTOR_FILES, ids=lambda p: p.stem)
def test_vector_decodes_back(path):
    name, seq, fields, _, wire = parse_vector(path)
    decoded = decode_frame(wire[:-1])
    assert isinstance(decoded, Frame)
    assert decoded.seq == seq
    assert decoded.message == build_message(name, fields)
    # Byte by byte through the streaming decoder too.
    d = StreamDecoder()
    out = [f for b in wire for f in d.feed(bytes([b]))]
    assert [f.message for f in out] == [decoded.message]
    assert d.stats.frames_ok == 1 and d.stats.rejected == 0


def test_vectors_cover_cobs_edge_cases():
    wires = {parse_vector(p)[0]: parse_vector(p)[4] for p in VECTOR_FILES}
    frames = {parse_vector(p)[0]: parse_vector(p)[3] for p in VECTOR_FILES}
    assert any(len(f) > 254 for f in frames.values())  # more than one COBS block
    assert sum(f.count(0) for f in frames.values()) > 20  # zero bytes to stuff
    assert max(len(w) for w in wires.values()) <= M.MAX_WIRE_BYTES
