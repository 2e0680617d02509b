// Portable USB device core: endpoint-0 control transfers, the chapter 9 standard requests,
// and dispatch of class requests and data endpoints to one class driver (cdc_acm).
// Runs in the main loop: the driver's interrupt queues events (events()), task() handles
// them, a bounded number per call, with the driver's interrupt masked while each is handled.
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/usb/dcd.hpp"
#include "core/usb/descriptors.hpp"
#include "core/usb/usb_defs.hpp"

namespace uavarm::usb {

class UsbClass {
public:
    virtual void on_bus_reset() = 0;
    // SET_CONFIGURATION(1) (true) or (0) / bus reset (false); the class opens its endpoints.
    virtual void on_configured(bool configured) = 0;
    // A class request addressed to the class. Device-to-host: write the reply into reply
    // (reply_max bytes) and set reply_len. Host-to-device with data: return true to accept
    // the data stage, which arrives in on_control_data. False stalls the request.
    virtual bool on_request(const Setup& s, uint8_t* reply, uint16_t reply_max,
                            uint16_t& reply_len) = 0;
    virtual bool on_control_data(const Setup& s, const uint8_t* data, uint16_t len) = 0;
    // The status stage of a class request completed (the host saw success).
    virtual void on_control_done(const Setup& s) = 0;
    virtual void on_out(uint8_t ep_addr, const uint8_t* data, uint16_t len) = 0;
    virtual void on_in_done(uint8_t ep_addr) = 0;
    // CLEAR_FEATURE(ENDPOINT_HALT) on one of the class's endpoints: data toggle is reset and
    // the endpoint NAKs; the class re-arms or restarts it.
    virtual void on_halt_cleared(uint8_t ep_addr) = 0;

protected:
    ~UsbClass() = default;
};

class UsbDevice final {
public:
    enum State : uint8_t { kDetached = 0, kDefault = 1, kAddressed = 2, kConfigured = 3 };
    static constexpr uint16_t kCtrlBuf = 128;
    // Events handled per task() call at most: one queue's worth.
    static constexpr size_t kEventsPerTask = DcdEventQueue::kCapacity;

    UsbDevice(Dcd& dcd, const Descriptors& desc, UsbClass& cls)
        : dcd_(dcd), desc_(desc), cls_(cls) {}

    void start() { dcd_.connect(true); }
    void stop();

    // Where the driver's interrupt puts what happened on the bus.
    DcdEventQueue& events() { return events_; }
    // Main loop: handles up to max_events queued events in order; returns how many.
    size_t task(size_t max_events = kEventsPerTask);
    bool events_pending() const { return !events_.empty(); }
    uint32_t event_overflows() const { return events_.overflows(); }

    State state() const { return state_; }
    bool configured() const { return state_ == kConfigured; }
    bool suspended() const { return suspended_; }
    uint8_t address() const { return address_; }
    uint32_t setups() const { return setups_; }
    uint32_t stalled_requests() const { return stalled_requests_; }

private:
    enum Stage : uint8_t { kIdle, kDataIn, kDataOut, kStatusIn, kStatusOut };

    void handle(const DcdEvent& e);
    void on_bus_reset();
    void on_setup(const uint8_t* setup8);
    void on_out(uint8_t ep_addr, const uint8_t* data, uint16_t len);
    void on_in_done(uint8_t ep_addr);

    void stall_ep0();
    void start_in(const uint8_t* data, uint16_t len);
    void send_in_chunk();
    void start_out_data();
    void send_status_in() { stage_ = kStatusIn; dcd_.ep_write(0x80, nullptr, 0); }

    // Chapter 9 standard requests, by recipient; false stalls the request.
    bool handle_standard(const Setup& s);
    bool device_request(const Setup& s);
    bool interface_request(const Setup& s);
    bool endpoint_request(const Setup& s);
    bool handle_get_descriptor(const Setup& s);
    bool set_address(const Setup& s);
    bool set_configuration(const Setup& s);
    bool endpoint_halt(const Setup& s, uint8_t ep_addr, bool set);
    // A short device-to-host reply (copied to the control buffer) as the data stage.
    bool reply(const uint8_t* data, uint16_t len);
    bool endpoint_exists(uint8_t ep_addr) const;
    uint8_t interface_count() const;
    bool halted(uint8_t ep_addr) const;
    void set_halted(uint8_t ep_addr, bool on);
    void apply_configuration(uint8_t value);

    Dcd& dcd_;
    Descriptors desc_;
    UsbClass& cls_;
    DcdEventQueue events_;

    State state_ = kDetached;
    bool suspended_ = false;
    uint8_t address_ = 0;
    uint8_t pending_address_ = 0;
    uint8_t configuration_ = 0;
    uint16_t halt_bits_ = 0;  // bit n: OUT ep n, bit 8 + n: IN ep n

    Setup setup_;
    Stage stage_ = kIdle;
    bool class_request_ = false;
    const uint8_t* in_ptr_ = nullptr;
    uint16_t in_left_ = 0;
    bool in_zlp_ = false;
    uint16_t out_expected_ = 0;
    uint16_t out_got_ = 0;
    uint8_t ctrl_buf_[kCtrlBuf] = {};

    uint32_t setups_ = 0;
    uint32_t stalled_requests_ = 0;
};

}  // namespace uavarm::usb
