#include "core/board/fault_record.hpp"

namespace uavarm::board {

namespace {
uint32_t check_of(const FaultRecord& r) {
    return ~(r.magic ^ (r.type * 0x9E3779B1u) ^ r.pc ^ (r.lr << 1));
}
}  // namespace

void fault_record_store(FaultRecord& rec, uint8_t type, uint32_t pc, uint32_t lr) {
    rec.magic = kFaultRecordMagic;
    rec.type = type;
    rec.pc = pc;
    rec.lr = lr;
    rec.check = check_of(rec);
}

bool fault_record_take(FaultRecord& rec, hal::BootInfo& info) {
    const bool valid = rec.magic == kFaultRecordMagic && rec.check == check_of(rec) &&
                       rec.type != kFaultNone && rec.type <= 0xFFu;
    if (valid) {
        info.fault_type = static_cast<uint8_t>(rec.type);
        info.fault_pc = rec.pc;
        info.fault_lr = rec.lr;
        // The watchdog's early warning recorded where the loop was before it reset.
        if (rec.type == kFaultWatchdog) info.watchdog_reset = true;
    }
    rec.magic = 0;
    rec.type = 0;
    rec.pc = 0;
    rec.lr = 0;
    rec.check = 0;
    return valid;
}

}  // namespace uavarm::board
