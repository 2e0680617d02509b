// Start-up of the chip after the ROBOTIS bootloader: undo what it left running, then the
// clock tree (HSE 8 MHz -> PLL x9 = 72 MHz; AHB 72, APB1 36, APB2 72 MHz; USB 48 MHz).
#pragma once
#include <cstdint>

namespace uavarm::stm32 {

// Reset causes reported in hal::BootInfo::reset_cause.
enum ResetCause : uint8_t {
    kResetPowerOn = 0,
    kResetPin = 1,
    kResetSoftware = 2,
    // Never seen in practice: the ROBOTIS bootloader clears the flags after an IWDG reset
    // (the way into it) and stays resident; AT&GO then jumps to us without a reset.
    kResetIndependentWatchdog = 3,
    kResetWindowWatchdog = 4,  // the loop watchdog (stm32/watchdog_wwdg.hpp)
    kResetLowPower = 5,
};

// Reads and clears the RCC reset flags.
uint8_t take_reset_cause();

// With interrupts disabled: SysTick off, every NVIC line disabled and unpended, USB, TIM2 and
// USART2 reset and unclocked (the bootloader's USB stack, 1 ms timer and 57600 serial).
void undo_bootloader_state();

// Switches to 72 MHz from HSE. False when HSE did not start: the chip then runs at 64 MHz
// from HSI/2 x16 (USB is unusable, the servo bus baud is off by 11 %).
bool clock_init_72mhz();

// Core clock in Hz after clock_init_72mhz().
uint32_t core_clock_hz();

}  // namespace uavarm::stm32
