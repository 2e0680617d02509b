// Seam: the half-duplex Dynamixel TTL bus.
// The implementation owns the direction control: it drives the line for the whole
// packet and returns to receive only after the last stop bit (USART TC on the STM32).
#pragma once
#include <cstddef>
#include <cstdint>

namespace uavarm::hal {

class ServoBus {
public:
    // Starts transmitting one whole packet (copied). Returns false if a transmission is
    // still in progress or the packet is larger than the driver's buffer.
    virtual bool transmit(const uint8_t* data, size_t len) = 0;
    // True until the last byte has left the wire and the bus is back in receive mode.
    virtual bool transmitting() const = 0;
    // Copies up to max bytes received since the last call into buf; non-blocking.
    virtual size_t receive(uint8_t* buf, size_t max) = 0;
    // Drops whatever was received and not yet read (before sending a new instruction).
    virtual void flush_input() = 0;
    // Bytes lost because the receive ring overflowed, since boot.
    virtual uint32_t overruns() const = 0;
    // Time the far side may add to a transaction's replies beyond the wire and the servos'
    // return delay: 0 on a real bus; on a pty to a simulator process, its scheduling latency.
    virtual uint32_t reply_latency_us() const { return 0; }

protected:
    ~ServoBus() = default;
};

}  // namespace uavarm::hal
