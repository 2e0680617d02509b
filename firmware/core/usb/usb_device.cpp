#include "core/usb/usb_device.hpp"

namespace uavarm::usb {

void UsbDevice::stop() {
    dcd_.connect(false);
    if (state_ == kConfigured) cls_.on_configured(false);
    state_ = kDetached;
}

size_t UsbDevice::task(size_t max_events) {
    size_t n = 0;
    DcdEvent e;
    for (; n < max_events && events_.pop(e); ++n) {
        dcd_.int_enable(false);
        handle(e);
        dcd_.int_enable(true);
    }
    return n;
}

void UsbDevice::handle(const DcdEvent& e) {
    switch (e.kind) {
        case DcdEvent::Kind::kBusReset:
            on_bus_reset();
            return;
        case DcdEvent::Kind::kSetup:
            on_setup(e.setup);
            return;
        case DcdEvent::Kind::kTransferDone:
            if ((e.ep_addr & 0x80u) != 0) {
                on_in_done(e.ep_addr);
            } else {
                on_out(e.ep_addr, e.data, e.len);
            }
            return;
        case DcdEvent::Kind::kSuspend:
            suspended_ = true;
            return;
        case DcdEvent::Kind::kResume:
            suspended_ = false;
            return;
    }
}

void UsbDevice::on_bus_reset() {
    const bool was_configured = state_ == kConfigured;
    state_ = kDefault;
    suspended_ = false;
    address_ = 0;
    pending_address_ = 0;
    configuration_ = 0;
    halt_bits_ = 0;
    stage_ = kIdle;
    dcd_.ep_close_all();
    dcd_.ep_open(0x00, EpType::kControl, kEp0Size);
    dcd_.ep_open(0x80, EpType::kControl, kEp0Size);
    dcd_.ep_receive(0x00);
    if (was_configured) cls_.on_configured(false);
    cls_.on_bus_reset();
}

void UsbDevice::stall_ep0() {
    ++stalled_requests_;
    stage_ = kIdle;
    dcd_.ep_stall(0x80, true);
    dcd_.ep_stall(0x00, true);
}

void UsbDevice::start_in(const uint8_t* data, uint16_t len) {
    const uint16_t n = len < setup_.w_length ? len : setup_.w_length;
    in_ptr_ = data;
    in_left_ = n;
    // A reply shorter than asked that ends on a packet boundary needs a zero-length packet,
    // or the host waits for more.
    in_zlp_ = n < setup_.w_length && (n % kEp0Size) == 0;
    stage_ = kDataIn;
    // The host may end the data stage early with the status OUT: accept it at any time.
    dcd_.ep_receive(0x00);
    send_in_chunk();
}

void UsbDevice::send_in_chunk() {
    const uint16_t n = in_left_ < kEp0Size ? in_left_ : kEp0Size;
    if (n == 0) in_zlp_ = false;
    dcd_.ep_write(0x80, in_ptr_, n);
    in_ptr_ = in_ptr_ == nullptr ? nullptr : in_ptr_ + n;
    in_left_ = static_cast<uint16_t>(in_left_ - n);
}

void UsbDevice::start_out_data() {
    out_expected_ = setup_.w_length;
    out_got_ = 0;
    stage_ = kDataOut;
    dcd_.ep_receive(0x00);
}

void UsbDevice::on_setup(const uint8_t* setup8) {
    ++setups_;
    setup_ = Setup::parse(setup8);
    stage_ = kIdle;
    class_request_ = false;
    // A SETUP ends any stall on endpoint 0 (the driver NAKed both directions when the packet
    // came; the core does not rely on it).
    dcd_.ep_stall(0x80, false);
    dcd_.ep_stall(0x00, false);

    if (setup_.type() == kTypeStandard) {
        if (!handle_standard(setup_)) stall_ep0();
        return;
    }
    if (setup_.type() == kTypeClass) {
        class_request_ = true;
        if (setup_.device_to_host()) {
            uint16_t n = 0;
            if (!cls_.on_request(setup_, ctrl_buf_, kCtrlBuf, n) || n > kCtrlBuf) {
                stall_ep0();
                return;
            }
            start_in(ctrl_buf_, n);
            return;
        }
        uint16_t unused = 0;
        if (setup_.w_length > kCtrlBuf || !cls_.on_request(setup_, nullptr, 0, unused)) {
            stall_ep0();
            return;
        }
        if (setup_.w_length > 0) {
            start_out_data();
        } else {
            send_status_in();
        }
        return;
    }
    stall_ep0();  // vendor and reserved types: not supported
}

void UsbDevice::on_out(uint8_t ep_addr, const uint8_t* data, uint16_t len) {
    if ((ep_addr & 0x7F) != 0) {
        if (state_ == kConfigured) cls_.on_out(ep_addr, data, len);
        return;
    }
    switch (stage_) {
        case kDataOut: {
            for (uint16_t i = 0; i < len && out_got_ < out_expected_; ++i)
                ctrl_buf_[out_got_++] = data[i];
            if (out_got_ < out_expected_ && len == kEp0Size) {
                dcd_.ep_receive(0x00);  // more data packets to come
                return;
            }
            // All data in (or the host sent a short packet: the stage ended early).
            if (!cls_.on_control_data(setup_, ctrl_buf_, out_got_)) {
                stall_ep0();
                return;
            }
            send_status_in();
            return;
        }
        case kDataIn:
        case kStatusOut:
            // Status stage of a control read (possibly early): the transfer is over.
            stage_ = kIdle;
            in_left_ = 0;
            in_zlp_ = false;
            dcd_.ep_receive(0x00);
            return;
        default:
            dcd_.ep_receive(0x00);
            return;
    }
}

void UsbDevice::on_in_done(uint8_t ep_addr) {
    if ((ep_addr & 0x7F) != 0) {
        if (state_ == kConfigured) cls_.on_in_done(ep_addr);
        return;
    }
    if (stage_ == kDataIn) {
        if (in_left_ > 0 || in_zlp_) {
            send_in_chunk();
        } else {
            stage_ = kStatusOut;  // endpoint 0 OUT is already armed for it
        }
        return;
    }
    if (stage_ == kStatusIn) {
        stage_ = kIdle;
        if (!class_request_ && setup_.b_request == kSetAddress) {
            // The address takes effect only after the status stage, as chapter 9 requires.
            address_ = pending_address_;
            dcd_.set_address(address_);
            if (state_ == kDefault && address_ != 0) state_ = kAddressed;
            else if (state_ == kAddressed && address_ == 0) state_ = kDefault;
        }
        if (class_request_) cls_.on_control_done(setup_);
        dcd_.ep_receive(0x00);
    }
}

bool UsbDevice::endpoint_exists(uint8_t ep_addr) const {
    if ((ep_addr & 0x7F) == 0) return true;
    const uint8_t* p = desc_.config;
    uint16_t off = 0;
    for (int guard = 0; guard < 64 && off + 2 <= desc_.config_len; ++guard) {
        const uint8_t len = p[off];
        if (len < 2) return false;
        if (p[off + 1] == kDescEndpoint && off + 2 < desc_.config_len && p[off + 2] == ep_addr)
            return true;
        off = static_cast<uint16_t>(off + len);
    }
    return false;
}

uint8_t UsbDevice::interface_count() const {
    return desc_.config_len >= 5 ? desc_.config[4] : 0;
}

bool UsbDevice::halted(uint8_t ep_addr) const {
    const unsigned bit = (ep_addr & 0x0Fu) + ((ep_addr & 0x80u) ? 8u : 0u);
    return (halt_bits_ >> bit) & 1u;
}

void UsbDevice::set_halted(uint8_t ep_addr, bool on) {
    const unsigned bit = (ep_addr & 0x0Fu) + ((ep_addr & 0x80u) ? 8u : 0u);
    if (on) {
        halt_bits_ = static_cast<uint16_t>(halt_bits_ | (1u << bit));
    } else {
        halt_bits_ = static_cast<uint16_t>(halt_bits_ & ~(1u << bit));
    }
}

void UsbDevice::apply_configuration(uint8_t value) {
    if (configuration_ == value) {
        // Re-selecting the same configuration resets the endpoints' toggles and halts.
        if (value != 0) {
            cls_.on_configured(false);
            cls_.on_configured(true);
        }
        halt_bits_ = 0;
        return;
    }
    if (configuration_ != 0) {
        cls_.on_configured(false);
        dcd_.ep_close_all();
    }
    configuration_ = value;
    halt_bits_ = 0;
    if (value != 0) {
        state_ = kConfigured;
        cls_.on_configured(true);
    } else {
        state_ = kAddressed;
    }
}

bool UsbDevice::handle_get_descriptor(const Setup& s) {
    const uint8_t type = static_cast<uint8_t>(s.w_value >> 8);
    const uint8_t index = static_cast<uint8_t>(s.w_value & 0xFF);
    switch (type) {
        case kDescDevice:
            if (index != 0) return false;
            start_in(desc_.device, static_cast<uint16_t>(desc_.device[0]));
            return true;
        case kDescConfiguration:
            if (index != 0) return false;
            start_in(desc_.config, desc_.config_len);
            return true;
        case kDescString: {
            const uint16_t n = build_string_descriptor(desc_, index, ctrl_buf_, kCtrlBuf);
            if (n == 0) return false;
            start_in(ctrl_buf_, n);
            return true;
        }
        default:
            // Device qualifier / other speed: a full-speed-only device answers with STALL.
            return false;
    }
}

bool UsbDevice::reply(const uint8_t* data, uint16_t len) {
    for (uint16_t i = 0; i < len && i < kCtrlBuf; ++i) ctrl_buf_[i] = data[i];
    start_in(ctrl_buf_, len);
    return true;
}

bool UsbDevice::handle_standard(const Setup& s) {
    switch (s.recipient()) {
        case kRecipientDevice: return device_request(s);
        case kRecipientInterface: return interface_request(s);
        case kRecipientEndpoint: return endpoint_request(s);
        default: return false;
    }
}

bool UsbDevice::device_request(const Setup& s) {
    const bool in = s.device_to_host();
    switch (s.b_request) {
        case kGetDescriptor:
            return in && handle_get_descriptor(s);
        case kSetAddress:
            return set_address(s);
        case kGetConfiguration: {
            if (!in || s.w_length != 1 || state_ == kDefault) return false;
            const uint8_t value[1] = {configuration_};
            return reply(value, 1);
        }
        case kSetConfiguration:
            return set_configuration(s);
        case kGetStatus: {
            if (!in || s.w_length != 2 || s.w_value != 0) return false;
            const uint8_t status[2] = {0, 0};  // bus powered, no remote wake-up
            return reply(status, 2);
        }
        case kClearFeature:
        case kSetFeature:
            // Remote wake-up is not offered (bmAttributes bit 5 clear): refuse it.
            return false;
        default:
            return false;  // SET_DESCRIPTOR and the rest
    }
}

bool UsbDevice::set_address(const Setup& s) {
    if (s.device_to_host() || s.w_value > 127 || s.w_index != 0 || s.w_length != 0 ||
        state_ == kConfigured)
        return false;
    pending_address_ = static_cast<uint8_t>(s.w_value);  // applied after the status stage
    send_status_in();
    return true;
}

bool UsbDevice::set_configuration(const Setup& s) {
    if (s.device_to_host() || s.w_length != 0 || state_ == kDefault) return false;
    if (s.w_value > 1) return false;
    apply_configuration(static_cast<uint8_t>(s.w_value));
    send_status_in();
    return true;
}

bool UsbDevice::interface_request(const Setup& s) {
    if (state_ != kConfigured || (s.w_index & 0xFF) >= interface_count()) return false;
    const bool in = s.device_to_host();
    switch (s.b_request) {
        case kGetStatus: {
            if (!in || s.w_length != 2) return false;
            const uint8_t status[2] = {0, 0};
            return reply(status, 2);
        }
        case kGetInterface: {
            if (!in || s.w_length != 1) return false;
            const uint8_t alternate[1] = {0};  // only alternate setting 0 exists
            return reply(alternate, 1);
        }
        case kSetInterface:
            if (in || s.w_value != 0) return false;
            send_status_in();
            return true;
        default:
            return false;
    }
}

bool UsbDevice::endpoint_request(const Setup& s) {
    const uint8_t ep = static_cast<uint8_t>(s.w_index & 0xFF);
    if (!endpoint_exists(ep)) return false;
    if ((ep & 0x7F) != 0 && state_ != kConfigured) return false;
    switch (s.b_request) {
        case kGetStatus: {
            if (!s.device_to_host() || s.w_length != 2) return false;
            const uint8_t status[2] = {static_cast<uint8_t>(halted(ep) ? 1 : 0), 0};
            return reply(status, 2);
        }
        case kClearFeature:
        case kSetFeature:
            return endpoint_halt(s, ep, s.b_request == kSetFeature);
        default:
            return false;  // SYNCH_FRAME: no isochronous endpoints
    }
}

bool UsbDevice::endpoint_halt(const Setup& s, uint8_t ep, bool set) {
    if (s.device_to_host() || s.w_value != kFeatureEndpointHalt || s.w_length != 0) return false;
    if ((ep & 0x7F) != 0) {
        set_halted(ep, set);
        dcd_.ep_stall(ep, set);
        if (!set) cls_.on_halt_cleared(ep);
    }
    send_status_in();
    return true;
}

}  // namespace uavarm::usb
