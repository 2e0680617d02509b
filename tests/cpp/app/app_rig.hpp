// A whole firmware application on fake seams: a fake clock, a host link made of two byte
// queues, the fake Dynamixel bus with two fake XL-320s (real Protocol 2.0 bytes), RAM
// parameter storage. The test plays the host with the real C++ frame codec.
#pragma once

#include <cstdint>
#include <cstring>
#include <new>

#include "core/app/app.hpp"
#include "core/protocol/frame_decoder.hpp"
#include "core/protocol/frame_encoder.hpp"
#include "fakes/dxl_fake_bus.hpp"
#include "fakes/dxl_fake_xl320.hpp"
#include "fakes/watchdog_fake.hpp"
#include "hal/board.hpp"

namespace uavarm::testapp {

class ByteQueue {
public:
    static constexpr size_t kCap = 32768;
    size_t push(const uint8_t* d, size_t n) {
        size_t k = 0;
        for (; k < n && len_ < kCap; ++k) buf_[(head_ + len_++) % kCap] = d[k];
        return k;
    }
    size_t pop(uint8_t* d, size_t n) {
        size_t k = 0;
        for (; k < n && len_ > 0; ++k, --len_) {
            d[k] = buf_[head_];
            head_ = (head_ + 1) % kCap;
        }
        return k;
    }
    size_t size() const { return len_; }
    size_t space() const { return kCap - len_; }

private:
    uint8_t buf_[kCap] = {};
    size_t head_ = 0;
    size_t len_ = 0;
};

class FakeHostLink final : public hal::HostLink {
public:
    size_t read(uint8_t* buf, size_t max) override { return to_fw.pop(buf, max); }
    size_t write(const uint8_t* data, size_t len) override { return to_host.push(data, len); }
    size_t write_space() const override { return to_host.space(); }
    bool connected() const override { return true; }
    ByteQueue to_fw;
    ByteQueue to_host;
};

class RamParamStore final : public hal::ParamStore {
public:
    hal::StoreStatus load(uint8_t* buf, size_t max, size_t& len) override {
        len = 0;
        if (corrupt) return hal::StoreStatus::kCorrupt;
        if (size == 0) return hal::StoreStatus::kEmpty;
        if (size > max) return hal::StoreStatus::kTooLarge;
        std::memcpy(buf, data, size);
        len = size;
        return hal::StoreStatus::kOk;
    }
    hal::StoreStatus save(const uint8_t* d, size_t n) override {
        if (n > sizeof(data)) return hal::StoreStatus::kTooLarge;
        std::memcpy(data, d, n);
        size = n;
        saves++;
        return hal::StoreStatus::kOk;
    }
    size_t capacity() const override { return sizeof(data); }
    uint8_t data[1024] = {};
    size_t size = 0;
    bool corrupt = false;
    int saves = 0;
};

class FakeBoard final : public hal::Board {
public:
    FakeBoard() : bus(fake_clock), servo1(1), servo2(2), dog(fake_clock) {
        bus.attach(servo1);
        bus.attach(servo2);
    }
    hal::Clock& clock() override { return clock_ref(); }
    hal::HostLink& host_link() override { return link; }
    hal::ServoBus& servo_bus() override { return bus; }
    hal::ParamStore& param_store() override { return store; }
    hal::Watchdog& watchdog() override { return dog; }
    hal::BootInfo boot_info() const override { return boot; }
    uint32_t build_id() const override { return build; }
    void set_led_mode(uint8_t mode) override { led = mode; }
    bool stop_button_pressed() override {
        const bool p = button;
        button = false;
        return p;
    }
    void wait_until_us(uint64_t) override {}
    void enter_bootloader() override { bootloader_requests++; }

    testfakes::DxlFakeClock fake_clock;
    testfakes::FakeDxlBus bus;
    testfakes::FakeXl320 servo1;
    testfakes::FakeXl320 servo2;
    FakeHostLink link;
    RamParamStore store;
    testfakes::FakeWatchdog dog;
    hal::BootInfo boot;  // what the board reports about the last reset
    uint32_t build = 0;  // the build id of the image (the board: its id block)
    uint8_t led = 0;
    bool button = false;
    int bootloader_requests = 0;

private:
    hal::Clock& clock_ref() { return fake_clock; }
};

// Counts what the firmware sent to the host and keeps the latest of each kind.
struct HostView {
    int acks = 0;
    int nacks = 0;
    int hello_replies = 0;
    int joint_states = 0;
    int wrenches = 0;
    int previews = 0;
    int statuses = 0;
    int param_values = 0;
    int time_syncs = 0;
    int logs = 0;
    int payloads = 0;
    proto::Log last_log;
    proto::Payload last_payload;
    // The latest JOINT_STATEs, oldest overwritten (js_count counts them all).
    static constexpr int kJsKept = 512;
    proto::JointState js[kJsKept];
    int js_count = 0;
    const proto::JointState& js_back(int k) const { return js[(js_count - 1 - k) % kJsKept]; }
    proto::Ack last_ack;
    proto::Nack last_nack;
    proto::HelloReply last_hello;
    proto::JointState last_joint_state;
    proto::Wrench last_wrench;
    proto::WrenchPreview last_preview;
    proto::Status last_status;
    proto::ParamValue last_param;
};

class AppRig {
public:
    // begin_now = false: the test prepares the board (stored parameters, boot info, servos
    // that do not answer yet) and calls begin() itself.
    explicit AppRig(bool begin_now = true)
        : app(board), host_decoder(proto::Direction::kFwToHost) {
        board.fake_clock.t_us = 1000;
        if (begin_now) app.begin();
    }
    void begin() { app.begin(); }

    template <class M>
    uint16_t send(const M& m) {
        return send_with_seq(m, ++seq);
    }
    template <class M>
    uint16_t send_with_seq(const M& m, uint16_t s) {
        uint8_t wire[proto::kMaxWireBytes];
        const size_t n = proto::encode_message(m, s, wire, sizeof(wire));
        board.link.to_fw.push(wire, n);
        return s;
    }
    void send_raw(const uint8_t* d, size_t n) { board.link.to_fw.push(d, n); }

    // Runs the firmware for dt_us of fake time, waking when it asks, heartbeating at 20 Hz
    // when heartbeats is set, and decoding everything it sends.
    void run_for(uint64_t dt_us) {
        const uint64_t end = board.fake_clock.t_us + dt_us;
        for (int guard = 0; guard < 2000000 && board.fake_clock.t_us < end; ++guard) {
            if (heartbeats && board.fake_clock.t_us >= next_heartbeat_us) {
                proto::Heartbeat hb;
                hb.host_time_us = static_cast<uint32_t>(board.fake_clock.t_us);
                send(hb);
                next_heartbeat_us = board.fake_clock.t_us + 50000;
            }
            board.servo1.advance_to(board.fake_clock.t_us);
            board.servo2.advance_to(board.fake_clock.t_us);
            app.step();
            drain();
            uint64_t wake = app.next_wake_us();
            if (wake <= board.fake_clock.t_us) wake = board.fake_clock.t_us + 1;
            if (wake > end) wake = end;
            board.fake_clock.t_us = wake;
        }
    }

    // TORQUE on, and 20 ms for the servo bus to apply it.
    void torque_on() {
        proto::Torque t;
        t.enable = 1;
        send(t);
        run_for(20000);
    }

    // The firmware frozen for dt_us (a stalled loop: no step()), while the world goes on: the
    // servos keep moving toward their last goal and the host keeps heartbeating (its frames
    // queue up in the link), as a board whose main loop hung or a SIGSTOPped SIL process.
    void freeze_for(uint64_t dt_us) {
        const uint64_t end = board.fake_clock.t_us + dt_us;
        while (board.fake_clock.t_us < end) {
            uint64_t next = board.fake_clock.t_us + 1000;
            if (next > end) next = end;
            board.fake_clock.t_us = next;
            board.servo1.advance_to(next);
            board.servo2.advance_to(next);
            if (heartbeats && next >= next_heartbeat_us) {
                proto::Heartbeat hb;
                hb.host_time_us = static_cast<uint32_t>(next);
                send(hb);
                next_heartbeat_us = next + 50000;
            }
        }
    }

    // TORQUE off (the arm holds with torque on after boot), and 20 ms for the bus.
    void torque_off() {
        proto::Torque t;
        t.enable = 0;
        send(t);
        run_for(20000);
    }

    void open_session() {
        proto::Hello h;
        h.host_schema_hash = proto::kSchemaHash;
        send(h);
        heartbeats = true;
        next_heartbeat_us = board.fake_clock.t_us;
        run_for(20000);
    }

    void drain() {
        uint8_t b[256];
        for (size_t n; (n = board.link.to_host.pop(b, sizeof(b))) > 0;) {
            for (size_t i = 0; i < n; ++i) {
                if (host_decoder.push(b[i]) == proto::FrameDecoder::Event::kFrame) take(host_decoder.frame());
            }
        }
    }

    void take(const proto::FrameView& f) {
        switch (static_cast<proto::MsgId>(f.msg_id)) {
            case proto::MsgId::kAck: view.acks++; proto::decode_body(f.body, f.body_len, view.last_ack); break;
            case proto::MsgId::kNack: view.nacks++; proto::decode_body(f.body, f.body_len, view.last_nack); break;
            case proto::MsgId::kHelloReply: view.hello_replies++; proto::decode_body(f.body, f.body_len, view.last_hello); break;
            case proto::MsgId::kJointState:
                view.joint_states++;
                proto::decode_body(f.body, f.body_len, view.last_joint_state);
                view.js[view.js_count % HostView::kJsKept] = view.last_joint_state;
                view.js_count++;
                break;
            case proto::MsgId::kWrench: view.wrenches++; proto::decode_body(f.body, f.body_len, view.last_wrench); break;
            case proto::MsgId::kWrenchPreview: view.previews++; proto::decode_body(f.body, f.body_len, view.last_preview); break;
            case proto::MsgId::kStatus: view.statuses++; proto::decode_body(f.body, f.body_len, view.last_status); break;
            case proto::MsgId::kParamValue: view.param_values++; proto::decode_body(f.body, f.body_len, view.last_param); break;
            case proto::MsgId::kTimeSync: view.time_syncs++; break;
            case proto::MsgId::kLog: view.logs++; proto::decode_body(f.body, f.body_len, view.last_log); break;
            case proto::MsgId::kPayload: view.payloads++; proto::decode_body(f.body, f.body_len, view.last_payload); break;
            default: break;
        }
    }

    FakeBoard board;
    app::App app;
    proto::FrameDecoder host_decoder;
    HostView view;
    uint16_t seq = 0;
    bool heartbeats = false;
    uint64_t next_heartbeat_us = 0;
};

// A new rig for a test case, in the one static slot every test case shares: the rig before
// it ends here. A rig is 110 KB (mostly its byte queues and JOINT_STATE history), and the
// Cortex-M3 test build has 4 MB of RAM: one static rig per test case (36 of them) filled it.
inline AppRig& fresh_rig(bool begin_now = true) {
    alignas(AppRig) static unsigned char slot[sizeof(AppRig)];
    static AppRig* live = nullptr;
    if (live != nullptr) live->~AppRig();
    live = new (slot) AppRig(begin_now);
    return *live;
}

}  // namespace uavarm::testapp
