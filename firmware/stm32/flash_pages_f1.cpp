#include "stm32/flash_pages_f1.hpp"

#include "stm32/regs.hpp"
#include "stm32/watchdog_wwdg.hpp"

namespace uavarm::stm32 {

namespace {
using namespace flash_bits;

// Longest erase is 40 ms; a status read takes a few cycles at 72 MHz: this bound is well
// past it and still ends if the flash never reports done.
constexpr uint32_t kBusyTries = 4000000u;

bool wait_idle() {
    for (uint32_t i = 0; i < kBusyTries; ++i)
        if ((flash().SR & kSrBsy) == 0) return true;
    return false;
}

void unlock() {
    if (flash().CR & kCrLock) {
        flash().KEYR = kKey1;
        flash().KEYR = kKey2;
    }
}

void lock() { flash().CR = flash().CR | kCrLock; }

// Reads and clears the result flags of the last operation; true when it succeeded.
bool take_result() {
    const uint32_t sr = flash().SR;
    flash().SR = kSrEop | kSrPgErr | kSrWrPrtErr;  // write 1 to clear
    return (sr & (kSrPgErr | kSrWrPrtErr)) == 0;
}
}  // namespace

bool FlashPagesF1::erase(uint8_t page) {
    if (page >= kPages) return false;
    watchdog_feed();  // the erase stalls the CPU for up to 40 ms of the watchdog's 58
    unlock();
    bool ok = wait_idle();
    take_result();
    if (ok) {
        flash().CR = flash().CR | kCrPer;
        flash().AR = static_cast<uint32_t>(kBase + page * kPageSize);
        flash().CR = flash().CR | kCrStrt;
        ok = wait_idle();
        ok = take_result() && ok;
        flash().CR = flash().CR & ~kCrPer;
    }
    lock();
    if (!ok) ++errors_;
    return ok;
}

bool FlashPagesF1::program(uint8_t page, size_t offset, const uint8_t* data, size_t len) {
    if (page >= kPages || (offset & 1u) || (len & 1u) || offset + len > kPageSize) return false;
    unlock();
    bool ok = wait_idle();
    take_result();
    flash().CR = flash().CR | kCrPg;
    const uintptr_t base = kBase + page * kPageSize + offset;
    for (size_t i = 0; ok && i < len; i += 2) {
        if ((i & 127u) == 0) watchdog_feed();  // 64 half-words: at most ~4.5 ms
        const uint16_t hw = static_cast<uint16_t>(data[i] | (data[i + 1] << 8));
        *reinterpret_cast<volatile uint16_t*>(base + i) = hw;  // half-word access only
        ok = wait_idle();
        ok = take_result() && ok;
    }
    flash().CR = flash().CR & ~kCrPg;
    lock();
    if (!ok) ++errors_;
    return ok;
}

void FlashPagesF1::read(uint8_t page, size_t offset, uint8_t* out, size_t len) const {
    if (page >= kPages || offset >= kPageSize) return;
    const size_t n = offset + len > kPageSize ? kPageSize - offset : len;
    const volatile uint8_t* src =
        reinterpret_cast<const volatile uint8_t*>(kBase + page * kPageSize + offset);
    for (size_t i = 0; i < n; ++i) out[i] = src[i];
}

}  // namespace uavarm::stm32
