// Seam: what a target (STM32 board, native SIL process) gives the application.
// firmware/app/main.cpp is the same for every target; each target implements this.
#pragma once
#include <cstdint>

#include "hal/clock.hpp"
#include "hal/host_link.hpp"
#include "hal/param_store.hpp"
#include "hal/servo_bus.hpp"
#include "hal/watchdog.hpp"

namespace uavarm::hal {

// Status LED patterns; the board turns each into its own blink code.
enum LedMode : uint8_t { kLedBooting = 0, kLedIdle = 1, kLedLinked = 2, kLedFault = 3 };

// Why the board restarted, reported in STATUS after boot.
struct BootInfo {
    uint8_t reset_cause = 0;     // target-specific code (0 = power-on / unknown)
    uint8_t fault_type = 0;      // 0 = none; else the fault recorded before the reset
    uint32_t fault_pc = 0;       // for a watchdog reset: where the loop was when it expired
    uint32_t fault_lr = 0;
    bool watchdog_reset = false; // the loop watchdog (hal::Watchdog) caused the reset
};

class Board {
public:
    virtual Clock& clock() = 0;
    virtual HostLink& host_link() = 0;
    virtual ServoBus& servo_bus() = 0;
    virtual ParamStore& param_store() = 0;
    virtual Watchdog& watchdog() = 0;
    virtual BootInfo boot_info() const = 0;
    // Status LED pattern (the board chooses the blink code) and the local stop button.
    virtual void set_led_mode(uint8_t mode) = 0;
    virtual bool stop_button_pressed() = 0;
    // Wait until the given time or until input arrives, whichever is first. On the board
    // this is WFI; natively it sleeps or, in lockstep, hands control to the simulator.
    virtual void wait_until_us(uint64_t t_us) = 0;
    // Restart into the ROBOTIS bootloader (board) or exit the process (native).
    virtual void enter_bootloader() = 0;
    // Never-touched bytes of the main stack (a painted high-water mark); 0 where the
    // target cannot tell (natively the OS owns the stack).
    virtual uint32_t stack_free_bytes() const { return 0; }
    // A free-running counter of CPU cycles (DWT CYCCNT on the board) for profiling the
    // tasks; 0 where the target has none.
    virtual uint32_t cycle_count() { return 0; }
    // The build id HELLO_REPLY reports (the first 8 hex digits of the git commit): on the
    // board the one the build stamped into the image's id block; 0 where there is none.
    virtual uint32_t build_id() const { return 0; }

protected:
    ~Board() = default;
};

// Defined once per target (firmware/stm32, firmware/native).
Board& board_init(int argc, char** argv);

}  // namespace uavarm::hal
