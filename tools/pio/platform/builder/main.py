"""SCons build script of the uavarm local PlatformIO platform.

Two targets, chosen by the board's ``build.target``:

- ``stm32``: the OpenCM 9.04 firmware with Debian's arm-none-eabi toolchain. Optimised for
  size (-Os): the 114 KB application area and soft-float maths favour small code, and the
  hot paths (wrench, trajectory) are float-bound either way. No heap: there is no ``_sbrk``,
  so any use of malloc/new fails to link.
- ``native``: the same portable core with the host compiler, as the SIL executable the
  simulator runs.

After the board image is linked and copied out (``firmware.bin``), a post-link step stamps
its image id block (``firmware/stm32/image_id.hpp``, right after the vector table): the
build id, the image length and a CRC-32 of the image, which the host's image check
(``host/flash/image.py``) verifies before it sends a byte.
"""

import os
import re
import struct
import subprocess
import zlib

from SCons.Script import AlwaysBuild, Default, DefaultEnvironment

env = DefaultEnvironment()
board = env.BoardConfig()
target = board.get("build.target", "native")

COMMON_CXX = ["-std=c++17", "-fno-exceptions", "-fno-rtti"]
COMMON_CC = ["-Wall", "-Wextra", "-Wshadow", "-Wdouble-promotion", "-Werror"]


def _size_report(source, target, env):
    """Print flash and static RAM use of the ELF, section by section."""
    elf = str(target[0]) if str(target[0]).endswith(".elf") else str(source[0])
    out = subprocess.run(
        [env.subst("$SIZETOOL"), "-A", "-d", elf], capture_output=True, text=True, check=True
    ).stdout
    sections = {}
    for line in out.splitlines():
        m = re.match(r"^(\.\S+)\s+(\d+)\s+(\d+)", line)
        if m:
            sections[m.group(1)] = (int(m.group(2)), int(m.group(3)))
    flash_names = (
        ".isr_vector", ".image_id", ".text", ".rodata", ".ARM.exidx", ".init_array", ".data"
    )  # fmt: skip
    ram_names = (".data", ".bss", ".noinit")
    flash = sum(sections.get(n, (0, 0))[0] for n in flash_names)
    ram = sum(sections.get(n, (0, 0))[0] for n in ram_names)
    stack = sections.get(".stack", (0, 0))[0]
    max_flash = int(board.get("upload.maximum_size", 0))
    max_ram = int(board.get("upload.maximum_ram_size", 0))
    print(f"uavarm size report for {os.path.basename(elf)}")
    for name in sorted(sections):
        size_b, addr = sections[name]
        if addr >= 0x08000000:
            print(f"  {name:<12} {size_b:7d} bytes at 0x{addr:08x}")
    print(f"  flash used: {flash} bytes of {max_flash} ({100.0 * flash / max_flash:.1f} %)")
    print(
        f"  static RAM: {ram} bytes of {max_ram} ({100.0 * ram / max_ram:.1f} %),"
        f" stack reserved: {stack} bytes"
    )


# The image id block (firmware/stm32/image_id.hpp): at offset 236, right after the 59-word
# vector table; magic, format, block bytes, schema hash, firmware version (3 bytes and one
# reserved), then the three fields stamped here: build id, image length, CRC-32.
IMAGE_ID_OFFSET = 4 * (16 + 43)
IMAGE_ID = struct.Struct("<IHHI3sxIII")
IMAGE_ID_MAGIC = 0x44495655  # "UVID"
IMAGE_ID_FORMAT = 1
IMAGE_CRC_OFFSET = IMAGE_ID_OFFSET + IMAGE_ID.size - 4


def _git_build_id(project_dir):
    """The first 8 hex digits of the checked-out commit as a number; 0 outside a git tree."""
    try:
        head = subprocess.run(
            ["git", "-C", project_dir, "rev-parse", "HEAD"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
        return int(head[:8], 16)
    except (OSError, subprocess.SubprocessError, ValueError):
        return 0


def _stamp_image_id(target, source, env):
    """Write build id, length and CRC-32 into firmware.bin's image id block (post-link).

    The CRC-32 (IEEE, zlib's) covers the whole image except its own four bytes, so the host
    recomputes it the same way; the block's other fields come from the compiler.
    """
    path = str(target[0])
    with open(path, "rb") as f:
        data = bytearray(f.read())
    if len(data) < IMAGE_ID_OFFSET + IMAGE_ID.size:
        print(f"error: {path}: {len(data)} bytes, too short for the image id block")
        return 1
    magic, fmt, block_bytes, schema, version, _, _, _ = IMAGE_ID.unpack_from(data, IMAGE_ID_OFFSET)
    if magic != IMAGE_ID_MAGIC or fmt != IMAGE_ID_FORMAT or block_bytes != IMAGE_ID.size:
        print(
            f"error: {path}: no image id block at offset {IMAGE_ID_OFFSET} (magic 0x{magic:08X},"
            f" format {fmt}, {block_bytes} bytes): is stm32/image_id.cpp linked after .isr_vector?"
        )
        return 1
    build_id = int(env["UAVARM_BUILD_ID"])
    IMAGE_ID.pack_into(
        data, IMAGE_ID_OFFSET, magic, fmt, block_bytes, schema, version, build_id, len(data), 0
    )
    crc = zlib.crc32(data[IMAGE_CRC_OFFSET + 4 :], zlib.crc32(data[:IMAGE_CRC_OFFSET]))
    struct.pack_into("<I", data, IMAGE_CRC_OFFSET, crc)
    with open(path, "wb") as f:
        f.write(data)
    print(
        f"image id: schema 0x{schema:08X}, version {'.'.join(str(b) for b in version)}, "
        f"build {build_id:08x}, {len(data)} bytes, CRC-32 0x{crc:08X}"
    )
    return 0


if target == "stm32":
    prefix = "arm-none-eabi-"
    arch = ["-mcpu={}".format(board.get("build.cpu")), "-mthumb"]
    env.Replace(
        AR=prefix + "ar",
        AS=prefix + "gcc",
        CC=prefix + "gcc",
        CXX=prefix + "g++",
        GDB=prefix + "gdb",
        OBJCOPY=prefix + "objcopy",
        RANLIB=prefix + "ranlib",
        SIZETOOL=prefix + "size",
        PROGNAME="firmware",
        PROGSUFFIX=".elf",
    )
    env.Append(
        ASFLAGS=arch,
        CCFLAGS=arch
        + COMMON_CC
        + ["-Os", "-g", "-ffunction-sections", "-fdata-sections", "-fno-common"],
        CXXFLAGS=[*COMMON_CXX, "-fno-threadsafe-statics", "-fno-use-cxa-atexit"],
        CPPDEFINES=["UAVARM_TARGET_STM32", ("F_CPU", "$BOARD_F_CPU")],
        LINKFLAGS=[
            *arch,
            "-Os",
            "-nostartfiles",
            "--specs=nano.specs",
            "-Wl,--gc-sections",
            "-Wl,--no-warn-rwx-segments",
            "-Wl,-Map,${BUILD_DIR}/firmware.map",
        ],
        LIBS=["m"],
    )
    env.Replace(LDSCRIPT_PATH=os.path.join(env.subst("$PROJECT_DIR"), board.get("build.ldscript")))
    program = env.BuildProgram()
    env["UAVARM_BUILD_ID"] = _git_build_id(env.subst("$PROJECT_DIR"))
    firmware_bin = env.Command(
        os.path.join("$BUILD_DIR", "firmware.bin"),
        program,
        [
            env.VerboseAction("$OBJCOPY -O binary $SOURCE $TARGET", "Building $TARGET"),
            env.VerboseAction(_stamp_image_id, "Stamping the image id block of $TARGET"),
        ],
    )
    # A new commit is a new build id: stamp again even when nothing had to be compiled.
    env.Depends(firmware_bin, env.Value(env["UAVARM_BUILD_ID"]))
    # After every link: the section-by-section report (PlatformIO's own RAM line counts the
    # reserved stack as used; ours shows static RAM and the stack apart).
    env.AddPostAction(program, env.VerboseAction(_size_report, "Size of $TARGET"))
    AlwaysBuild(env.Alias("size", program, env.VerboseAction(_size_report, "Size of $SOURCE")))
    Default([firmware_bin])

    protocol = env.subst("$UPLOAD_PROTOCOL") or "robotis"
    if protocol == "robotis":
        upload_cmd = '"$PYTHONEXE" -m uavarm flash --port "${UPLOAD_PORT or \'auto\'}" $SOURCE'
    elif protocol == "stm32flash":
        # USART1 system bootloader (BOOT0 high); keeps the ROBOTIS bootloader below 0x08003000.
        upload_cmd = "stm32flash -w $SOURCE -v -S 0x08003000 -g 0x08003000 $UPLOAD_PORT"
    elif protocol == "openocd":
        upload_cmd = (
            "openocd -f interface/stlink.cfg -f target/stm32f1x.cfg "
            '-c "program $SOURCE 0x08003000 verify reset exit"'
        )
    else:
        upload_cmd = f'echo "unknown upload_protocol {protocol}" && false'
    env.AddPlatformTarget(
        "upload",
        firmware_bin,
        [env.VerboseAction(upload_cmd, f"Uploading $SOURCE ({protocol})")],
        "Upload",
    )
else:
    env.Replace(PROGNAME="program", PROGSUFFIX="", SIZETOOL="size")
    env.Append(
        CCFLAGS=[*COMMON_CC, "-O2", "-g"],
        CXXFLAGS=COMMON_CXX,
        CPPDEFINES=["UAVARM_TARGET_NATIVE"],
        LIBS=["m", "util"],
    )
    program = env.BuildProgram()
    Default([program])
