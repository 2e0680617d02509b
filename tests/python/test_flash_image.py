"""The image check: only an OpenCM 9.04 application linked at 0x08003000 is sent."""

from __future__ import annotations

import random
import struct
from pathlib import Path

import pytest

from uavarm.host.flash.image import (
    APP_BASE,
    APP_MAX_BYTES,
    RESERVED_VECTORS,
    VECTOR_COUNT,
    VECTOR_TABLE_BYTES,
    ImageError,
    check_image,
    checksum8,
    load_image,
    pad_to_word,
)


def make_image(
    size_b: int = 3001, sp: int = 0x2000_5000, reset: int = APP_BASE + 0x101, seed: int = 1,
    vectors: dict[int, int] | None = None,
) -> bytes:
    """A synthetic application image: a whole vector table, then deterministic noise.

    The handlers are Thumb addresses after the table (0x100 on), the reserved entries 0;
    ``vectors`` overrides entries by index.
    """
    table = [sp, reset] + [
        0 if i in RESERVED_VECTORS else APP_BASE + 0x100 + 4 * i + 1
        for i in range(2, VECTOR_COUNT)
    ]
    for i, v in (vectors or {}).items():
        table[i] = v
    rng = random.Random(seed)
    body = bytes(rng.randrange(256) for _ in range(size_b - VECTOR_TABLE_BYTES))
    return struct.pack(f"<{VECTOR_COUNT}I", *table) + body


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
