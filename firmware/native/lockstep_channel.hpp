// The simulator side-channel of a lockstep run: one Unix stream socket carries simulated
// time and the servo-bus bytes between the simulator (server) and this process (client).
//
// Messages: [type u8][reserved u8][len u16 LE][t_us u64 LE][len payload bytes].
//   fw -> sim  kHello   (t = 0, payload = "uavarm-lockstep-4")
//   fw -> sim  kBusTx   (t = time the first byte goes on the wire, payload = bytes)
//   fw -> sim  kMark    (t = our first wake-up at or after the end of a transmission)
//   fw -> sim  kYield   (t = wake-up time the firmware asks for; it then blocks)
//                       payload: [now_us u64][local_wakes u32]: the firmware's clock when it
//                       yields and how many wake-ups it ran on its own since the last kAdvance
//   sim -> fw  kAdvance (t = the new time)
//                       payload: [horizon_us u64][quiet_us u64][n_now u16][n_future u16]
//                                [n_now bytes][n_future x dt_us u32][n_future bytes]
// Time moves only on kAdvance, so a run is deterministic for a given simulator seed.
//
// Lookahead (conservative parallel simulation): the simulator promises that nothing but the
// listed bytes reaches the firmware before horizon_us. The "now" bytes arrived by t; each
// future byte arrives at t + dt_us (< horizon_us). Until the horizon the firmware advances
// its own clock to each wake-up it asks for and takes the future bytes as they fall due,
// with no round trip. What it does meanwhile that the simulator must see is queued in order
// and sent with the next yield, which the simulator replays at the same simulated times: its
// transmissions (kBusTx), and for each one the first wake-up at or after its end (kMark: the
// servos execute a packet against their state at the master's first look after it, as if it
// had been woken then). A transmission also ends the lookahead: no reply can arrive before
// its end plus one byte, so the horizon moves there; and when the bus was not quiet (the
// simulator's bus had activity until quiet_us, or bytes are still held for later, or we
// transmitted before since the last kAdvance: a collision may drop bytes), the firmware
// yields at once after the step.
#pragma once

#include <cstddef>
#include <cstdint>

namespace uavarm::native {

class LockstepChannel {
public:
    enum Type : uint8_t { kHello = 1, kBusTx = 2, kYield = 3, kAdvance = 4, kMark = 5 };
    static constexpr size_t kMaxPayload = 4096;
    static constexpr size_t kMaxFuture = 512;

    // Connects to the simulator's socket; returns false with errno set on failure.
    bool connect(const char* socket_path);
    bool connected() const { return fd_ >= 0; }
    int fd() const { return fd_; }

    uint64_t now_us() const { return now_us_; }
    // Sends bus bytes stamped with the current time; the transmission ends on the wire at
    // end_us, and no reply byte can reach us before reply_us.
    bool send_bus_tx(const uint8_t* data, size_t len, uint64_t end_us, uint64_t reply_us);
    // Moves time on to wake_us (a request for the past means one microsecond later): on our
    // own while it is before the simulator's horizon, else by blocking until the simulator
    // advances time. Bus bytes that arrived are appended to the receive buffer. Returns
    // false when the simulator has gone away.
    bool yield_until(uint64_t wake_us);

    // Bus bytes received and not yet taken.
    size_t take_bus_rx(uint8_t* buf, size_t max);
    // Bus bytes the receive buffer had no room for.
    uint32_t dropped() const { return rx_dropped_; }

private:
    struct FutureByte {
        uint64_t t_us;
        uint8_t value;
    };

    bool send(Type type, uint64_t t_us, const uint8_t* data, size_t len);
    bool flush();
    bool read_message(uint8_t& type, uint64_t& t_us, const uint8_t*& payload, size_t& len);
    bool wait_advance();
    void fail();
    void receive(const uint8_t* data, size_t len);
    void release_due();

    int fd_ = -1;
    uint64_t now_us_ = 0;
    // Outgoing messages queued until the next yield; incoming bytes not yet parsed.
    uint8_t out_[2 * kMaxPayload] = {};
    size_t out_len_ = 0;
    uint8_t in_[12 + kMaxPayload] = {};
    size_t in_len_ = 0;
    size_t in_used_ = 0;
    uint8_t rx_[kMaxPayload] = {};
    size_t rx_len_ = 0;
    uint32_t rx_dropped_ = 0;
    // Lookahead state from the last kAdvance (a horizon of 0 makes the first wait a yield).
    uint64_t horizon_us_ = 0;
    uint64_t quiet_us_ = UINT64_MAX;
    bool must_yield_ = true;
    bool sent_since_advance_ = false;
    uint64_t mark_at_us_ = UINT64_MAX;  // a transmission ends then: report our next wake-up
    uint32_t local_wakes_ = 0;
    FutureByte future_[kMaxFuture] = {};
    size_t future_len_ = 0;
    size_t future_next_ = 0;
};

}  // namespace uavarm::native
