// The firmware end of the host link: frames in (streaming decoder, per-reason counters),
// frames out (sequence numbers, whole frames or nothing), the HELLO session, duplicate
// commands, and rate-limited LOG lines.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/protocol/dedupe.hpp"
#include "core/protocol/frame_decoder.hpp"
#include "core/protocol/frame_encoder.hpp"
#include "hal/host_link.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

// NACK NO_SESSION's detail when the firmware vouches that the refused frame never ran: a
// session was open since it started, and the frame is neither in that session's record nor
// older than anything the record has dropped. 0: it cannot tell (no session since it
// started, so the frame may have run before a restart; or it may have been dropped).
// docs/protocol.md, *Commands*; host/link/session.py holds the same value.
constexpr uint16_t kNoSessionNotRun = 1;

struct TxCounters {
    uint32_t frames = 0;
    uint32_t dropped = 0;  // frames that did not fit the transmit queue
    uint32_t nacks = 0;
    uint32_t duplicates = 0;
    uint32_t logs_suppressed = 0;
};

class Session {
public:
    explicit Session(hal::HostLink& link) : link_(link), decoder_(proto::Direction::kHostToFw) {}

    // Decodes up to max_bytes received bytes; calls on_frame(view, rx_time_us) for every
    // valid frame and on_reject(info) for rejected ones whose header is trustworthy.
    template <typename OnFrame, typename OnReject>
    void receive(size_t max_bytes, uint64_t now_us, OnFrame on_frame, OnReject on_reject);

    // Sends a message; false (and counted) when the transmit queue has no room for it.
    template <class M>
    bool send(const M& m);

    void ack(uint16_t seq, uint8_t msg_id);
    void nack(uint16_t seq, uint8_t msg_id, proto::NackCode code, uint16_t detail);
    // Rate-limited LOG line (max_per_s = 0: LOG off).
    void log(proto::LogLevel level, const char* text, uint64_t now_us, uint32_t max_per_s);

    bool open() const { return open_; }
    // Opening starts a new session, also when one was open (a host that restarted): the
    // record of commands is cleared. Closing keeps it for the retries of the session's
    // commands (App::on_frame looks them up before the session check).
    void set_open(bool open);
    // NACK NO_SESSION's detail for a command frame that is not in the record:
    // kNoSessionNotRun or 0.
    uint16_t no_session_detail(uint16_t seq) const;

    proto::SeqDeduper& dedupe() { return dedupe_; }
    const proto::DecoderCounters& rx() const { return decoder_.counters(); }
    const TxCounters& tx() const { return tx_; }
    void count_duplicate() { tx_.duplicates++; }

private:
    hal::HostLink& link_;
    proto::FrameDecoder decoder_;
    proto::SeqDeduper dedupe_;
    TxCounters tx_;
    uint16_t tx_seq_ = 0;
    bool open_ = false;
    bool had_session_ = false;  // a session opened since start: the record is the last one's
    uint64_t log_window_start_us_ = 0;
    uint32_t log_in_window_ = 0;
    uint16_t log_suppressed_since_last_ = 0;
    uint8_t tx_buf_[proto::kMaxWireBytes + 1] = {};
};

template <typename OnFrame, typename OnReject>
void Session::receive(size_t max_bytes, uint64_t now_us, OnFrame on_frame, OnReject on_reject) {
    uint8_t chunk[64];
    size_t total = 0;
    while (total < max_bytes) {  // bounded by max_bytes
        const size_t want = (max_bytes - total) < sizeof(chunk) ? (max_bytes - total) : sizeof(chunk);
        const size_t n = link_.read(chunk, want);
        if (n == 0) break;
        total += n;
        for (size_t i = 0; i < n; ++i) {
            const proto::FrameDecoder::Event ev = decoder_.push(chunk[i]);
            if (ev == proto::FrameDecoder::Event::kFrame) {
                on_frame(decoder_.frame(), now_us);
            } else if (ev == proto::FrameDecoder::Event::kRejected) {
                on_reject(decoder_.last_reject());
            }
        }
    }
}

template <class M>
bool Session::send(const M& m) {
    // A 0x00 first closes whatever came before on the line (noise, half a frame from before
    // a reconnect), so it cannot merge into this frame; decoders skip the empty segment.
    tx_buf_[0] = 0;
    const size_t frame = proto::encode_message(m, tx_seq_, tx_buf_ + 1, sizeof(tx_buf_) - 1);
    const size_t n = frame + 1;
    if (frame == 0 || link_.write_space() < n) {
        tx_.dropped++;
        return false;
    }
    const size_t written = link_.write(tx_buf_, n);
    if (written != n) {  // write_space() promised room: a partial frame resyncs at the 0x00
        tx_.dropped++;
        return false;
    }
    tx_seq_++;
    tx_.frames++;
    return true;
}

}  // namespace uavarm::app
