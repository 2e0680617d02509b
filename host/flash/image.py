"""The firmware image check: only an OpenCM 9.04 application image is ever sent.

A ``firmware.bin`` for the board starts with its vector table at 0x08003000 (behind the
ROBOTIS bootloader; ``firmware/stm32/opencm904.ld`` puts ``.isr_vector`` first, and
``startup.cpp`` fills all of it): the Cortex-M3's 16 system entries and the STM32F103
medium-density part's 43 interrupts, 59 words. Word 0 is the initial stack pointer (inside
the STM32F103CB's 20 KB of SRAM), word 1 the reset vector; every handler is a Thumb address
inside the image, after the table, and the five reserved system entries are 0. A file that
gets all 59 words right is an application linked for this board, not a file whose first
eight bytes happen to look like one. The build embeds no image marker yet; the protocol
schema hash the firmware answers HELLO with is looked for in the image (a warning when
missing: the daemon would refuse the firmware). The bootloader writes whole words, so the
payload is padded to a multiple of 4 with 0xFF (the erased-flash value), and its 8-bit
checksum is the sum of the payload bytes modulo 256.
"""

from __future__ import annotations

import struct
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
    schema_hash_found : bool
        Whether this host's protocol schema hash is in the image (little-endian): a
        firmware built from this checkout holds it; one without it would be refused.
    """

    payload: bytes
    size_b: int
    initial_sp: int
    reset_vector: int
    checksum: int
    schema_hash_found: bool = True


def checksum8(data: bytes) -> int:
    """Return the bootloader's checksum of ``data``: the byte sum modulo 256."""
    return sum(data) & 0xFF


def pad_to_word(data: bytes) -> bytes:
    """Pad with 0xFF to a multiple of 4 bytes (the bootloader programs whole words)."""
    return data + b"\xff" * (-len(data) % 4)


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
        When the file is an ELF or HEX file, too small, too large, or its vector table does
        not belong to an application linked at 0x08003000.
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
    payload = pad_to_word(data)
    return FirmwareImage(
        payload=payload,
        size_b=len(data),
        initial_sp=initial_sp,
        reset_vector=reset_vector,
        checksum=checksum8(payload),
        schema_hash_found=struct.pack("<I", SCHEMA_HASH) in data,
    )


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
