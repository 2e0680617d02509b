"""Flashing the OpenCM 9.04 through the ROBOTIS bootloader (``uavarm flash``).

:mod:`.image` checks a ``firmware.bin`` before anything is sent; :mod:`.protocol` runs the
bootloader's upload dialogue over any port-like object; :mod:`.serial_port` is that object
for a real (pyserial) port.
"""

from uavarm.host.flash.image import (
    APP_BASE,
    APP_MAX_BYTES,
    RAM_END,
    RAM_START,
    FirmwareImage,
    ImageError,
    ImageId,
    check_image,
    load_image,
)
from uavarm.host.flash.protocol import (
    BootPort,
    FlashError,
    PortOpener,
    Timing,
    UploadResult,
    upload,
)

__all__ = [
    "APP_BASE",
    "APP_MAX_BYTES",
    "RAM_END",
    "RAM_START",
    "BootPort",
    "FirmwareImage",
    "FlashError",
    "ImageError",
    "ImageId",
    "PortOpener",
    "Timing",
    "UploadResult",
    "check_image",
    "load_image",
    "upload",
]
