"""Properties of the OpenCM 9.04 build: layout for the ROBOTIS bootloader, size budget, no heap.

`make test` builds both PlatformIO environments before pytest runs; run alone, this module
builds them itself (once per session) when an output is missing or older than its sources.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ELF = ROOT / ".pio" / "build" / "opencm904" / "firmware.elf"
BIN = ROOT / ".pio" / "build" / "opencm904" / "firmware.bin"
NATIVE = ROOT / ".pio" / "build" / "native" / "program"

# What the PlatformIO builds read: the firmware, the generated protocol headers, the local
# platform and the project file (a superset for each environment, which only costs a rebuild).
BUILD_INPUTS = (ROOT / "firmware", ROOT / "protocol" / "generated" / "cpp",
                ROOT / "tools" / "pio" / "platform", ROOT / "platformio.ini")
OUTPUTS = {"opencm904": (ELF, BIN), "native": (NATIVE,)}


def _newest_input_mtime() -> float:
    newest = 0.0
    for top in BUILD_INPUTS:
        files = [top] if top.is_file() else [p for p in top.rglob("*") if p.is_file()]
        for path in files:
            newest = max(newest, path.stat().st_mtime)
    return newest


def _stale_environments() -> list[str]:
    newest = _newest_input_mtime()
    return [env for env, outputs in OUTPUTS.items()
            if any(not out.is_file() or out.stat().st_mtime < newest for out in outputs)]


@pytest.fixture(scope="session")
def pio_builds() -> None:
    """Build the PlatformIO environments whose outputs are missing or out of date.

    The same way `make firmware` / `make native` do: the venv's ``pio`` with the project's
    offline core dir, after scripts/setup-pio.py (idempotent) has registered it.
    """
    stale = _stale_environments()
    if not stale:
        return
    pio = Path(sys.executable).with_name("pio")
    if not pio.is_file():
        pytest.fail(f"{pio} missing: `make setup` installs PlatformIO into the venv")
    env = dict(os.environ, PLATFORMIO_CORE_DIR=str(ROOT / ".platformio"))
    steps = [[sys.executable, str(ROOT / "scripts" / "setup-pio.py")]]
    steps += [[str(pio), "run", "-e", name] for name in stale]
    for cmd in steps:
        done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                              check=False)
        if done.returncode != 0:
            log = (done.stdout + done.stderr)[-4000:]
            pytest.fail(f"`{' '.join(cmd)}` failed ({done.returncode}):\n{log}")

FLASH_BUDGET_B = 64 * 1024
RAM_BUDGET_B = 12 * 1024


def _sections(elf: Path) -> dict[str, tuple[int, int]]:
    out = subprocess.run(
        ["arm-none-eabi-size", "-A", "-d", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    found = {}
    for line in out.splitlines():
        m = re.match(r"^(\.\S+)\s+(\d+)\s+(\d+)", line)
        if m:
            found[m.group(1)] = (int(m.group(2)), int(m.group(3)))
    return found


@pytest.mark.usefixtures("pio_builds")
def test_both_environments_were_built() -> None:
    assert ELF.is_file(), "`pio run -e opencm904` made no firmware.elf"
    assert BIN.is_file()
    assert NATIVE.is_file(), "`pio run -e native` made no program"


@pytest.mark.usefixtures("pio_builds")
def test_vector_table_at_application_base() -> None:
    sections = _sections(ELF)
    assert sections[".isr_vector"][1] == 0x08003000
    image = BIN.read_bytes()
    initial_sp = int.from_bytes(image[0:4], "little")
    reset = int.from_bytes(image[4:8], "little")
    assert initial_sp == 0x20005000  # _estack, the top of the 20 KB RAM
    assert reset & 1 == 1  # Thumb
    assert 0x08003000 <= (reset & ~1) < 0x08003000 + 114 * 1024


@pytest.mark.usefixtures("pio_builds")
def test_size_budget() -> None:
    sections = _sections(ELF)
    flash = sum(
        sections.get(name, (0, 0))[0]
        for name in (".isr_vector", ".text", ".rodata", ".ARM.exidx", ".init_array", ".data")
    )
    ram = sum(sections.get(name, (0, 0))[0] for name in (".data", ".bss", ".noinit"))
    assert flash <= FLASH_BUDGET_B, f"flash {flash} B over the {FLASH_BUDGET_B} B budget"
    assert ram <= RAM_BUDGET_B, f"static RAM {ram} B over the {RAM_BUDGET_B} B budget"
    assert sections[".stack"][0] >= 2048


@pytest.mark.parametrize("use", ["void* f() { return new int; }", "#include <cstdlib>\n"
                                 "void* f() { return std::malloc(4); }"])
def test_heap_use_fails_to_link(tmp_path: Path, use: str) -> None:
    if shutil.which("arm-none-eabi-g++") is None:
        pytest.fail("arm-none-eabi-g++ missing: make setup installs it")
    src = tmp_path / "heap.cpp"
    src.write_text(use + "\nint main() { return f() != nullptr; }\n")
    result = subprocess.run(
        ["arm-none-eabi-g++", "-std=c++17", "-fno-exceptions", "-fno-rtti", "-mcpu=cortex-m3",
         "-mthumb", "-Os", "-nostartfiles", "--specs=nano.specs", "-Wl,--gc-sections",
         "-I", str(ROOT / "firmware"), "-T", str(ROOT / "firmware/stm32/opencm904.ld"),
         str(ROOT / "firmware/stm32/startup.cpp"), str(src),
         "-o", str(tmp_path / "heap.elf")],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode != 0
    assert "_sbrk" in result.stderr
