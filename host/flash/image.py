"""The firmware image check: only an OpenCM 9.04 application image is ever sent.

A ``firmware.bin`` for the board starts with its vector table at 0x08003000 (behind the
ROBOTIS bootloader; ``firmware/stm32/opencm904.ld`` puts ``.isr_vector`` first, and
``startup.cpp`` fills all of it): the Cortex-M3's 16 system entries and the STM32F103
medium-density part's 43 interrupts, 59 words. Word 0 is the initial stack pointer (inside
the STM32F103CB's 20 KB of SRAM), word 1 the reset vector; every handler is a Thumb address
inside the image, after the table, and the five reserved system entries are 0. A file that
gets all 59 words right is an application linked for this board, not a file whose first
eight bytes happen to look like one.

Right after the table (offset 236) a uavarm image holds its id block
(``firmware/stm32/image_id.hpp``): magic ``UVID``, format, block size, the protocol schema
hash the firmware answers HELLO with, the firmware version, and, stamped by the build's
post-link step (``tools/pio/platform/builder/main.py``), the build id, the image length and
a CRC-32 (IEEE) over the image without the CRC's own four bytes. The check refuses an image
without a valid block (a foreign image, one built before the block, a truncated, extended or
damaged one) and one built from another schema, which the daemon would refuse anyway. The
bootloader writes whole words, so the payload is padded to a multiple of 4 with 0xFF (the
erased-flash value), and its 8-bit checksum is the sum of the payload bytes modulo 256.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from uavarm.protocol.messages import SCHEMA_HASH

APP_BASE = 0x0800_3000
APP_MAX_BYTES = 116_736  # 114 KB: up to the parameter pages at 0x0801F800
RAM_START = 0x2000_0000
RAM_END = 0x2000_5000  # 20 KB; the ROBOTIS start-up puts the stack top here
# Cortex-M3 system entries (SP, reset, 14 exceptions) + STM32F103 medium-density IRQs (RM0008).
VECTOR_COUNT = 16 + 43
VECTOR_TABLE_BYTES = 4 * VECTOR_COUNT
# System entries the architecture reserves: 0 in every image.
RESERVED_VECTORS = (7, 8, 9, 10, 13)
VECTOR_NAMES = {2: "NMI", 3: "HardFault", 4: "MemManage", 5: "BusFault", 6: "UsageFault",
                11: "SVCall", 12: "DebugMonitor", 14: "PendSV", 15: "SysTick"}  # fmt: skip
# The image id block right after the vector table (firmware/stm32/image_id.hpp): magic,
# format, block bytes, schema hash, firmware version (3 bytes, 1 reserved), build id, image
# length, CRC-32. The builder's post-link step stamps the last three.
IMAGE_ID_OFFSET = VECTOR_TABLE_BYTES
IMAGE_ID = struct.Struct("<IHHI3sxIII")
IMAGE_ID_MAGIC = 0x4449_5655  # "UVID"
IMAGE_ID_FORMAT = 1
IMAGE_CRC_OFFSET = IMAGE_ID_OFFSET + IMAGE_ID.size - 4


class ImageError(ValueError):
    """The file is not an OpenCM 9.04 application image; the message says why."""


@dataclass(frozen=True)
class FirmwareImage:
    """A checked image, ready to send.

    Attributes
    ----------
    payload : bytes
        The image padded with 0xFF to a multiple of 4 bytes.
    size_b : int
        Size of the file before padding.
    initial_sp : int
        Vector 0, the initial main stack pointer.
    reset_vector : int
        Vector 1, the reset handler's address (Thumb bit set).
    checksum : int
        Sum of the payload bytes modulo 256, the byte the bootloader expects last.
    image_id : ImageId
        The image's id block (its schema hash is this host's: another one is refused).
    schema_hash_found : bool
        Whether the image carries this host's protocol schema hash: always True now that an
        image with another one is refused (kept for callers that warned on it).
    """

    payload: bytes
    size_b: int
    initial_sp: int
    reset_vector: int
    checksum: int
    image_id: ImageId
    schema_hash_found: bool = True


@dataclass(frozen=True)
class ImageId:
    """The image id block, as read from an image that passed the check.

    Attributes
    ----------
    schema_hash : int
        The protocol schema hash the firmware answers HELLO with.
    fw_version : tuple[int, int, int]
        Major, minor, patch.
    build_id : int
        The first 8 hex digits of the git commit it was built from (0: unknown), as
        HELLO_REPLY reports it.
    image_bytes : int
        The image's length, as the build stamped it.
    image_crc : int
        CRC-32 (IEEE) of the image without these four bytes, as the build stamped it.
    """

    schema_hash: int
    fw_version: tuple[int, int, int]
    build_id: int
    image_bytes: int
    image_crc: int

    def describe(self) -> str:
        """One line: version, build, schema hash."""
        major, minor, patch = self.fw_version
        return (
            f"firmware {major}.{minor}.{patch} build {self.build_id:08x}, "
            f"schema 0x{self.schema_hash:08X}"
        )


def checksum8(data: bytes) -> int:
    """Return the bootloader's checksum of ``data``: the byte sum modulo 256."""
    return sum(data) & 0xFF


def pad_to_word(data: bytes) -> bytes:
    """Pad with 0xFF to a multiple of 4 bytes (the bootloader programs whole words)."""
    return data + b"\xff" * (-len(data) % 4)


def image_crc32(data: bytes) -> int:
    """Return the CRC-32 (IEEE, zlib's) of an image without its id block's CRC field."""
    return zlib.crc32(data[IMAGE_CRC_OFFSET + 4 :], zlib.crc32(data[:IMAGE_CRC_OFFSET]))


def stamp_image(data: bytes, build_id: int = 0) -> bytes:
    """Return ``data`` with build id, length and CRC-32 written into its id block.

    What the build's post-link step does to ``firmware.bin`` (the tests make images with
    it); ``data`` must already hold the block with the compiler's fields.
    """
    out = bytearray(data)
    magic, fmt, block_b, schema, version, *_ = IMAGE_ID.unpack_from(out, IMAGE_ID_OFFSET)
    IMAGE_ID.pack_into(out, IMAGE_ID_OFFSET, magic, fmt, block_b, schema, version, build_id,
                       len(out), 0)  # fmt: skip
    struct.pack_into("<I", out, IMAGE_CRC_OFFSET, image_crc32(bytes(out)))
    return bytes(out)


def check_image(data: bytes, source: str = "image") -> FirmwareImage:
    """Check that ``data`` is an application image for the OpenCM 9.04 and prepare it.

    Parameters
    ----------
    data : bytes
        The raw contents of the ``.bin`` file.
    source : str
        Name used in error messages (the file path).

    Returns
    -------
    FirmwareImage
        The padded payload and what was read from its vector table.

    Raises
    ------
    ImageError
        When the file is an ELF or HEX file, too small, too large, its vector table does
        not belong to an application linked at 0x08003000, it has no valid id block (magic,
        format, the length and CRC-32 the build stamped), or it was built from another
        protocol schema.
    """
    if data[:4] == b"\x7fELF":
        raise ImageError(f"{source} is an ELF file; give the raw .bin (objcopy -O binary)")
    if data[:1] == b":" and all(c in b"0123456789ABCDEFabcdef:\r\n" for c in data[:64]):
        raise ImageError(f"{source} looks like Intel HEX; give the raw .bin")
    if len(data) < VECTOR_TABLE_BYTES:
        raise ImageError(
            f"{source} has {len(data)} bytes: too small for the STM32F103's vector table "
            f"({VECTOR_TABLE_BYTES} bytes)"
        )
    if len(data) > APP_MAX_BYTES:
        raise ImageError(
            f"{source} has {len(data)} bytes; the application area holds {APP_MAX_BYTES} "
            f"(114 KB from 0x{APP_BASE:08X})"
        )
    initial_sp, reset_vector = struct.unpack_from("<II", data, 0)
    if not (RAM_START < initial_sp <= RAM_END) or initial_sp % 4 != 0:
        raise ImageError(
            f"{source}: initial stack pointer 0x{initial_sp:08X} is not a word address in RAM "
            f"(0x{RAM_START:08X}-0x{RAM_END:08X}]; not an OpenCM 9.04 application"
        )
    image_end = APP_BASE + len(data)
    if reset_vector & 1 == 0:
        raise ImageError(
            f"{source}: reset vector 0x{reset_vector:08X} lacks the Thumb bit; not a Cortex-M image"
        )
    code_start = APP_BASE + VECTOR_TABLE_BYTES
    if not (code_start <= (reset_vector & ~1) < image_end):
        hint = (
            " (linked for 0x08000000: it would overwrite the bootloader)"
            if 0x0800_0000 <= reset_vector < APP_BASE
            else ""
        )
        raise ImageError(
            f"{source}: reset vector 0x{reset_vector:08X} is outside the image "
            f"(0x{code_start:08X}-0x{image_end:08X}){hint}; not linked for 0x08003000"
        )
    _check_vectors(data, source, code_start, image_end)
    image_id = _check_image_id(data, source)
    payload = pad_to_word(data)
    return FirmwareImage(
        payload=payload,
        size_b=len(data),
        initial_sp=initial_sp,
        reset_vector=reset_vector,
        checksum=checksum8(payload),
        image_id=image_id,
    )


def _check_image_id(data: bytes, source: str) -> ImageId:
    """Refuse an image without a valid id block, or built from another protocol schema."""
    where = f"0x{APP_BASE + IMAGE_ID_OFFSET:08X}"
    if len(data) < IMAGE_ID_OFFSET + IMAGE_ID.size:
        raise ImageError(f"{source}: no image id block (the image ends before {where})")
    magic, fmt, block_b, schema, version, build_id, length, crc = IMAGE_ID.unpack_from(
        data, IMAGE_ID_OFFSET
    )
    if magic != IMAGE_ID_MAGIC:
        raise ImageError(
            f"{source}: no image id block after the vector table (0x{magic:08X} at {where}, "
            f"not 0x{IMAGE_ID_MAGIC:08X} 'UVID'): not a uavarm firmware, or one built before "
            "the block"
        )
    if fmt != IMAGE_ID_FORMAT or block_b < IMAGE_ID.size:
        raise ImageError(
            f"{source}: image id block format {fmt} ({block_b} bytes); this host reads "
            f"format {IMAGE_ID_FORMAT}: update the host"
        )
    if length == 0:
        raise ImageError(
            f"{source}: image id block never stamped (length 0): not built by the uavarm "
            "PlatformIO platform's post-link step (`make firmware`)"
        )
    if length != len(data):
        raise ImageError(
            f"{source}: the image id block says {length} bytes, the file has {len(data)}: "
            "truncated or extended"
        )
    actual = image_crc32(data)
    if actual != crc:
        raise ImageError(
            f"{source}: image CRC-32 0x{actual:08X}, the id block says 0x{crc:08X}: the "
            "image is damaged or was altered after the build"
        )
    if schema != SCHEMA_HASH:
        raise ImageError(
            f"{source}: built from another protocol schema (hash 0x{schema:08X}, this host "
            f"0x{SCHEMA_HASH:08X}): the daemon would refuse it; rebuild with `make firmware`"
        )
    return ImageId(schema, (version[0], version[1], version[2]), build_id, length, crc)


def _check_vectors(data: bytes, source: str, code_start: int, image_end: int) -> None:
    """Refuse a table whose handlers are not Thumb addresses in the image (reserved: 0)."""
    vectors = struct.unpack_from(f"<{VECTOR_COUNT}I", data, 0)
    for i in range(2, VECTOR_COUNT):
        v = vectors[i]
        name = VECTOR_NAMES.get(i, f"IRQ{i - 16}" if i >= 16 else f"entry {i}")
        if i in RESERVED_VECTORS:
            if v != 0:
                raise ImageError(
                    f"{source}: reserved vector {i} is 0x{v:08X}, not 0: not a Cortex-M3 "
                    "vector table"
                )
            continue
        if v & 1 == 0 or not (code_start <= (v & ~1) < image_end):
            raise ImageError(
                f"{source}: vector {i} ({name}) 0x{v:08X} is not a Thumb address in the image "
                f"(0x{code_start:08X}-0x{image_end:08X}): not an OpenCM 9.04 application"
            )


def load_image(path: Path) -> FirmwareImage:
    """Read and check an image file.

    Raises
    ------
    ImageError
        When the file cannot be read or fails :func:`check_image`.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ImageError(f"cannot read {path}: {exc.strerror or exc}") from exc
    return check_image(data, str(path))
