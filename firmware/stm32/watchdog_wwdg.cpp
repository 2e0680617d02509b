#include "stm32/watchdog_wwdg.hpp"

#include "stm32/regs.hpp"
#include "stm32/system.hpp"

namespace uavarm::stm32 {

namespace {
using namespace wwdg_bits;

constexpr uint32_t kWdgtb = 3;           // PCLK1 / 4096 / 8
constexpr uint32_t kCounterTop = 0x7Fu;  // 64 counts down to the reset at 0x3F
WwdgWatchdog* g_running = nullptr;
}  // namespace

void WwdgWatchdog::start() {
    if (started_) return;
    rcc().APB1ENR = rcc().APB1ENR | rcc_bits::kApb1Wwdg;
    dsb();
    // Window W = 0x7F: a feed is allowed at any count (no early-feed reset).
    wwdg().CFR = kCfrEwi | (kWdgtb << kCfrWdgtbShift) | kCfrWindowMask;
    wwdg().SR = 0;
    wwdg().CR = kCrWdga | kCounterTop;
    // APB1 runs at half the core clock (clock_init_72mhz); 64 counts of 4096 x 8 cycles.
    const uint32_t pclk1_hz = core_clock_hz() / 2u;
    timeout_us_ = static_cast<uint32_t>((uint64_t{4096u * 8u * 64u} * 1000000u) / pclk1_hz);
    started_ = true;
    g_running = this;
    nvic_priority(kIrqWwdg, 0);  // the early warning preempts everything it can
    nvic_enable(kIrqWwdg);
}

void WwdgWatchdog::feed() {
    if (started_) wwdg().CR = kCrWdga | kCounterTop;
}

void watchdog_feed() {
    if (g_running != nullptr) g_running->feed();
}

}  // namespace uavarm::stm32
