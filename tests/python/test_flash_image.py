"""The image check: only an OpenCM 9.04 application linked at 0x08003000 is sent."""

from __future__ import annotations

import random
import struct
import subprocess
import zlib
from collections.abc import Callable
from pathlib import Path

import pytest

from uavarm.host.flash.image import (
    APP_BASE,
    APP_MAX_BYTES,
    IMAGE_CRC_OFFSET,
    IMAGE_ID,
    IMAGE_ID_FORMAT,
    IMAGE_ID_MAGIC,
    IMAGE_ID_OFFSET,
    RESERVED_VECTORS,
    VECTOR_COUNT,
    VECTOR_TABLE_BYTES,
    ImageError,
    check_image,
    checksum8,
    image_crc32,
    load_image,
    pad_to_word,
    stamp_image,
)
from uavarm.protocol.messages import SCHEMA_HASH

REPO = Path(__file__).resolve().parents[2]
BUILT = REPO / ".pio" / "build" / "opencm904" / "firmware.bin"


def make_image(
    size_b: int = 3001, sp: int = 0x2000_5000, reset: int = APP_BASE + 0x101, seed: int = 1,
    vectors: dict[int, int] | None = None, schema_hash: int = SCHEMA_HASH,
    id_block: bool = True,
) -> bytes:
    """A synthetic application image: a whole vector table, its id block, deterministic noise.

    The handlers are Thumb addresses after the table (0x100 on), the reserved entries 0;
    ``vectors`` overrides entries by index. The id block is stamped as the build does it
    (``id_block`` False: noise in its place).
    """
    table = [sp, reset] + [
        0 if i in RESERVED_VECTORS else APP_BASE + 0x100 + 4 * i + 1
        for i in range(2, VECTOR_COUNT)
    ]
    for i, v in (vectors or {}).items():
        table[i] = v
    rng = random.Random(seed)
    body = bytes(rng.randrange(256) for _ in range(size_b - VECTOR_TABLE_BYTES))
    data = struct.pack(f"<{VECTOR_COUNT}I", *table) + body
    if not id_block or size_b < IMAGE_ID_OFFSET + IMAGE_ID.size:
        return data
    block = IMAGE_ID.pack(IMAGE_ID_MAGIC, IMAGE_ID_FORMAT, IMAGE_ID.size, schema_hash,
                          bytes((0, 1, 0)), 0, 0, 0)  # fmt: skip
    data = data[:IMAGE_ID_OFFSET] + block + data[IMAGE_ID_OFFSET + IMAGE_ID.size :]
    return stamp_image(data, build_id=0x1234ABCD)


def test_a_valid_image_is_padded_and_checksummed() -> None:
    data = make_image(3001)
    img = check_image(data)
    assert img.size_b == 3001
    assert len(img.payload) == 3004
    assert img.payload[:3001] == data
    assert img.payload[3001:] == b"\xff\xff\xff"
    assert img.checksum == sum(img.payload) % 256
    assert img.initial_sp == 0x2000_5000
    assert img.reset_vector == APP_BASE + 0x101


def test_padding_and_checksum_helpers() -> None:
    assert pad_to_word(b"") == b""
    assert pad_to_word(b"\x01") == b"\x01\xff\xff\xff"
    assert pad_to_word(b"1234") == b"1234"
    assert checksum8(b"\xff\x02") == 0x01
    assert checksum8(bytes(range(256))) == (255 * 256 // 2) % 256


def test_the_largest_image_fits_and_one_byte_more_is_refused() -> None:
    assert check_image(make_image(APP_MAX_BYTES)).size_b == APP_MAX_BYTES
    with pytest.raises(ImageError, match="114 KB"):
        check_image(make_image(APP_MAX_BYTES + 1))


@pytest.mark.parametrize(
    ("sp", "reset", "why"),
    [
        (0x2000_5004, APP_BASE + 0x101, "stack pointer"),  # above the 20 KB
        (0x2000_0000, APP_BASE + 0x101, "stack pointer"),  # bottom: nothing to push into
        (0x0800_5000, APP_BASE + 0x101, "stack pointer"),  # flash
        (0x2000_4FFE, APP_BASE + 0x101, "stack pointer"),  # not a word address
        (0x2000_5000, APP_BASE + 0x100, "Thumb"),  # ARM-state address on a Cortex-M
        (0x2000_5000, 0x0800_0131, "overwrite the bootloader"),  # linked at 0x08000000
        (0x2000_5000, APP_BASE + 0x2001, "outside the image"),  # past the image's end
        (0x2000_5000, 0x0801_F801, "outside the image"),  # the parameter pages
    ],
)
def test_images_that_are_not_opencm_applications_are_refused(sp: int, reset: int, why: str) -> None:
    with pytest.raises(ImageError, match=why):
        check_image(make_image(0x1000, sp=sp, reset=reset))


def test_elf_hex_erased_and_tiny_files_are_refused() -> None:
    with pytest.raises(ImageError, match="ELF"):
        check_image(b"\x7fELF" + bytes(100))
    with pytest.raises(ImageError, match="HEX"):
        check_image(b":020000040800F2\n:10000000" + b"00" * 16 + b"\n")
    with pytest.raises(ImageError, match="stack pointer"):
        check_image(b"\xff" * 4096)  # an erased-flash dump
    with pytest.raises(ImageError, match="too small"):
        check_image(b"\x00\x50\x00")


def test_load_image_reads_the_file_and_names_it_in_errors(tmp_path: Path) -> None:
    good = tmp_path / "firmware.bin"
    good.write_bytes(make_image())
    assert load_image(good).size_b == 3001
    bad = tmp_path / "other.bin"
    bad.write_bytes(make_image(sp=0x1000_0000))
    with pytest.raises(ImageError, match=r"other\.bin"):
        load_image(bad)
    with pytest.raises(ImageError, match="cannot read"):
        load_image(tmp_path / "missing.bin")


# ------------------------------------------------------------------ the image id block


def test_a_synthetic_image_s_id_block_is_read_back() -> None:
    img = check_image(make_image(3001))
    assert img.image_id.schema_hash == SCHEMA_HASH and img.image_id.build_id == 0x1234ABCD
    assert img.image_id.fw_version == (0, 1, 0) and img.image_id.image_bytes == 3001
    assert "build 1234abcd" in img.image_id.describe()


def test_the_crc_skips_its_own_field() -> None:
    data = make_image(2000)
    crc = struct.unpack_from("<I", data, IMAGE_CRC_OFFSET)[0]
    without_field = data[:IMAGE_CRC_OFFSET] + data[IMAGE_CRC_OFFSET + 4 :]
    assert crc == image_crc32(data) == zlib.crc32(without_field)


def _built() -> bytes:
    if not BUILT.is_file():
        pytest.skip("the board firmware is not built (make firmware)")
    return BUILT.read_bytes()


def _field(data: bytes, name: str) -> int:
    names = ("magic", "format", "block_bytes", "schema_hash", "fw_version", "build_id",
             "image_bytes", "image_crc")  # fmt: skip
    value = IMAGE_ID.unpack_from(data, IMAGE_ID_OFFSET)[names.index(name)]
    assert isinstance(value, int)
    return value


def _with_field(data: bytes, offset_in_block: int, value: int, restamp: bool = False) -> bytes:
    out = bytearray(data)
    struct.pack_into("<I", out, IMAGE_ID_OFFSET + offset_in_block, value)
    return stamp_image(bytes(out), _field(data, "build_id")) if restamp else bytes(out)


def test_the_built_image_holds_a_valid_id_block_stamped_by_the_build() -> None:
    """The real firmware.bin, as `make firmware` left it: the builder's post-link step and
    this check agree on the layout and the CRC; the block sits right after the vectors."""
    data = _built()
    img = check_image(data, "firmware.bin")
    assert img.image_id.schema_hash == SCHEMA_HASH
    assert img.image_id.image_bytes == len(data)
    assert img.image_id.image_crc == image_crc32(data)
    # Not the host's own stamping: the bytes as the build wrote them.
    assert stamp_image(data, img.image_id.build_id) == data
    # The first handler starts after the block: the table and the block lead the image.
    handlers = struct.unpack_from(f"<{VECTOR_COUNT}I", data)[2:]
    first = min(v & ~1 for v in handlers if v)
    assert first >= APP_BASE + IMAGE_ID_OFFSET + IMAGE_ID.size
    # The build id is the first 8 hex digits of a commit (0 outside a git checkout).
    if img.image_id.build_id != 0:
        commit = f"{img.image_id.build_id:08x}^{{commit}}"
        found = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--verify", "-q", commit],
                               capture_output=True, text=True)  # fmt: skip
        assert found.returncode == 0, f"build id {img.image_id.build_id:08x} names no commit"


@pytest.mark.parametrize(
    ("doctor", "why"),
    [
        pytest.param(
            lambda d: d[:IMAGE_ID_OFFSET] + bytes(28) + d[IMAGE_ID_OFFSET + 28 :],
            "no image id block",
            id="zeroed",
        ),
        pytest.param(lambda d: _with_field(d, 0, 0x44495656), "no image id block", id="magic"),
        pytest.param(lambda d: _with_field(d, 4, 2 | IMAGE_ID.size << 16), "format 2", id="format"),
        # As the ELF holds it: the post-link step never ran.
        pytest.param(lambda d: _with_field(d, 20, 0), "never stamped", id="unstamped"),
        pytest.param(lambda d: d[:-4], "truncated or extended", id="truncated"),
        pytest.param(lambda d: d + b"\xff" * 4, "truncated or extended", id="extended"),
        pytest.param(
            lambda d: d[:-1] + bytes([d[-1] ^ 1]), "damaged or was altered", id="last-bit"
        ),
        pytest.param(
            lambda d: d[:5000] + bytes([d[5000] ^ 0x80]) + d[5001:],
            "damaged or was altered",
            id="code-bit",
        ),
        pytest.param(
            lambda d: _with_field(d, 24, _field(d, "image_crc") ^ 1),
            "damaged or was altered",
            id="crc-field",
        ),
        pytest.param(
            lambda d: _with_field(d, 8, SCHEMA_HASH ^ 1, restamp=True),
            "another protocol schema",
            id="other-schema",
        ),
        # The hash edited without a new CRC: the damage is named first.
        pytest.param(
            lambda d: _with_field(d, 8, SCHEMA_HASH ^ 1),
            "damaged or was altered",
            id="schema-edited",
        ),
    ],
)
def test_doctored_copies_of_the_built_image_are_refused_in_one_line(
    doctor: Callable[[bytes], bytes], why: str
) -> None:
    data = _built()
    bad = doctor(data)
    with pytest.raises(ImageError, match=why) as info:
        check_image(bad, "firmware.bin")
    assert "\n" not in str(info.value) and str(info.value).startswith("firmware.bin")


def test_an_image_from_before_the_id_block_is_refused() -> None:
    """A synthetic application without the block (the build of issue 20): vectors pass, the
    block check refuses it."""
    with pytest.raises(ImageError, match="no image id block after the vector table"):
        check_image(make_image(4000, id_block=False), "old.bin")
    with pytest.raises(ImageError, match="another protocol schema"):
        check_image(make_image(4000, schema_hash=SCHEMA_HASH ^ 0xFF), "other.bin")
