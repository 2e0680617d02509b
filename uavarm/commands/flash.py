"""``uavarm flash [--port auto|DEVICE] [FILE.bin]``: upload firmware through the ROBOTIS bootloader.

The image is checked first (an OpenCM 9.04 application linked at 0x08003000) and refused
when it is not one; then the running firmware is asked to reset into the bootloader (CM9X),
the bootloader's port is found again, and the image goes over with a progress bar.
``pio run -e opencm904 -t upload`` runs this command.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavarm.cliutil import add_port_option, check_input_file, verbosity

DEFAULT_IMAGE = Path(".pio/build/opencm904/firmware.bin")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the port, the image file and the bootloader switch."""
    parser.add_argument(
        "image",
        nargs="?",
        type=Path,
        default=DEFAULT_IMAGE,
        metavar="FILE.bin",
        help=f"raw firmware image (default {DEFAULT_IMAGE})",
    )
    add_port_option(parser, "the board to flash", default="auto")
    parser.add_argument(
        "--in-bootloader",
        action="store_true",
        help="the board already runs the bootloader (button held at plug-in): skip the reset",
    )


def run(args: argparse.Namespace) -> int:
    """Check the image, upload it, start it; 0 on success, 1 on upload failure, 2 on refusal."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        DownloadColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
        TransferSpeedColumn,
    )

    from uavarm.host.flash.image import ImageError, load_image
    from uavarm.host.flash.protocol import FlashError, upload
    from uavarm.host.flash.serial_port import serial_opener

    level = verbosity(args)
    console = Console(stderr=True)
    path: Path = args.image
    if not path.exists():
        hint = (
            " (build it with `make firmware` or `pio run -e opencm904`)"
            if (path == DEFAULT_IMAGE)
            else ""
        )
        print(f"uavarm flash: no such file: {path}{hint}", file=sys.stderr)
        return 2
    check_input_file(path)
    try:
        image = load_image(path)
    except ImageError as exc:
        print(f"uavarm flash: refusing {path}: {exc}", file=sys.stderr)
        return 2
    if not level.quiet:
        console.print(
            f"{path}: {image.size_b} bytes, stack 0x{image.initial_sp:08X}, "
            f"reset 0x{image.reset_vector:08X}, checksum 0x{image.checksum:02X}"
        )
    if not image.schema_hash_found:
        from uavarm.protocol.messages import SCHEMA_HASH

        print(
            f"uavarm flash: warning: {path} does not hold this host's protocol schema hash "
            f"0x{SCHEMA_HASH:08X}: built from another protocol/schema.toml, the daemon will "
            "refuse it (rebuild with `make firmware`)",
            file=sys.stderr,
        )

    # An empty --port (PlatformIO passes "" when no upload_port is set) means auto.
    opener = serial_opener(args.port or "auto")
    # The bar appears with the first bytes sent: finding the board and its bootloader can
    # fail, and a bar drawn before then would suggest an upload that never started.
    bar = Progress(
        TextColumn("[bold]flashing"),
        BarColumn(),
        DownloadColumn(),
        TransferSpeedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
        disable=level.quiet or not console.is_terminal,
    )
    task = bar.add_task("flash", total=len(image.payload), start=False)

    def on_progress(sent_b: int, total_b: int) -> None:
        if not bar.live.is_started:
            bar.start()
            bar.start_task(task)
        bar.update(task, completed=sent_b, total=total_b)

    def on_event(message: str) -> None:
        if not level.quiet:
            bar.console.print(f"  {message}", highlight=False)

    try:
        result = upload(
            image,
            open_app=None if args.in_bootloader else opener,
            open_boot=opener,
            progress=on_progress,
            on_event=on_event,
        )
    except FlashError as exc:
        bar.stop()
        print(f"uavarm flash: {exc}", file=sys.stderr)
        return 1
    bar.stop()
    retries = f", {result.fails} failed attempt(s) retried" if result.fails else ""
    if not level.quiet:
        console.print(
            f"flashed {result.payload_b} bytes to {result.port} in {result.duration_s:.1f} s"
            f"{retries}; the application is starting"
        )
    return 0
