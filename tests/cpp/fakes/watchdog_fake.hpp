// A fake watchdog on a fake clock: it records when it was fed and tells whether a board
// would have been reset by now (nothing actually resets). The tests check the application's
// side of the seam: started at boot, fed while the loop runs, left to expire when it stalls.
#pragma once
#include <cstdint>

#include "hal/clock.hpp"
#include "hal/watchdog.hpp"

namespace uavarm::testfakes {

class FakeWatchdog final : public hal::Watchdog {
public:
    // 58 ms: the board's window watchdog at its slowest prescaler (docs/board.md).
    explicit FakeWatchdog(const hal::Clock& clock, uint32_t timeout = 58254u)
        : clock_(clock), timeout_(timeout) {}

    void start() override {
        if (started) return;
        started = true;
        last_feed_us = clock_.now_us();
    }
    void feed() override {
        if (!started) return;
        const uint64_t now = clock_.now_us();
        if (now - last_feed_us > worst_gap_us) worst_gap_us = now - last_feed_us;
        if (now - last_feed_us > timeout_) late_feeds++;  // too late: the board had reset
        last_feed_us = now;
        feeds++;
    }
    uint32_t timeout_us() const override { return started ? timeout_ : 0u; }

    // True when an unfed countdown has run out by now.
    bool expired() const { return started && clock_.now_us() - last_feed_us > timeout_; }

    bool started = false;
    uint32_t feeds = 0;
    uint32_t late_feeds = 0;
    uint64_t last_feed_us = 0;
    uint64_t worst_gap_us = 0;  // longest time between two feeds

private:
    const hal::Clock& clock_;
    uint32_t timeout_;
};

}  // namespace uavarm::testfakes
