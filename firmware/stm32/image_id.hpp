// The image id block: what a firmware.bin says about itself, right after the vector table.
//
// The linker script (opencm904.ld) puts the block at 0x080030EC, the first word after the
// Cortex-M3 system entries and the STM32F103's 43 interrupts (59 words), so that the host's
// image check (host/flash/image.py) finds it at offset 236 of the .bin and refuses an image
// without a valid block or built from another protocol schema before anything is erased.
// The bootloader sees none of it: it jumps through word 1 as before.
//
// The compiler fills what it knows; the build's post-link step (the local PlatformIO
// platform, tools/pio/platform/builder/main.py) stamps the last three fields into
// firmware.bin: build id, image length, CRC-32. The ELF keeps their placeholders (0).
#pragma once
#include <cstddef>
#include <cstdint>

namespace uavarm::stm32 {

constexpr uint32_t kImageIdMagic = 0x44495655u;  // "UVID" little-endian
constexpr uint16_t kImageIdFormat = 1;           // the layout below

struct ImageId {
    uint32_t magic;         // kImageIdMagic
    uint16_t format;        // kImageIdFormat
    uint16_t block_bytes;   // sizeof(ImageId): a later format may append fields
    uint32_t schema_hash;   // proto::kSchemaHash, the hash HELLO_REPLY answers with
    uint8_t fw_version[3];  // app::kFwVersion (major, minor, patch)
    uint8_t reserved;       // 0
    uint32_t build_id;      // stamped: the first 8 hex digits of the git commit (0: unknown)
    uint32_t image_bytes;   // stamped: the image's length from 0x08003000 (the whole .bin)
    uint32_t image_crc;     // stamped: CRC-32 (IEEE, as zlib) of the image without these 4 bytes
};

static_assert(sizeof(ImageId) == 28, "the image id block is 28 bytes, packed");
static_assert(offsetof(ImageId, schema_hash) == 8 && offsetof(ImageId, fw_version) == 12 &&
                  offsetof(ImageId, build_id) == 16 && offsetof(ImageId, image_bytes) == 20 &&
                  offsetof(ImageId, image_crc) == 24,
              "field offsets: host/flash/image.py and the builder read the same layout");

extern "C" const ImageId uavarm_image_id;

// The build id as the flash holds it (stamped after the link, so read at run time).
uint32_t image_build_id();

}  // namespace uavarm::stm32
