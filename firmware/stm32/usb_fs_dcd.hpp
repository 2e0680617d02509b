// Thin STM32F103 USB FS device driver behind usb::Dcd. Packet memory: buffer table at 0,
// then a fixed 64-byte receive and 64-byte transmit buffer for each endpoint number 0-2
// (64 + 3 x 128 = 448 of the 512 bytes; layout in core/usb/fsdev.hpp). Endpoint register n
// serves endpoint number n. D+ pull-up through PC13 (low = connected).
// The interrupt handler only clears the hardware's flags, copies a received packet out of
// packet memory and queues the event (core/usb/dcd.hpp); the main loop does the rest.
#pragma once
#include <cstdint>

#include "core/usb/dcd.hpp"
#include "core/usb/fsdev.hpp"

namespace uavarm::stm32 {

class UsbFsDcd final : public usb::Dcd {
public:
    // Clocks and powers the peripheral (PLL must already give 48 MHz); the pull-up stays off.
    void init(usb::DcdEventQueue* events);
    // PC13 as output, high (disconnected): call first thing at boot.
    static void pullup_pin_init();

    void connect(bool on) override;
    void set_address(uint8_t address) override;
    void ep_open(uint8_t ep_addr, usb::EpType type, uint16_t max_packet) override;
    void ep_close_all() override;
    void ep_write(uint8_t ep_addr, const uint8_t* data, uint16_t len) override;
    void ep_receive(uint8_t ep_addr) override;
    void ep_stall(uint8_t ep_addr, bool stall) override;
    void int_enable(bool on) override;

    void on_irq();  // USB_LP_CAN1_RX0

private:
    void on_ctr_rx(unsigned n, uint16_t epr_value);  // a packet received on register n

    usb::DcdEventQueue* events_ = nullptr;
    // The last OUT packet of each endpoint, until the core re-arms it (ep_receive).
    uint8_t rx_buf_[usb::fsdev::kEndpoints][64] = {};
};

}  // namespace uavarm::stm32
