#include "core/protocol/dedupe.hpp"

namespace uavarm::proto {

namespace {

// Serial-number order of two 16-bit sequence numbers: a comes after b.
bool seq_after(uint16_t a, uint16_t b) {
    return static_cast<int16_t>(static_cast<uint16_t>(a - b)) > 0;
}

}  // namespace

const CommandOutcome* SeqDeduper::find(uint16_t seq, uint8_t msg_id, uint32_t crc) const {
    for (size_t i = 0; i < count_; ++i) {
        const Entry& e = entries_[i];
        if (e.seq == seq && e.msg_id == msg_id && e.crc == crc) return &e.outcome;
    }
    return nullptr;
}

void SeqDeduper::record(uint16_t seq, uint8_t msg_id, uint32_t crc, CommandOutcome outcome) {
    if (count_ == kSlots) {
        // Entries are dropped in the order they were recorded, which need not be sequence
        // order (a retry can run after a newer command): keep the newest dropped number.
        const uint16_t gone = entries_[next_].seq;
        if (!dropped_ || seq_after(gone, newest_dropped_seq_)) newest_dropped_seq_ = gone;
        dropped_ = true;
    }
    entries_[next_] = Entry{crc, seq, msg_id, outcome};
    next_ = (next_ + 1) % kSlots;
    if (count_ < kSlots) count_++;
}

void SeqDeduper::clear() {
    next_ = 0;
    count_ = 0;
    dropped_ = false;
    newest_dropped_seq_ = 0;
}

bool SeqDeduper::covers(uint16_t seq) const {
    return !dropped_ || seq_after(seq, newest_dropped_seq_);
}

}  // namespace uavarm::proto
