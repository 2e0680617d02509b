// Fake USB device controller plus a scripted host, for the portable device core.
//
// FakeDcd models what the STM32 USB peripheral and its driver guarantee (see
// core/usb/dcd.hpp): one pending IN packet per endpoint, OUT endpoints that NAK until armed,
// SETUP always accepted and clearing endpoint-0 stalls. It also counts misuse (a second IN
// packet queued over a pending one, writes to closed endpoints, packets over max size, a
// driver call with its interrupt not masked) so tests catch core bugs.
// FakeHost plays the host side of control and bulk transfers through it, packet by packet:
// what the driver's interrupt would queue goes into the device's event queue, and then (with
// auto_task, the default) the main loop runs UsbDevice::task() as the board's does.
#pragma once
#include <cstdint>
#include <cstring>

#include "core/usb/dcd.hpp"
#include "core/usb/usb_device.hpp"

namespace fakes {

class FakeDcd final : public uavarm::usb::Dcd {
public:
    struct Ep {
        bool open = false;
        uavarm::usb::EpType type = uavarm::usb::EpType::kControl;
        uint16_t max_packet = 0;
        bool stalled = false;
        bool armed = false;        // OUT: will ACK one packet
        bool in_pending = false;   // IN: a packet waits for the host
        uint8_t data[64] = {};
        uint16_t len = 0;
    };
    Ep out[8];
    Ep in[8];
    uint8_t rx[8][64] = {};  // the driver's OUT packet buffer per endpoint
    bool pulled_up = false;
    uint8_t address = 0;
    int set_address_calls = 0;
    bool irq_enabled = true;
    int critical_sections = 0;
    int misuse = 0;

    void connect(bool on) override { pulled_up = on; }
    void set_address(uint8_t a) override {
        check_masked();
        address = a;
        ++set_address_calls;
    }
    void ep_open(uint8_t ep, uavarm::usb::EpType type, uint16_t mps) override {
        check_masked();
        Ep& e = slot(ep);
        e = Ep{};
        e.open = true;
        e.type = type;
        e.max_packet = mps;
    }
    void ep_close_all() override {
        check_masked();
        for (int n = 1; n < 8; ++n) {
            out[n] = Ep{};
            in[n] = Ep{};
        }
    }
    void ep_write(uint8_t ep, const uint8_t* data, uint16_t len) override {
        check_masked();
        Ep& e = slot(ep);
        if (!(ep & 0x80) || !e.open || e.in_pending || len > e.max_packet || len > 64 ||
            (len > 0 && data == nullptr)) {
            ++misuse;
            return;
        }
        if (len > 0) std::memcpy(e.data, data, len);
        e.len = len;
        e.in_pending = true;
    }
    void ep_receive(uint8_t ep) override {
        check_masked();
        Ep& e = slot(ep);
        if ((ep & 0x80) || !e.open) {
            ++misuse;
            return;
        }
        e.armed = true;
    }
    void ep_stall(uint8_t ep, bool stall) override {
        check_masked();
        Ep& e = slot(ep);
        e.stalled = stall;
        if (!stall && (ep & 0x7F) != 0) {
            e.in_pending = false;  // the halt flushed the endpoint, like the hardware
            e.armed = false;
        }
    }
    void int_enable(bool on) override {
        if (!on) {
            if (!irq_enabled) ++misuse;  // nested critical section: not expected
            ++critical_sections;
        }
        irq_enabled = on;
    }

    Ep& slot(uint8_t ep) { return (ep & 0x80) ? in[ep & 7] : out[ep & 7]; }
    // The core touches endpoints only with the driver's interrupt masked (core/usb/dcd.hpp).
    void check_masked() {
        if (irq_enabled) ++misuse;
    }
};

struct ControlResult {
    bool stalled = false;
    bool nak = false;  // the device never answered a stage the host waited for
    uint8_t data[512] = {};
    uint16_t len = 0;
    int in_packets = 0;
};

class FakeHost {
public:
    FakeHost(FakeDcd& dcd, uavarm::usb::UsbDevice& dev) : dcd_(dcd), dev_(dev) {}

    // false: events stay queued until the test calls run_task() (a busy main loop).
    bool auto_task = true;
    size_t run_task(size_t max_events = uavarm::usb::UsbDevice::kEventsPerTask) {
        return dev_.task(max_events);
    }

    void bus_reset() {
        dev_.events().bus_reset();
        service();
    }

    // SETUP stage only (the hardware ACKs it whatever the state; the driver NAKs both
    // directions of endpoint 0, which ends their stalls).
    void setup(const uint8_t* s8) {
        dcd_.out[0].stalled = false;
        dcd_.in[0].stalled = false;
        dcd_.out[0].armed = false;
        dcd_.in[0].in_pending = false;
        dev_.events().setup(s8);
        service();
    }

    // One OUT packet on an armed endpoint as the driver hands it on (endpoint 0's data and
    // status stages included); the caller has checked the endpoint.
    void packet_out(uint8_t ep, const uint8_t* data, uint16_t len) {
        FakeDcd::Ep& e = dcd_.out[ep & 7];
        e.armed = false;
        uint8_t* buf = dcd_.rx[ep & 7];
        if (len > 0 && data != nullptr) std::memcpy(buf, data, len);
        dev_.events().transfer_done(static_cast<uint8_t>(ep & 0x7F), buf, len);
        service();
    }
    // The host took the pending IN packet of ep.
    void packet_in_taken(uint8_t ep) {
        dcd_.in[ep & 7].in_pending = false;
        dev_.events().transfer_done(static_cast<uint8_t>(ep | 0x80), nullptr, 0);
        service();
    }

    // Status IN of a control write: true when the device sent the zero-length packet.
    bool status_in(ControlResult& r) {
        if (dcd_.in[0].stalled) {
            r.stalled = true;
            return false;
        }
        if (!dcd_.in[0].in_pending || dcd_.in[0].len != 0) {
            r.nak = !dcd_.in[0].in_pending;
            if (dcd_.in[0].in_pending) r.stalled = true;  // data where a ZLP was due
            return false;
        }
        packet_in_taken(0x80);
        return true;
    }

    // A whole control transfer, the way a host runs it.
    ControlResult control(const uint8_t* s8, const uint8_t* out_data = nullptr) {
        ControlResult r;
        const uint16_t w_length = static_cast<uint16_t>(s8[6] | (s8[7] << 8));
        const bool in = (s8[0] & 0x80) != 0;
        setup(s8);
        if (in && w_length > 0) {
            for (int guard = 0; guard < 64; ++guard) {
                if (dcd_.in[0].stalled) {
                    r.stalled = true;
                    return r;
                }
                if (!dcd_.in[0].in_pending) {
                    r.nak = true;
                    return r;
                }
                const uint16_t n = dcd_.in[0].len;
                if (r.len + n > sizeof(r.data)) {
                    r.stalled = true;
                    return r;
                }
                std::memcpy(r.data + r.len, dcd_.in[0].data, n);
                r.len = static_cast<uint16_t>(r.len + n);
                ++r.in_packets;
                packet_in_taken(0x80);
                if (n < 64 || r.len >= w_length) break;
            }
            // Status OUT (zero-length).
            if (dcd_.out[0].stalled) {
                r.stalled = true;
                return r;
            }
            if (!dcd_.out[0].armed) {
                r.nak = true;
                return r;
            }
            packet_out(0x00, nullptr, 0);
            return r;
        }
        if (!in && w_length > 0) {
            uint16_t sent = 0;
            for (int guard = 0; guard < 64 && sent < w_length; ++guard) {
                if (dcd_.out[0].stalled || dcd_.in[0].stalled) {
                    r.stalled = true;
                    return r;
                }
                if (!dcd_.out[0].armed) {
                    r.nak = true;
                    return r;
                }
                const uint16_t n = static_cast<uint16_t>(w_length - sent < 64 ? w_length - sent : 64);
                packet_out(0x00, out_data + sent, n);
                sent = static_cast<uint16_t>(sent + n);
            }
        }
        status_in(r);
        return r;
    }

    // Bulk OUT: false when the device NAKs (not armed) or stalls.
    bool bulk_out(uint8_t ep, const uint8_t* data, uint16_t len) {
        FakeDcd::Ep& e = dcd_.out[ep & 7];
        if (!e.open || e.stalled || !e.armed) return false;
        packet_out(ep, data, len);
        return true;
    }
    // Bulk IN: false on NAK; otherwise the packet (possibly empty) is returned.
    bool bulk_in(uint8_t ep, uint8_t* buf, uint16_t& len) {
        FakeDcd::Ep& e = dcd_.in[ep & 7];
        if (!e.open || e.stalled || !e.in_pending) return false;
        std::memcpy(buf, e.data, e.len);
        len = e.len;
        packet_in_taken(static_cast<uint8_t>(ep | 0x80));
        return true;
    }

private:
    void service() {
        if (auto_task) dev_.task();
    }

    FakeDcd& dcd_;
    uavarm::usb::UsbDevice& dev_;
};

}  // namespace fakes
