// Protocol 2.0 master on the half-duplex ServoBus seam: one transaction at a time, run as a
// state machine by poll(now_us). Nothing blocks: start a transaction, then poll until it is
// done. Each transaction has a deadline computed from the wire time of the expected replies,
// the servos' return delay and a margin; a reply still arriving at the deadline gets the time
// its missing bytes need (once); bounded retries resend the instruction.
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/dxl/status_parser.hpp"
#include "hal/servo_bus.hpp"

namespace uavarm::dxl {

constexpr size_t kMaxServos = 4;
constexpr size_t kMaxReadLen = 24;
constexpr size_t kTxCapacity = 64;

struct MasterConfig {
    uint32_t baud = 1000000;
    uint32_t return_delay_us = 500;  // what the servos are set to (XL-320 default 500 us)
    uint32_t margin_us = 300;        // servo processing, poll granularity
    uint8_t max_retries = 1;         // resends after a timeout or a corrupt reply
};

enum class TxnResult : uint8_t {
    kNone = 0,
    kOk,          // every expected reply arrived (or none was expected)
    kPartial,     // some replies of a sync read missing after the retries
    kTimeout,     // no reply at all after the retries
    kTxRejected,  // the bus would not take the packet
    kBadRequest,  // the request did not fit the buffers
};

struct Reply {
    uint8_t id = 0;
    bool received = false;
    uint8_t error = 0;  // status error byte (bit 7 = alert)
    uint8_t len = 0;
    uint8_t data[kMaxReadLen] = {};
};

struct MasterStats {
    uint32_t transactions = 0;
    uint32_t timeouts = 0;        // transactions that ended without every reply
    uint32_t retries = 0;
    uint32_t deadline_extensions = 0;
    uint32_t unexpected = 0;      // valid packets nobody asked for, or of the wrong size
    uint32_t tx_rejected = 0;
};

class Master {
public:
    Master(hal::ServoBus& bus, const MasterConfig& config) : bus_(bus) { reset(config); }

    // Back to the state of a master just constructed with config: idle, no result, no
    // replies, counters at zero. A transaction still running is abandoned, not waited for.
    void reset(const MasterConfig& config);

    // Each returns false (and does nothing) while a transaction is running or when the
    // request is malformed; otherwise the transaction is started at now_us.
    bool ping(uint8_t id, uint64_t now_us);
    bool read(uint8_t id, uint16_t address, uint16_t length, uint64_t now_us);
    bool write(uint8_t id, uint16_t address, const uint8_t* data, uint16_t length,
               uint64_t now_us);
    bool reboot(uint8_t id, uint64_t now_us);
    // No status replies: done when the packet has left the wire.
    bool sync_write(uint16_t address, uint16_t length, const uint8_t* ids, const uint8_t* data,
                    uint8_t count, uint64_t now_us);
    bool sync_read(uint16_t address, uint16_t length, const uint8_t* ids, uint8_t count,
                   uint64_t now_us);

    // Advances the transaction; returns true on the call that completes it (then result() is
    // valid and the master is idle again); false while running and while idle.
    bool poll(uint64_t now_us);
    bool busy() const { return state_ != State::kIdle; }
    // When poll() next has something to do (the wire is free, the replies should be in, or
    // the deadline); UINT64_MAX while idle. Lets a simulated clock skip the waiting.
    uint64_t next_event_us() const;

    TxnResult result() const { return result_; }
    uint8_t reply_count() const { return expected_; }
    const Reply& reply(size_t i) const { return replies_[i]; }
    // When the instruction finished leaving the wire: the servos sampled about then.
    uint64_t tx_done_us() const { return tx_done_us_; }
    // Bus time of the last transaction from the start of sending to its end.
    uint32_t last_duration_us() const { return last_duration_us_; }

    void set_return_delay_us(uint32_t us) { config_.return_delay_us = us; }
    const MasterConfig& config() const { return config_; }
    const MasterStats& stats() const { return stats_; }
    const ParserStats& parser_stats() const { return parser_.stats(); }

private:
    enum class State : uint8_t { kIdle, kSend, kTransmitting, kAwaiting };

    bool start(size_t tx_len, const uint8_t* ids, uint8_t count, uint16_t reply_len,
               uint64_t now_us);
    void send(uint64_t now_us);
    void finish(TxnResult r, uint64_t now_us);
    void take_packet();
    uint8_t received_count() const;

    hal::ServoBus& bus_;
    // reset() sets every member below: a new one goes there too.
    MasterConfig config_;
    StatusParser parser_;
    uint8_t tx_[kTxCapacity] = {};
    size_t tx_len_ = 0;
    Reply replies_[kMaxServos];
    uint8_t expected_ = 0;
    uint16_t reply_len_ = 0;  // data bytes per reply (after the error byte)
    State state_ = State::kIdle;
    TxnResult result_ = TxnResult::kNone;
    uint8_t attempts_left_ = 0;
    bool extended_ = false;
    uint64_t started_us_ = 0;
    uint64_t send_deadline_us_ = 0;
    uint64_t tx_done_us_ = 0;
    uint64_t tx_expected_done_us_ = 0;
    uint64_t deadline_us_ = 0;
    uint32_t last_duration_us_ = 0;
    MasterStats stats_;
};

}  // namespace uavarm::dxl
