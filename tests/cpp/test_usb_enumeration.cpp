// The USB device core against a recorded Linux enumeration of a CDC-ACM device: every
// request below is the byte-exact SETUP the kernel sent (usbmon), every reply is checked
// byte for byte against the descriptor layout of the USB 2.0 and CDC 1.10 specifications.
#include <cstring>

#include "fakes/usb_fixture.hpp"
#include "testing.hpp"

using fakes::ControlResult;
using fakes::UsbRig;

namespace {

const uint8_t kExpectedDevice[18] = {0x12, 0x01, 0x00, 0x02, 0x02, 0x00, 0x00, 0x40, 0xF1,
                                     0xFF, 0x48, 0xFF, 0x00, 0x01, 0x01, 0x02, 0x03, 0x01};

const uint8_t kExpectedConfig[67] = {
    0x09, 0x02, 0x43, 0x00, 0x02, 0x01, 0x00, 0x80, 0x32,  // configuration
    0x09, 0x04, 0x00, 0x00, 0x01, 0x02, 0x02, 0x00, 0x00,  // interface 0: CDC ACM
    0x05, 0x24, 0x00, 0x10, 0x01,                          // header 1.10
    0x05, 0x24, 0x01, 0x00, 0x01,                          // call management
    0x04, 0x24, 0x02, 0x02,                                // ACM capabilities
    0x05, 0x24, 0x06, 0x00, 0x01,                          // union 0 -> 1
    0x07, 0x05, 0x82, 0x03, 0x08, 0x00, 0xFF,              // notification IN
    0x09, 0x04, 0x01, 0x00, 0x02, 0x0A, 0x00, 0x00, 0x00,  // interface 1: data
    0x07, 0x05, 0x01, 0x02, 0x40, 0x00, 0x00,              // bulk OUT 64
    0x07, 0x05, 0x81, 0x02, 0x40, 0x00, 0x00,              // bulk IN 64
};

bool same(const ControlResult& r, const uint8_t* expected, uint16_t len) {
    return !r.stalled && !r.nak && r.len == len && std::memcmp(r.data, expected, len) == 0;
}

// Recorded SETUP packets (bmRequestType, bRequest, wValue, wIndex, wLength).
const uint8_t kGetDevice64[8] = {0x80, 0x06, 0x00, 0x01, 0x00, 0x00, 0x40, 0x00};
const uint8_t kSetAddress5[8] = {0x00, 0x05, 0x05, 0x00, 0x00, 0x00, 0x00, 0x00};
const uint8_t kGetDevice18[8] = {0x80, 0x06, 0x00, 0x01, 0x00, 0x00, 0x12, 0x00};
const uint8_t kGetConfig9[8] = {0x80, 0x06, 0x00, 0x02, 0x00, 0x00, 0x09, 0x00};
const uint8_t kGetConfig67[8] = {0x80, 0x06, 0x00, 0x02, 0x00, 0x00, 0x43, 0x00};
const uint8_t kGetString0[8] = {0x80, 0x06, 0x00, 0x03, 0x00, 0x00, 0xFF, 0x00};
const uint8_t kGetString2[8] = {0x80, 0x06, 0x02, 0x03, 0x09, 0x04, 0xFF, 0x00};
const uint8_t kGetString1[8] = {0x80, 0x06, 0x01, 0x03, 0x09, 0x04, 0xFF, 0x00};
const uint8_t kGetString3[8] = {0x80, 0x06, 0x03, 0x03, 0x09, 0x04, 0xFF, 0x00};
const uint8_t kSetConfig1[8] = {0x00, 0x09, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00};
const uint8_t kSetLineState3[8] = {0x21, 0x22, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00};
const uint8_t kSetLineCoding[8] = {0x21, 0x20, 0x00, 0x00, 0x00, 0x00, 0x07, 0x00};
const uint8_t kLineCoding9600[7] = {0x80, 0x25, 0x00, 0x00, 0x00, 0x00, 0x08};
const uint8_t kGetLineCoding[8] = {0xA1, 0x21, 0x00, 0x00, 0x00, 0x00, 0x07, 0x00};

}  // namespace

TEST_CASE("usb enumeration: recorded Linux sequence, every reply checked") {
    UsbRig rig;
    CHECK(rig.dcd.pulled_up);
    rig.host.bus_reset();
    CHECK(rig.dev.state() == uavarm::usb::UsbDevice::kDefault);
    CHECK(rig.dcd.out[0].armed);

    // Linux first asks 64 bytes of the device descriptor at address 0: 18 come, one packet.
    ControlResult r = rig.host.control(kGetDevice64);
    CHECK(same(r, kExpectedDevice, 18));
    CHECK(r.in_packets == 1);
    rig.host.bus_reset();

    // SET_ADDRESS: the address must not change before the status stage is done.
    rig.host.setup(kSetAddress5);
    CHECK(rig.dcd.set_address_calls == 0);
    ControlResult st;
    CHECK(rig.host.status_in(st));
    CHECK(rig.dcd.set_address_calls == 1);
    CHECK(rig.dcd.address == 5);
    CHECK(rig.dev.state() == uavarm::usb::UsbDevice::kAddressed);

    r = rig.host.control(kGetDevice18);
    CHECK(same(r, kExpectedDevice, 18));

    r = rig.host.control(kGetConfig9);
    CHECK(same(r, kExpectedConfig, 9));

    // The whole configuration: 64 + 3 bytes, two packets; wLength reached, so no ZLP.
    r = rig.host.control(kGetConfig67);
    CHECK(same(r, kExpectedConfig, 67));
    CHECK(r.in_packets == 2);

    const uint8_t lang[4] = {0x04, 0x03, 0x09, 0x04};
    r = rig.host.control(kGetString0);
    CHECK(same(r, lang, 4));

    const uint8_t product[30] = {30,  0x03, 'O', 0, 'p', 0, 'e', 0, 'n', 0, 'C', 0, 'M', 0, '9', 0,
                                 '.', 0,    '0', 0, '4', 0, ' ', 0, 'a', 0, 'r', 0, 'm', 0};
    r = rig.host.control(kGetString2);
    CHECK(same(r, product, 30));

    const uint8_t maker[14] = {14, 0x03, 'u', 0, 'a', 0, 'v', 0, 'a', 0, 'r', 0, 'm', 0};
    r = rig.host.control(kGetString1);
    CHECK(same(r, maker, 14));

    const uint8_t serial[18] = {18,  0x03, '0', 0, '1', 0, '2', 0, '3', 0,
                                'A', 0,    'B', 0, 'C', 0, 'D', 0};
    r = rig.host.control(kGetString3);
    CHECK(same(r, serial, 18));

    r = rig.host.control(kSetConfig1);
    CHECK(!r.stalled && !r.nak);
    CHECK(rig.dev.configured());
    CHECK(rig.dcd.in[1].open && rig.dcd.out[1].open && rig.dcd.in[2].open);
    CHECK(rig.dcd.in[1].type == uavarm::usb::EpType::kBulk);
    CHECK(rig.dcd.in[2].type == uavarm::usb::EpType::kInterrupt);
    CHECK(rig.dcd.out[1].armed);  // ready for host data right away

    // cdc-acm opening the tty: DTR+RTS, then the termios baud, then it reads it back.
    CHECK(!rig.cdc.connected());
    r = rig.host.control(kSetLineState3);
    CHECK(!r.stalled && !r.nak);
    CHECK(rig.cdc.connected());
    CHECK(rig.cdc.dtr() && rig.cdc.rts());

    r = rig.host.control(kSetLineCoding, kLineCoding9600);
    CHECK(!r.stalled && !r.nak);
    CHECK(rig.cdc.line_coding().rate_bps == 9600);
    r = rig.host.control(kGetLineCoding);
    CHECK(same(r, kLineCoding9600, 7));

    CHECK(rig.bootloader_calls == 0);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb enumeration: Windows-style 255-byte config request gets exactly 67 bytes") {
    UsbRig rig;
    rig.host.bus_reset();
    const uint8_t get_config_255[8] = {0x80, 0x06, 0x00, 0x02, 0x00, 0x00, 0xFF, 0x00};
    const ControlResult r = rig.host.control(get_config_255);
    CHECK(same(r, kExpectedConfig, 67));
    CHECK(r.in_packets == 2);  // 64 + 3: the short packet ends it
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb enumeration: a reply ending on a packet boundary is closed by a ZLP") {
    // 31 characters: a 64-byte string descriptor, asked with wLength 255.
    static const char* const strings[3] = {"uavarm", "0123456789012345678901234567890", "1"};
    UsbRig rig(strings);
    rig.host.bus_reset();
    const uint8_t get_string2[8] = {0x80, 0x06, 0x02, 0x03, 0x09, 0x04, 0xFF, 0x00};
    const ControlResult r = rig.host.control(get_string2);
    CHECK(!r.stalled && !r.nak);
    CHECK(r.len == 64);
    CHECK(r.data[0] == 64 && r.data[1] == 0x03 && r.data[2] == '0' && r.data[62] == '0');
    CHECK(r.in_packets == 2);  // 64 bytes, then the zero-length packet
    // Asked for exactly 64: no ZLP, one packet.
    const uint8_t get_string2_64[8] = {0x80, 0x06, 0x02, 0x03, 0x09, 0x04, 0x40, 0x00};
    const ControlResult r64 = rig.host.control(get_string2_64);
    CHECK(r64.len == 64 && r64.in_packets == 1 && !r64.nak);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb standard requests: status, configuration, refused requests stall") {
    UsbRig rig;
    REQUIRE(rig.enumerate());

    const uint8_t get_status_dev[8] = {0x80, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x00};
    const uint8_t zero2[2] = {0, 0};
    CHECK(same(rig.host.control(get_status_dev), zero2, 2));

    const uint8_t get_config[8] = {0x80, 0x08, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00};
    const uint8_t one[1] = {1};
    CHECK(same(rig.host.control(get_config), one, 1));

    const uint8_t get_interface1[8] = {0x81, 0x0A, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00};
    const uint8_t zero1[1] = {0};
    CHECK(same(rig.host.control(get_interface1), zero1, 1));

    // Device qualifier: a full-speed-only device must refuse it (the host then knows).
    const uint8_t get_qualifier[8] = {0x80, 0x06, 0x00, 0x06, 0x00, 0x00, 0x0A, 0x00};
    CHECK(rig.host.control(get_qualifier).stalled);
    // The next SETUP works again: the stall lasts one transfer.
    CHECK(same(rig.host.control(get_config), one, 1));

    const uint8_t vendor[8] = {0xC0, 0x01, 0x00, 0x00, 0x00, 0x00, 0x04, 0x00};
    CHECK(rig.host.control(vendor).stalled);
    const uint8_t bad_string[8] = {0x80, 0x06, 0x09, 0x03, 0x09, 0x04, 0xFF, 0x00};
    CHECK(rig.host.control(bad_string).stalled);
    const uint8_t bad_config[8] = {0x00, 0x09, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00};
    CHECK(rig.host.control(bad_config).stalled);
    const uint8_t no_interface[8] = {0x81, 0x0A, 0x00, 0x00, 0x05, 0x00, 0x01, 0x00};
    CHECK(rig.host.control(no_interface).stalled);
    const uint8_t set_descriptor[8] = {0x00, 0x07, 0x00, 0x01, 0x00, 0x00, 0x12, 0x00};
    CHECK(rig.host.control(set_descriptor).stalled);
    const uint8_t remote_wakeup[8] = {0x00, 0x03, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00};
    CHECK(rig.host.control(remote_wakeup).stalled);
    CHECK(rig.dev.stalled_requests() == 7);
    CHECK(rig.dev.configured());  // refusals change nothing
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb standard requests: endpoint halt set, reported, cleared") {
    UsbRig rig;
    REQUIRE(rig.enumerate());
    const uint8_t halt_in[8] = {0x02, 0x03, 0x00, 0x00, 0x81, 0x00, 0x00, 0x00};
    const uint8_t status_in[8] = {0x82, 0x00, 0x00, 0x00, 0x81, 0x00, 0x02, 0x00};
    const uint8_t clear_in[8] = {0x02, 0x01, 0x00, 0x00, 0x81, 0x00, 0x00, 0x00};
    const uint8_t halted[2] = {1, 0};
    const uint8_t running[2] = {0, 0};
    CHECK(!rig.host.control(halt_in).stalled);
    CHECK(rig.dcd.in[1].stalled);
    CHECK(same(rig.host.control(status_in), halted, 2));
    CHECK(!rig.host.control(clear_in).stalled);
    CHECK(!rig.dcd.in[1].stalled);
    CHECK(same(rig.host.control(status_in), running, 2));
    // An endpoint the configuration does not have.
    const uint8_t status_ep5[8] = {0x82, 0x00, 0x00, 0x00, 0x85, 0x00, 0x02, 0x00};
    CHECK(rig.host.control(status_ep5).stalled);
    // Clearing the OUT halt re-arms the endpoint for host data.
    const uint8_t halt_out[8] = {0x02, 0x03, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00};
    const uint8_t clear_out[8] = {0x02, 0x01, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00};
    CHECK(!rig.host.control(halt_out).stalled);
    CHECK(!rig.host.control(clear_out).stalled);
    CHECK(rig.dcd.out[1].armed);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb: SET_ADDRESS before any reset state, and a bus reset unconfigures") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    CHECK(rig.cdc.connected());
    rig.host.bus_reset();
    CHECK(!rig.dev.configured());
    CHECK(!rig.cdc.connected());
    CHECK(rig.dev.address() == 0);
    CHECK(!rig.dcd.in[1].open);
    // SET_CONFIGURATION in the default state (no address yet) is refused.
    const uint8_t set_config[8] = {0x00, 0x09, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00};
    CHECK(rig.host.control(set_config).stalled);
    REQUIRE(rig.enumerate());
    CHECK(rig.dev.address() == 7);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb: a host that ends an IN data stage early is followed") {
    UsbRig rig;
    rig.host.bus_reset();
    // The host takes the first packet of the config descriptor, then goes to status.
    const uint8_t get_config_255[8] = {0x80, 0x06, 0x00, 0x02, 0x00, 0x00, 0xFF, 0x00};
    rig.host.setup(get_config_255);
    REQUIRE(rig.dcd.in[0].in_pending);
    CHECK(rig.dcd.in[0].len == 64);
    rig.host.packet_in_taken(0x80);
    REQUIRE(rig.dcd.out[0].armed);
    rig.host.packet_out(0x00, nullptr, 0);  // status OUT while 3 bytes were still queued
    // A new transfer works normally.
    const ControlResult r = rig.host.control(kGetDevice18);
    CHECK(same(r, kExpectedDevice, 18));
    CHECK(rig.dcd.misuse == 0);
}
