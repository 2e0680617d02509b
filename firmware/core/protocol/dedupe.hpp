// Remembers the outcome of the last few commands so that a retransmitted command (same
// sequence, id and CRC: the host retries with identical bytes) is acknowledged again with the
// same ACK or NACK but never executed twice.
//
// The record belongs to one session: the application clears it when a session opens (every
// HELLO answered OK) and keeps it when the session closes, so that a retry of a command of
// the session that just ended still gets its answer.
#pragma once
#include <cstddef>
#include <cstdint>

namespace uavarm::proto {

struct CommandOutcome {
    uint8_t nack_code = 0;  // 0: ACK; else a NackCode value
    uint16_t detail = 0;    // NACK.detail
};

class SeqDeduper {
public:
    // More than the host ever has in flight (it waits for each ACK before retrying).
    static constexpr size_t kSlots = 16;

    // The outcome recorded for exactly this frame, or nullptr for a new command.
    const CommandOutcome* find(uint16_t seq, uint8_t msg_id, uint32_t crc) const;
    // Records a command's outcome, replacing the oldest entry.
    void record(uint16_t seq, uint8_t msg_id, uint32_t crc, CommandOutcome outcome);
    // Forgets everything (a new session after HELLO).
    void clear();
    size_t size() const { return count_; }

    // True when a command with this sequence number that ran since the last clear would
    // still be found: no entry has been dropped since, or seq comes after every dropped one.
    // Sequence numbers grow by one per host frame (modulo 2^16), so "after" is a signed
    // 16-bit difference; a frame that is not found and is covered did not run.
    bool covers(uint16_t seq) const;

private:
    struct Entry {
        uint32_t crc = 0;
        uint16_t seq = 0;
        uint8_t msg_id = 0;
        CommandOutcome outcome;
    };
    Entry entries_[kSlots] = {};
    size_t next_ = 0;
    size_t count_ = 0;
    // The newest sequence number among the entries dropped to make room (dropped_ set).
    uint16_t newest_dropped_seq_ = 0;
    bool dropped_ = false;
};

}  // namespace uavarm::proto
