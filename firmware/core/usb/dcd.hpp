// The device-controller-driver interface (in the spirit of TinyUSB's dcd.h): the only thing
// the portable device core (usb_device, cdc_acm) knows about the hardware. A driver
// implements Dcd; its interrupt handler only records what happened, as DcdEvents pushed into
// the device's DcdEventQueue, and the main loop hands them to the core (UsbDevice::task(),
// TinyUSB's tud_task()). Work is per packet.
//
// Rules a driver follows:
//   - ep_write() queues one IN packet (<= max packet, may be 0 bytes) and makes it VALID;
//     a transfer-complete event on the IN address reports that the host took it.
//   - an OUT endpoint accepts one packet per ep_receive(); the interrupt copies it into the
//     driver's buffer for that endpoint and queues a transfer-complete event with its length
//     and that buffer. The endpoint NAKs until the next ep_receive(), which the core calls
//     only after it has used the data: that is the bulk OUT flow control, and why one buffer
//     per endpoint is enough.
//   - a SETUP is always accepted on endpoint 0 (even when stalled); the interrupt sets both
//     directions of endpoint 0 to NAK (a new request ends a stall) and queues the 8 bytes in
//     the event itself (a SETUP can arrive while an OUT packet of endpoint 0 waits).
//   - set_address() is called by the core after the status stage of SET_ADDRESS.
//   - the core calls the driver only from the main loop, with the driver's interrupt masked
//     (int_enable(false)), so an endpoint register update never interleaves with the
//     interrupt's.
#pragma once
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "core/board/spsc_ring.hpp"

namespace uavarm::usb {

enum class EpType : uint8_t { kControl = 0, kIsochronous = 1, kBulk = 2, kInterrupt = 3 };

class Dcd {
public:
    virtual void connect(bool on) = 0;  // D+ pull-up
    virtual void set_address(uint8_t address) = 0;
    virtual void ep_open(uint8_t ep_addr, EpType type, uint16_t max_packet) = 0;
    virtual void ep_close_all() = 0;  // every endpoint except 0
    virtual void ep_write(uint8_t ep_addr, const uint8_t* data, uint16_t len) = 0;
    virtual void ep_receive(uint8_t ep_addr) = 0;
    // Stall or un-stall; un-stalling resets the data toggle (CLEAR_FEATURE(ENDPOINT_HALT)).
    virtual void ep_stall(uint8_t ep_addr, bool stall) = 0;
    // Masks the driver's interrupt: the core's critical sections from the main loop.
    virtual void int_enable(bool on) = 0;

protected:
    ~Dcd() = default;
};

struct DcdEvent {
    enum class Kind : uint8_t { kBusReset, kSetup, kTransferDone, kSuspend, kResume };
    Kind kind = Kind::kBusReset;
    uint8_t ep_addr = 0;            // kTransferDone: the endpoint (bit 7 set: IN)
    uint16_t len = 0;               // kTransferDone on OUT: bytes received
    const uint8_t* data = nullptr;  // kTransferDone on OUT: the packet, in the driver's buffer
    uint8_t setup[8] = {};          // kSetup: the request
};

// Fixed-size event queue from the driver's interrupt (the producer) to the main loop (the
// consumer). Why 16: the core re-arms an endpoint only from the main loop, so at most one
// transfer-complete per endpoint and direction (6 on the 3 endpoints) can wait, plus a
// SETUP, a bus reset and a suspend/resume pair; the rest is margin. A full queue drops the
// new event and counts it (overflows()): nothing is lost silently.
class DcdEventQueue {
public:
    static constexpr size_t kCapacity = 16;

    // Interrupt side.
    void bus_reset() { push(DcdEvent{}); }
    void setup(const uint8_t* setup8) {
        DcdEvent e;
        e.kind = DcdEvent::Kind::kSetup;
        for (int i = 0; i < 8; ++i) e.setup[i] = setup8[i];
        push(e);
    }
    // An OUT packet in data (len bytes), or an IN packet taken by the host (no data).
    void transfer_done(uint8_t ep_addr, const uint8_t* data, uint16_t len) {
        DcdEvent e;
        e.kind = DcdEvent::Kind::kTransferDone;
        e.ep_addr = ep_addr;
        e.data = data;
        e.len = len;
        push(e);
    }
    void suspend() {
        DcdEvent e;
        e.kind = DcdEvent::Kind::kSuspend;
        push(e);
    }
    void resume() {
        DcdEvent e;
        e.kind = DcdEvent::Kind::kResume;
        push(e);
    }

    // Main loop side.
    bool pop(DcdEvent& e) { return q_.pop(e); }
    bool empty() const { return q_.empty(); }
    size_t size() const { return q_.size(); }
    // Events dropped because the queue was full.
    uint32_t overflows() const { return overflows_.load(std::memory_order_relaxed); }

private:
    void push(const DcdEvent& e) {
        if (!q_.push(e))
            overflows_.store(overflows_.load(std::memory_order_relaxed) + 1,
                             std::memory_order_relaxed);  // the producer is the only writer
    }

    board::SpscQueue<DcdEvent, kCapacity> q_;
    std::atomic<uint32_t> overflows_{0};
};

}  // namespace uavarm::usb
