#include "stm32/image_id.hpp"

#include "core/app/app.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::stm32 {

// In its own section, which the linker script places right after .isr_vector and keeps.
extern "C" __attribute__((section(".image_id"), used)) const ImageId uavarm_image_id = {
    kImageIdMagic,
    kImageIdFormat,
    static_cast<uint16_t>(sizeof(ImageId)),
    proto::kSchemaHash,
    {app::kFwVersion[0], app::kFwVersion[1], app::kFwVersion[2]},
    0,
    0,  // build id, image length and CRC: stamped into firmware.bin after the link
    0,
    0,
};

uint32_t image_build_id() {
    // Volatile: the compiler must not fold in the placeholder it initialised the block with.
    return static_cast<const volatile ImageId&>(uavarm_image_id).build_id;
}

}  // namespace uavarm::stm32
