// The fault record kept across a reset in RAM that start-up does not clear (.noinit).
// A fault handler fills it and resets; the next boot takes it into hal::BootInfo and clears
// it. The check word tells a real record from the random RAM content after power-on.
#pragma once
#include <cstdint>

#include "hal/board.hpp"

namespace uavarm::board {

enum FaultType : uint8_t {
    kFaultNone = 0,
    kFaultHard = 1,
    kFaultMemManage = 2,
    kFaultBus = 3,
    kFaultUsage = 4,
    kFaultNmi = 5,
    kFaultUnexpectedIrq = 6,
    kFaultClock = 7,  // HSE did not start: running on HSI, USB timing unusable
    kFaultWatchdog = 8,  // the loop watchdog's early warning: pc/lr where the loop was
};

struct FaultRecord {
    uint32_t magic;
    uint32_t type;
    uint32_t pc;
    uint32_t lr;
    uint32_t check;
};

constexpr uint32_t kFaultRecordMagic = 0xFA017EC0u;

void fault_record_store(FaultRecord& rec, uint8_t type, uint32_t pc, uint32_t lr);
// Copies a valid record into info (fault_type, fault_pc, fault_lr; watchdog_reset for a
// kFaultWatchdog record) and clears it.
// Returns false (info untouched) when the RAM holds no valid record.
bool fault_record_take(FaultRecord& rec, hal::BootInfo& info);

}  // namespace uavarm::board
