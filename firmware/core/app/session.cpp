#include "core/app/session.hpp"

#include <cstring>

namespace uavarm::app {

void Session::ack(uint16_t seq, uint8_t msg_id) {
    proto::Ack a;
    a.ack_seq = seq;
    a.ack_msg_id = msg_id;
    send(a);
}

void Session::nack(uint16_t seq, uint8_t msg_id, proto::NackCode code, uint16_t detail) {
    proto::Nack n;
    n.nack_seq = seq;
    n.nack_msg_id = msg_id;
    n.code = code;
    n.detail = detail;
    tx_.nacks++;
    send(n);
}

void Session::set_open(bool open) {
    if (open) {
        // A new session, a new sequence space: a restarted host's first sequence (random)
        // may meet one of the previous session's, even with the same bytes.
        dedupe_.clear();
        had_session_ = true;
    }
    open_ = open;
}

uint16_t Session::no_session_detail(uint16_t seq) const {
    return had_session_ && dedupe_.covers(seq) ? kNoSessionNotRun : 0;
}

void Session::log(proto::LogLevel level, const char* text, uint64_t now_us, uint32_t max_per_s) {
    if (now_us - log_window_start_us_ >= 1000000u) {
        log_window_start_us_ = now_us;
        log_in_window_ = 0;
    }
    if (max_per_s == 0 || log_in_window_ >= max_per_s) {
        tx_.logs_suppressed++;
        if (log_suppressed_since_last_ < 0xFFFFu) log_suppressed_since_last_++;
        return;
    }
    proto::Log m;
    m.t_us = static_cast<uint32_t>(now_us);
    m.level = level;
    m.suppressed = log_suppressed_since_last_;
    size_t len = 0;
    while (len < sizeof(m.text) && text[len] != '\0') ++len;
    std::memcpy(m.text, text, len);
    m.text_len = static_cast<uint8_t>(len);
    if (send(m)) {
        log_in_window_++;
        log_suppressed_since_last_ = 0;
    }
}

}  // namespace uavarm::app
