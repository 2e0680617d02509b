// Small board pieces: LED blink codes, button debouncing, the fault record, CRC-32, the ring.
#include <cstring>

#include "core/board/crc32.hpp"
#include "core/board/debounce.hpp"
#include "core/board/fault_record.hpp"
#include "core/board/led_pattern.hpp"
#include "core/board/spsc_ring.hpp"
#include "hal/board.hpp"
#include "testing.hpp"

using namespace uavarm;

namespace {
// On-time per 2 s and number of off->on edges, from sampling every millisecond.
void measure(uint8_t mode, int& on_ms, int& flashes) {
    on_ms = 0;
    flashes = 0;
    bool prev = board::led_on(mode, 1999);
    for (uint32_t t = 0; t < 2000; ++t) {
        const bool on = board::led_on(mode, t);
        on_ms += on ? 1 : 0;
        if (on && !prev) ++flashes;
        prev = on;
    }
}
}  // namespace

TEST_CASE("led: each mode has its own blink code") {
    int on = 0, flashes = 0;
    measure(hal::kLedBooting, on, flashes);
    CHECK(on == 1000 && flashes == 10);
    measure(hal::kLedIdle, on, flashes);
    CHECK(on == 200 && flashes == 2);
    measure(hal::kLedLinked, on, flashes);
    CHECK(on == 1800 && flashes == 2);
    measure(hal::kLedFault, on, flashes);
    CHECK(on == 300 && flashes == 3);
    int on_unknown = 0, flashes_unknown = 0;
    measure(200, on_unknown, flashes_unknown);
    CHECK(on_unknown == on && flashes_unknown == flashes);  // unknown shows fault
}

TEST_CASE("debounce: bounces shorter than the window are ignored") {
    board::Debouncer d(20);
    for (int i = 0; i < 19; ++i) d.sample(true);
    CHECK(!d.pressed());
    d.sample(false);  // a bounce restarts the count
    for (int i = 0; i < 19; ++i) d.sample(true);
    CHECK(!d.pressed());
    d.sample(true);
    CHECK(d.pressed());
    for (int i = 0; i < 10; ++i) d.sample(i % 2 == 0);
    CHECK(d.pressed());
    for (int i = 0; i < 20; ++i) d.sample(false);
    CHECK(!d.pressed());
}

TEST_CASE("fault record: stored, reported once after the reset, then gone") {
    board::FaultRecord rec{};
    board::fault_record_store(rec, board::kFaultBus, 0x08004567u, 0xFFFFFFF9u);
    hal::BootInfo info;
    CHECK(board::fault_record_take(rec, info));
    CHECK(info.fault_type == board::kFaultBus);
    CHECK(info.fault_pc == 0x08004567u);
    CHECK(info.fault_lr == 0xFFFFFFF9u);
    hal::BootInfo again;
    CHECK(!board::fault_record_take(rec, again));
    CHECK(again.fault_type == 0);
}

TEST_CASE("fault record: the watchdog's early warning is a watchdog reset, not a crash") {
    board::FaultRecord rec{};
    board::fault_record_store(rec, board::kFaultWatchdog, 0x08005ABCu, 0x08004001u);
    hal::BootInfo info;
    CHECK(board::fault_record_take(rec, info));
    CHECK(info.watchdog_reset);
    CHECK(info.fault_type == board::kFaultWatchdog);
    CHECK(info.fault_pc == 0x08005ABCu);  // where the loop hung
    board::fault_record_store(rec, board::kFaultUsage, 1, 2);
    hal::BootInfo crash;
    CHECK(board::fault_record_take(rec, crash));
    CHECK(!crash.watchdog_reset);
}

TEST_CASE("fault record: power-on RAM garbage is not a fault") {
    board::FaultRecord rec;
    std::memset(&rec, 0xA5, sizeof(rec));
    hal::BootInfo info;
    CHECK(!board::fault_record_take(rec, info));
    CHECK(info.fault_type == 0);
    // The magic alone is not enough: the check word must match too.
    board::fault_record_store(rec, board::kFaultHard, 1, 2);
    rec.pc ^= 0x10;
    CHECK(!board::fault_record_take(rec, info));
    CHECK(info.fault_type == 0);
}

TEST_CASE("crc32: IEEE check value and chaining") {
    const uint8_t msg[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    CHECK(board::crc32(msg, 9) == 0xCBF43926u);
    CHECK(board::crc32_update(board::crc32(msg, 4), msg + 4, 5) == 0xCBF43926u);
    CHECK(board::crc32(msg, 0) == 0u);
}

TEST_CASE("spsc ring: wraps, reports size and space, refuses when full") {
    board::SpscRing<8> ring;
    uint8_t out[8];
    for (int round = 0; round < 5; ++round) {
        const uint8_t in[6] = {1, 2, 3, 4, 5, static_cast<uint8_t>(round)};
        CHECK(ring.push(in, 6) == 6);
        CHECK(ring.size() == 6 && ring.space() == 2);
        CHECK(ring.pop(out, 4) == 4);
        CHECK(ring.pop(out + 4, 8) == 2);
        CHECK(out[0] == 1 && out[5] == static_cast<uint8_t>(round));
        CHECK(ring.empty());
    }
    for (int i = 0; i < 8; ++i) CHECK(ring.push(static_cast<uint8_t>(i)));
    CHECK(!ring.push(9));
    const uint8_t more[3] = {1, 2, 3};
    CHECK(ring.push(more, 3) == 0);
    ring.discard();
    CHECK(ring.empty() && ring.space() == 8);
}
