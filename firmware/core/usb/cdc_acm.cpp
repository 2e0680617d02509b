#include "core/usb/cdc_acm.hpp"

#include "core/usb/descriptors.hpp"

namespace uavarm::usb {

// ---------------------------------------------------------------- main loop side

size_t CdcAcm::read(uint8_t* buf, size_t max) {
    const size_t n = rx_.pop(buf, max);
    if (!out_armed_ && configured_ && rx_.space() >= kBulkSize) {
        dcd_.int_enable(false);
        arm_out_if_room();
        dcd_.int_enable(true);
    }
    return n;
}

size_t CdcAcm::write(const uint8_t* data, size_t len) {
    if (!connected() || data == nullptr) return 0;
    const size_t n = tx_.push(data, len);
    if (n > 0 && !in_busy_) {
        dcd_.int_enable(false);
        if (configured_ && !in_busy_) send_next_in();
        dcd_.int_enable(true);
    }
    return n;
}

size_t CdcAcm::write_space() const { return connected() ? tx_.space() : 0; }

bool CdcAcm::connected() const { return configured_ && dtr(); }

// ---------------------------------------------------------------- device side (UsbDevice::task)

void CdcAcm::arm_out_if_room() {
    if (configured_ && !out_armed_ && rx_.space() >= kBulkSize) {
        out_armed_ = true;
        dcd_.ep_receive(kEpDataOut);
    }
}

void CdcAcm::send_next_in() {
    const uint16_t n = static_cast<uint16_t>(tx_.pop(in_pkt_, kBulkSize));
    if (n == 0) {
        in_busy_ = false;
        return;
    }
    in_busy_ = true;
    last_in_len_ = n;
    dcd_.ep_write(kEpDataIn, in_pkt_, n);
}

void CdcAcm::request_bootloader() {
    if (bootloader_requested_) return;
    bootloader_requested_ = true;
    if (hook_ != nullptr) hook_(hook_ctx_);
}

void CdcAcm::on_bus_reset() {
    line_state_ = 0;
    line_state_seen_ = false;
    pending_1200_ = false;
}

void CdcAcm::on_configured(bool configured) {
    if (!configured) {
        configured_ = false;
        out_armed_ = false;
        in_busy_ = false;
        line_state_ = 0;
        return;
    }
    dcd_.ep_open(kEpNotify, EpType::kInterrupt, kNotifySize);
    dcd_.ep_open(kEpDataOut, EpType::kBulk, kBulkSize);
    dcd_.ep_open(kEpDataIn, EpType::kBulk, kBulkSize);
    configured_ = true;
    out_armed_ = false;
    in_busy_ = false;
    last_in_len_ = 0;
    tx_.discard();  // nothing queued before configuration is meant for this host
    arm_out_if_room();
}

bool CdcAcm::on_request(const Setup& s, uint8_t* reply, uint16_t reply_max,
                        uint16_t& reply_len) {
    if (s.recipient() != kRecipientInterface || s.w_index != kIfComm) return false;
    switch (s.b_request) {
        case kCdcGetLineCoding:
            if (!s.device_to_host() || reply_max < 7) return false;
            reply[0] = static_cast<uint8_t>(coding_.rate_bps);
            reply[1] = static_cast<uint8_t>(coding_.rate_bps >> 8);
            reply[2] = static_cast<uint8_t>(coding_.rate_bps >> 16);
            reply[3] = static_cast<uint8_t>(coding_.rate_bps >> 24);
            reply[4] = coding_.stop_bits;
            reply[5] = coding_.parity;
            reply[6] = coding_.data_bits;
            reply_len = 7;
            return true;
        case kCdcSetLineCoding:
            return !s.device_to_host() && s.w_length == 7;
        case kCdcSetControlLineState: {
            if (s.device_to_host() || s.w_length != 0) return false;
            const bool was_dtr = dtr();
            line_state_ = static_cast<uint16_t>(s.w_value & 0x3u);
            line_state_seen_ = true;
            // A new terminal session: telemetry queued for nobody is stale, drop it.
            if (!was_dtr && dtr()) tx_.discard();
            return true;
        }
        case kCdcSendBreak:
            return !s.device_to_host() && s.w_length == 0;
        default:
            return false;
    }
}

bool CdcAcm::on_control_data(const Setup& s, const uint8_t* data, uint16_t len) {
    if (s.b_request != kCdcSetLineCoding || len != 7) return false;
    LineCoding c;
    c.rate_bps = static_cast<uint32_t>(data[0]) | (static_cast<uint32_t>(data[1]) << 8) |
                 (static_cast<uint32_t>(data[2]) << 16) | (static_cast<uint32_t>(data[3]) << 24);
    c.stop_bits = data[4];
    c.parity = data[5];
    c.data_bits = data[6];
    coding_ = c;
    pending_1200_ = c.rate_bps == kBootloaderBaud;
    return true;
}

void CdcAcm::on_control_done(const Setup& s) {
    if (s.b_request == kCdcSetLineCoding && pending_1200_) {
        pending_1200_ = false;
        request_bootloader();
    }
}

void CdcAcm::on_out(uint8_t ep_addr, const uint8_t* data, uint16_t len) {
    if (ep_addr != kEpDataOut) return;
    out_armed_ = false;
    if (line_state_seen_ && len >= 4 && data[0] == 'C' && data[1] == 'M' && data[2] == '9') {
        request_bootloader();
        arm_out_if_room();
        return;
    }
    const size_t n = rx_.push(data, len);
    // Cannot happen while the endpoint is armed only with room for a packet; counted anyway.
    rx_dropped_ += static_cast<uint32_t>(len - n);
    arm_out_if_room();
}

void CdcAcm::on_in_done(uint8_t ep_addr) {
    if (ep_addr != kEpDataIn) return;
    if (!tx_.empty()) {
        send_next_in();
        return;
    }
    if (last_in_len_ == kBulkSize) {
        // The transfer ended on a packet boundary: a zero-length packet tells the host.
        last_in_len_ = 0;
        dcd_.ep_write(kEpDataIn, nullptr, 0);
        return;
    }
    in_busy_ = false;
}

void CdcAcm::on_halt_cleared(uint8_t ep_addr) {
    if (ep_addr == kEpDataOut) {
        out_armed_ = false;
        arm_out_if_room();
    } else if (ep_addr == kEpDataIn) {
        // Whatever packet was pending is gone with the halt; continue with the queue.
        last_in_len_ = 0;
        send_next_in();
    }
}

}  // namespace uavarm::usb
