// Seam: the watchdog that resets a board whose main loop stopped running.
// STM32: the window watchdog (WWDG, ~58 ms; see docs/board.md for why not the IWDG); native:
// a CPU-time timer that restarts the process; tests: FakeWatchdog on the fake clock.
#pragma once
#include <cstdint>

namespace uavarm::hal {

class Watchdog {
public:
    // Starts counting down from timeout_us(); once started it cannot be stopped again (only
    // the reset it causes ends it).
    virtual void start() = 0;
    // Starts the countdown again. The application calls it only while its loop is healthy.
    virtual void feed() = 0;
    // How long an unfed watchdog waits before it resets the board (0 where there is none).
    virtual uint32_t timeout_us() const = 0;

protected:
    ~Watchdog() = default;
};

}  // namespace uavarm::hal
