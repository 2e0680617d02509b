#include "core/dxl/master.hpp"

#include "core/dxl/packet_builder.hpp"
#include "core/dxl/protocol.hpp"

namespace uavarm::dxl {
namespace {

// How long the bus may refuse a packet (still sending something else) before giving up.
constexpr uint32_t kSendPatienceUs = 2000;
// Bytes read from the bus per call; a poll reads at most kReadRounds of these.
constexpr size_t kChunk = 32;
constexpr int kReadRounds = 8;

}  // namespace

void Master::reset(const MasterConfig& config) {
    config_ = config;
    parser_ = StatusParser{};
    for (auto& b : tx_) b = 0;
    tx_len_ = 0;
    for (auto& r : replies_) r = Reply{};
    expected_ = 0;
    reply_len_ = 0;
    state_ = State::kIdle;
    result_ = TxnResult::kNone;
    attempts_left_ = 0;
    extended_ = false;
    started_us_ = 0;
    send_deadline_us_ = 0;
    tx_done_us_ = 0;
    tx_expected_done_us_ = 0;
    deadline_us_ = 0;
    last_duration_us_ = 0;
    stats_ = MasterStats{};
}

bool Master::start(size_t tx_len, const uint8_t* ids, uint8_t count, uint16_t reply_len,
                   uint64_t now_us) {
    if (tx_len == 0 || count > kMaxServos || reply_len > kMaxReadLen) {
        result_ = TxnResult::kBadRequest;
        return false;
    }
    tx_len_ = tx_len;
    expected_ = count;
    reply_len_ = reply_len;
    for (uint8_t i = 0; i < count; ++i) {
        replies_[i] = Reply{};
        replies_[i].id = ids[i];
    }
    attempts_left_ = config_.max_retries;
    result_ = TxnResult::kNone;
    started_us_ = now_us;
    send_deadline_us_ = now_us + kSendPatienceUs;
    stats_.transactions++;
    state_ = State::kSend;
    send(now_us);
    return true;
}

void Master::send(uint64_t now_us) {
    // A stale byte from an earlier exchange must not be taken for this one's reply.
    bus_.flush_input();
    parser_.reset();
    extended_ = false;
    if (bus_.transmit(tx_, tx_len_)) {
        state_ = State::kTransmitting;
        tx_expected_done_us_ = now_us + wire_time_us(static_cast<uint32_t>(tx_len_), config_.baud);
    } else if (now_us >= send_deadline_us_) {
        stats_.tx_rejected++;
        finish(TxnResult::kTxRejected, now_us);
    }
}

bool Master::ping(uint8_t id, uint64_t now_us) {
    if (busy() || id == kBroadcastId) return false;
    // Ping data: model number (2) and firmware version (1).
    return start(build_ping(id, tx_, sizeof tx_), &id, 1, 3, now_us);
}

bool Master::read(uint8_t id, uint16_t address, uint16_t length, uint64_t now_us) {
    if (busy() || id == kBroadcastId || length == 0 || length > kMaxReadLen) return false;
    return start(build_read(id, address, length, tx_, sizeof tx_), &id, 1, length, now_us);
}

bool Master::write(uint8_t id, uint16_t address, const uint8_t* data, uint16_t length,
                   uint64_t now_us) {
    if (busy() || length == 0) return false;
    const size_t n = build_write(id, address, data, length, tx_, sizeof tx_);
    // A broadcast write gets no status.
    return start(n, &id, id == kBroadcastId ? 0 : 1, 0, now_us);
}

bool Master::reboot(uint8_t id, uint64_t now_us) {
    if (busy() || id == kBroadcastId) return false;
    return start(build_reboot(id, tx_, sizeof tx_), &id, 1, 0, now_us);
}

bool Master::sync_write(uint16_t address, uint16_t length, const uint8_t* ids,
                        const uint8_t* data, uint8_t count, uint64_t now_us) {
    if (busy() || count == 0 || count > kMaxServos || length == 0) return false;
    const size_t n = build_sync_write(address, length, ids, data, count, tx_, sizeof tx_);
    return start(n, ids, 0, 0, now_us);
}

bool Master::sync_read(uint16_t address, uint16_t length, const uint8_t* ids, uint8_t count,
                       uint64_t now_us) {
    if (busy() || count == 0 || count > kMaxServos || length == 0 || length > kMaxReadLen)
        return false;
    const size_t n = build_sync_read(address, length, ids, count, tx_, sizeof tx_);
    return start(n, ids, count, length, now_us);
}

uint8_t Master::received_count() const {
    uint8_t n = 0;
    for (uint8_t i = 0; i < expected_; ++i) n = static_cast<uint8_t>(n + replies_[i].received);
    return n;
}

void Master::finish(TxnResult r, uint64_t now_us) {
    result_ = r;
    state_ = State::kIdle;
    last_duration_us_ = static_cast<uint32_t>(now_us - started_us_);
    if (r == TxnResult::kPartial || r == TxnResult::kTimeout) stats_.timeouts++;
}

void Master::take_packet() {
    const Packet& p = parser_.packet();
    bool used = false;
    if (p.is_status() && p.param_len >= 1) {
        for (uint8_t i = 0; i < expected_; ++i) {
            Reply& r = replies_[i];
            // A resent sync read may bring a second copy: the later one is fresher.
            if (r.id != p.id) continue;
            // A read answered with an error carries no data; otherwise the size must match.
            const bool sized = p.data_len() == reply_len_ || (p.error() & kErrNumberMask) != 0;
            if (!sized) break;
            r.received = true;
            r.error = p.error();
            r.len = static_cast<uint8_t>(p.data_len() <= kMaxReadLen ? p.data_len() : 0);
            for (uint8_t k = 0; k < r.len; ++k) r.data[k] = p.data()[k];
            used = true;
            break;
        }
    }
    if (!used) stats_.unexpected++;
    parser_.release();
}

uint64_t Master::next_event_us() const {
    switch (state_) {
        case State::kIdle: return UINT64_MAX;
        case State::kSend: return 0;  // retrying to get the bus: as soon as possible
        case State::kTransmitting: return tx_expected_done_us_;
        case State::kAwaiting: break;
    }
    // When every reply should be in (at the servos' return delay, without our margin);
    // after that, the deadline.
    const uint32_t per_reply =
        config_.return_delay_us + wire_time_us(kStatusOverhead + reply_len_, config_.baud);
    const uint64_t complete = tx_done_us_ + static_cast<uint64_t>(per_reply) * expected_;
    return complete < deadline_us_ && received_count() < expected_ ? complete : deadline_us_;
}

bool Master::poll(uint64_t now_us) {
    if (state_ == State::kIdle) return false;
    if (state_ == State::kSend) {
        send(now_us);
        if (state_ == State::kIdle) return true;
        if (state_ == State::kSend) return false;
    }
    if (state_ == State::kTransmitting) {
        if (bus_.transmitting()) return false;
        tx_done_us_ = now_us;
        if (expected_ == 0) {
            finish(TxnResult::kOk, now_us);
            return true;
        }
        const uint32_t per_reply =
            config_.return_delay_us + wire_time_us(kStatusOverhead + reply_len_, config_.baud);
        deadline_us_ =
            now_us + per_reply * expected_ + config_.margin_us + bus_.reply_latency_us();
        state_ = State::kAwaiting;
    }
    // kAwaiting: take what has arrived.
    uint8_t chunk[kChunk];
    for (int round = 0; round < kReadRounds; ++round) {
        const size_t n = bus_.receive(chunk, sizeof chunk);
        if (n == 0) break;
        size_t used = 0;
        // Each pass consumes bytes or hands out one packet: bounded by n + packets.
        for (size_t guard = 0; guard <= 2 * n && used < n; ++guard) {
            used += parser_.feed(chunk + used, n - used);
            if (parser_.ready()) take_packet();
        }
    }
    const uint8_t got = received_count();
    if (got == expected_) {
        finish(TxnResult::kOk, now_us);
        return true;
    }
    if (now_us < deadline_us_) return false;
    // A reply half way through the wire is worth the time its missing bytes need.
    if (!extended_ && parser_.pending() > 0) {
        extended_ = true;
        stats_.deadline_extensions++;
        const size_t missing = parser_.missing() > 0 ? parser_.missing() : kStatusOverhead;
        deadline_us_ = now_us + wire_time_us(static_cast<uint32_t>(missing), config_.baud) +
                       config_.margin_us;
        return false;
    }
    if (attempts_left_ > 0) {
        attempts_left_--;
        stats_.retries++;
        state_ = State::kSend;
        send_deadline_us_ = now_us + kSendPatienceUs;
        send(now_us);
        return state_ == State::kIdle;
    }
    finish(got == 0 ? TxnResult::kTimeout : TxnResult::kPartial, now_us);
    return true;
}

}  // namespace uavarm::dxl
