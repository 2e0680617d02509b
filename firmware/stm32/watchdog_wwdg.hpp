// The loop watchdog of the OpenCM 9.04: the STM32F103's window watchdog (WWDG), not the
// independent watchdog (IWDG), because of the ROBOTIS bootloader: after an IWDG reset it
// clears the reset flags and stays resident waiting for an upload (that is how the host
// enters it), so an IWDG expiry would leave a hung board parked in the bootloader with the
// application never coming back and the cause erased. A WWDG reset sets WWDGRSTF, which the
// bootloader ignores: it starts the application, which reads the flag (docs/board.md).
//
// Timeout: the longest the WWDG allows, 4096 x 8 x 64 PCLK1 cycles = 58.25 ms at 36 MHz
// (65.5 ms on the 32 MHz HSI fallback). The loop feeds it every 10 ms (the housekeeping row)
// while healthy; the longest legitimate pause is a parameter save's page erase (20-40 ms with
// the CPU stalled), and the flash driver feeds right before each erase and each program call.
// The early-wakeup interrupt, one count (0.9 ms) before the reset, records where the loop was
// (a fault record of type kFaultWatchdog) and resets at once; when interrupts are masked (a
// hang with them off) the reset comes without the record, and WWDGRSTF still tells.
#pragma once
#include <cstdint>

#include "hal/watchdog.hpp"

namespace uavarm::stm32 {

class WwdgWatchdog final : public hal::Watchdog {
public:
    void start() override;
    void feed() override;
    uint32_t timeout_us() const override { return timeout_us_; }

private:
    bool started_ = false;
    uint32_t timeout_us_ = 0;
};

// Feeds the board's watchdog if it runs (for the flash driver's long operations).
void watchdog_feed();

}  // namespace uavarm::stm32
