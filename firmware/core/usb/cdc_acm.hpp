// CDC-ACM class driver and the hal::HostLink seam on top of it.
//
// Data: bulk OUT packets go into a receive ring; the OUT endpoint is re-armed only while the
// ring has room for a whole packet, so a slow reader makes the host wait (NAK) instead of
// losing bytes. write() queues into a transmit ring that the IN endpoint drains packet by
// packet, ending a transfer that fills its last packet with a zero-length packet.
//
// Bootloader requests (the ROBOTIS convention, so the stock loader and `uavarm flash` can
// re-flash without the button): after any SET_CONTROL_LINE_STATE, an OUT packet of >= 4 bytes
// starting with "CM9" (it is swallowed, not delivered), or SET_LINE_CODING to 1200 baud
// (acted on after its status stage). The class only signals; the board does the reset.
#pragma once
#include <cstdint>

#include "core/board/spsc_ring.hpp"
#include "core/usb/dcd.hpp"
#include "core/usb/usb_device.hpp"
#include "hal/host_link.hpp"

namespace uavarm::usb {

// CDC class requests.
enum CdcRequest : uint8_t {
    kCdcSetLineCoding = 0x20,
    kCdcGetLineCoding = 0x21,
    kCdcSetControlLineState = 0x22,
    kCdcSendBreak = 0x23,
};

struct LineCoding {
    uint32_t rate_bps = 115200;
    uint8_t stop_bits = 0;  // 0 = 1, 1 = 1.5, 2 = 2
    uint8_t parity = 0;     // 0 none, 1 odd, 2 even, 3 mark, 4 space
    uint8_t data_bits = 8;
};

class CdcAcm final : public UsbClass, public hal::HostLink {
public:
    static constexpr size_t kRxRing = 512;
    static constexpr size_t kTxRing = 1024;
    static constexpr uint32_t kBootloaderBaud = 1200;
    using BootloaderHook = void (*)(void* ctx);

    explicit CdcAcm(Dcd& dcd) : dcd_(dcd) {}

    // Called once, from the main loop (the device's event handling), when the host asks for
    // the bootloader.
    void set_bootloader_hook(BootloaderHook hook, void* ctx) {
        hook_ = hook;
        hook_ctx_ = ctx;
    }

    // hal::HostLink (main loop; masks the driver's interrupt around its endpoint calls)
    size_t read(uint8_t* buf, size_t max) override;
    size_t write(const uint8_t* data, size_t len) override;
    size_t write_space() const override;
    bool connected() const override;

    // UsbClass (main loop, from UsbDevice::task() with the driver's interrupt masked)
    void on_bus_reset() override;
    void on_configured(bool configured) override;
    bool on_request(const Setup& s, uint8_t* reply, uint16_t reply_max,
                    uint16_t& reply_len) override;
    bool on_control_data(const Setup& s, const uint8_t* data, uint16_t len) override;
    void on_control_done(const Setup& s) override;
    void on_out(uint8_t ep_addr, const uint8_t* data, uint16_t len) override;
    void on_in_done(uint8_t ep_addr) override;
    void on_halt_cleared(uint8_t ep_addr) override;

    // State, for the board and for STATUS.
    bool configured() const { return configured_; }
    bool dtr() const { return (line_state_ & 1u) != 0; }
    bool rts() const { return (line_state_ & 2u) != 0; }
    LineCoding line_coding() const { return coding_; }
    bool bootloader_requested() const { return bootloader_requested_; }
    size_t rx_available() const { return rx_.size(); }
    uint32_t rx_dropped() const { return rx_dropped_; }

private:
    void arm_out_if_room();     // with the driver's interrupt masked
    void send_next_in();        // same
    void request_bootloader();

    Dcd& dcd_;
    board::SpscRing<kRxRing> rx_;  // producer: on_out(), consumer: read()
    board::SpscRing<kTxRing> tx_;  // producer: write(), consumer: the IN endpoint
    uint8_t in_pkt_[64] = {};

    volatile bool configured_ = false;
    volatile bool out_armed_ = false;
    volatile bool in_busy_ = false;
    uint16_t last_in_len_ = 0;
    volatile uint16_t line_state_ = 0;
    bool line_state_seen_ = false;
    bool pending_1200_ = false;
    LineCoding coding_;
    volatile bool bootloader_requested_ = false;
    BootloaderHook hook_ = nullptr;
    void* hook_ctx_ = nullptr;
    uint32_t rx_dropped_ = 0;
};

}  // namespace uavarm::usb
