// CDC-ACM class: line coding and line state requests, bulk data both ways with flow
// control, and the two ROBOTIS bootloader-reset paths (CM9X packet, 1200 baud).
#include <cstring>

#include "fakes/usb_fixture.hpp"
#include "testing.hpp"

using fakes::ControlResult;
using fakes::UsbRig;

namespace {
const uint8_t kSetLineCoding[8] = {0x21, 0x20, 0x00, 0x00, 0x00, 0x00, 0x07, 0x00};
const uint8_t kGetLineCoding[8] = {0xA1, 0x21, 0x00, 0x00, 0x00, 0x00, 0x07, 0x00};

void coding_bytes(uint32_t rate, uint8_t out[7]) {
    out[0] = static_cast<uint8_t>(rate);
    out[1] = static_cast<uint8_t>(rate >> 8);
    out[2] = static_cast<uint8_t>(rate >> 16);
    out[3] = static_cast<uint8_t>(rate >> 24);
    out[4] = 0;
    out[5] = 0;
    out[6] = 8;
}
}  // namespace

TEST_CASE("cdc: GET_LINE_CODING before any SET answers the 7-byte default") {
    UsbRig rig;
    REQUIRE(rig.enumerate());
    const ControlResult r = rig.host.control(kGetLineCoding);
    const uint8_t expected[7] = {0x00, 0xC2, 0x01, 0x00, 0x00, 0x00, 0x08};  // 115200 8N1
    CHECK(!r.stalled && r.len == 7 && std::memcmp(r.data, expected, 7) == 0);
}

TEST_CASE("cdc: SET_LINE_CODING stores all four fields; wrong length stalls") {
    UsbRig rig;
    REQUIRE(rig.enumerate());
    const uint8_t coding[7] = {0x40, 0x42, 0x0F, 0x00, 0x02, 0x01, 0x07};  // 1000000, 2 stop, odd, 7
    CHECK(!rig.host.control(kSetLineCoding, coding).stalled);
    const uavarm::usb::LineCoding c = rig.cdc.line_coding();
    CHECK(c.rate_bps == 1000000u);
    CHECK(c.stop_bits == 2 && c.parity == 1 && c.data_bits == 7);
    const uint8_t short_set[8] = {0x21, 0x20, 0x00, 0x00, 0x00, 0x00, 0x06, 0x00};
    CHECK(rig.host.control(short_set, coding).stalled);
    // Addressed to the data interface instead of the communication interface.
    const uint8_t wrong_if[8] = {0x21, 0x20, 0x00, 0x00, 0x01, 0x00, 0x07, 0x00};
    CHECK(rig.host.control(wrong_if, coding).stalled);
    // Unsupported class request (SET_COMM_FEATURE).
    const uint8_t comm_feature[8] = {0x21, 0x02, 0x01, 0x00, 0x00, 0x00, 0x02, 0x00};
    const uint8_t two[2] = {0, 0};
    CHECK(rig.host.control(comm_feature, two).stalled);
    CHECK(rig.cdc.line_coding().rate_bps == 1000000u);  // refused requests changed nothing
    const uint8_t send_break[8] = {0x21, 0x23, 0xFF, 0xFF, 0x00, 0x00, 0x00, 0x00};
    CHECK(!rig.host.control(send_break).stalled);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("cdc: SET_CONTROL_LINE_STATE drives connected(); write needs DTR") {
    UsbRig rig;
    REQUIRE(rig.enumerate());
    const uint8_t hello[5] = {'h', 'e', 'l', 'l', 'o'};
    CHECK(rig.cdc.write_space() == 0);
    CHECK(rig.cdc.write(hello, 5) == 0);  // nobody has the port open
    REQUIRE(rig.set_line_state(0x0001));
    CHECK(rig.cdc.connected() && rig.cdc.dtr() && !rig.cdc.rts());
    CHECK(rig.cdc.write_space() == uavarm::usb::CdcAcm::kTxRing);
    CHECK(rig.cdc.write(hello, 5) == 5);
    uint8_t pkt[64];
    uint16_t n = 0;
    CHECK(rig.host.bulk_in(0x81, pkt, n));
    CHECK(n == 5 && std::memcmp(pkt, hello, 5) == 0);
    CHECK(!rig.host.bulk_in(0x81, pkt, n));  // nothing more: NAK
    REQUIRE(rig.set_line_state(0x0000));
    CHECK(!rig.cdc.connected());
    CHECK(rig.cdc.write(hello, 5) == 0);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("cdc: bulk IN splits into 64-byte packets and ends a full packet with a ZLP") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    uint8_t data[200];
    for (int i = 0; i < 200; ++i) data[i] = static_cast<uint8_t>(i * 7 + 1);
    CHECK(rig.cdc.write(data, 200) == 200);
    uint8_t got[256];
    uint16_t total = 0;
    uint16_t sizes[8] = {};
    int packets = 0;
    uint8_t pkt[64];
    uint16_t n = 0;
    while (packets < 8 && rig.host.bulk_in(0x81, pkt, n)) {
        std::memcpy(got + total, pkt, n);
        total = static_cast<uint16_t>(total + n);
        sizes[packets++] = n;
    }
    CHECK(packets == 4);
    CHECK(sizes[0] == 64 && sizes[1] == 64 && sizes[2] == 64 && sizes[3] == 8);
    CHECK(total == 200 && std::memcmp(got, data, 200) == 0);

    CHECK(rig.cdc.write(data, 128) == 128);
    packets = 0;
    while (packets < 8 && rig.host.bulk_in(0x81, pkt, n)) sizes[packets++] = n;
    CHECK(packets == 3);
    CHECK(sizes[0] == 64 && sizes[1] == 64 && sizes[2] == 0);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("cdc: transmit ring full accepts a partial write and reports no space") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    static uint8_t big[1200];
    for (int i = 0; i < 1200; ++i) big[i] = static_cast<uint8_t>(i);
    // One packet leaves the ring for the endpoint at once; the ring then holds kTxRing.
    const size_t accepted = rig.cdc.write(big, sizeof(big));
    CHECK(accepted == uavarm::usb::CdcAcm::kTxRing);
    CHECK(rig.cdc.write_space() == 64);
    CHECK(rig.cdc.write(big, 100) == 64);
    CHECK(rig.cdc.write_space() == 0);
    // Draining keeps the byte order across the partial writes.
    uint8_t pkt[64];
    uint16_t n = 0;
    size_t total = 0;
    bool in_order = true;
    for (int guard = 0; guard < 64 && rig.host.bulk_in(0x81, pkt, n); ++guard) {
        for (uint16_t i = 0; i < n; ++i) {
            const size_t k = total + i;
            const uint8_t want = k < accepted ? big[k] : big[k - accepted];
            if (pkt[i] != want) in_order = false;
        }
        total += n;
    }
    CHECK(total == accepted + 64);
    CHECK(in_order);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("cdc: bulk OUT flow control NAKs when the ring is full, loses nothing") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    uint8_t pkt[64];
    int accepted = 0;
    uint8_t next = 0;
    for (int i = 0; i < 20; ++i) {
        for (int k = 0; k < 64; ++k) pkt[k] = static_cast<uint8_t>(next + k);
        if (!rig.host.bulk_out(0x01, pkt, 64)) break;
        next = static_cast<uint8_t>(next + 64);
        ++accepted;
    }
    CHECK(accepted == static_cast<int>(uavarm::usb::CdcAcm::kRxRing / 64));
    CHECK(!rig.dcd.out[1].armed);  // host keeps retrying against NAK
    uint8_t buf[64];
    CHECK(rig.cdc.read(buf, 10) == 10);
    CHECK(!rig.dcd.out[1].armed);  // 10 bytes free are not a whole packet
    CHECK(rig.cdc.read(buf + 10, 54) == 54);
    CHECK(rig.dcd.out[1].armed);   // a packet fits again
    CHECK(rig.dcd.critical_sections >= 1);
    CHECK(rig.dcd.irq_enabled);
    for (int k = 0; k < 64; ++k) pkt[k] = static_cast<uint8_t>(next + k);
    CHECK(rig.host.bulk_out(0x01, pkt, 64));
    // Everything arrives, in order.
    uint8_t expect = 0;
    bool ok = buf[0] == 0 && buf[63] == 63;
    expect = 64;
    size_t total = 64;
    for (int guard = 0; guard < 100; ++guard) {
        const size_t n = rig.cdc.read(buf, 64);
        if (n == 0) break;
        for (size_t i = 0; i < n; ++i) ok = ok && buf[i] == static_cast<uint8_t>(expect++);
        total += n;
    }
    CHECK(ok);
    CHECK(total == static_cast<size_t>(accepted + 1) * 64);
    CHECK(rig.cdc.rx_dropped() == 0);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("cdc bootloader: CM9X after SET_CONTROL_LINE_STATE asks for the reset once") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    const uint8_t cm9x[4] = {'C', 'M', '9', 'X'};
    CHECK(rig.host.bulk_out(0x01, cm9x, 4));
    CHECK(rig.bootloader_calls == 1);
    CHECK(rig.cdc.bootloader_requested());
    uint8_t buf[8];
    CHECK(rig.cdc.read(buf, 8) == 0);  // the command is not application data
    CHECK(rig.host.bulk_out(0x01, cm9x, 4));
    CHECK(rig.bootloader_calls == 1);  // one request, however often it is sent
}

TEST_CASE("cdc bootloader: longer CM9 packet triggers too (ROBOTIS loader variants)") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    const uint8_t cmd[7] = {'C', 'M', '9', '0', '4', '\r', '\n'};
    CHECK(rig.host.bulk_out(0x01, cmd, 7));
    CHECK(rig.bootloader_calls == 1);
}

TEST_CASE("cdc bootloader: near misses are ordinary data") {
    UsbRig rig;
    REQUIRE(rig.enumerate());
    // Before any SET_CONTROL_LINE_STATE: data, not a command.
    const uint8_t cm9x[4] = {'C', 'M', '9', 'X'};
    CHECK(rig.host.bulk_out(0x01, cm9x, 4));
    REQUIRE(rig.set_line_state(0x0003));
    const uint8_t three[3] = {'C', 'M', '9'};
    const uint8_t wrong[4] = {'C', 'M', '8', 'X'};
    const uint8_t shifted[5] = {'x', 'C', 'M', '9', 'X'};
    CHECK(rig.host.bulk_out(0x01, three, 3));
    CHECK(rig.host.bulk_out(0x01, wrong, 4));
    CHECK(rig.host.bulk_out(0x01, shifted, 5));
    CHECK(rig.bootloader_calls == 0);
    uint8_t buf[32];
    const size_t n = rig.cdc.read(buf, sizeof(buf));
    CHECK(n == 16);
    CHECK(std::memcmp(buf, "CM9XCM9CM8XxCM9X", 16) == 0);
}

TEST_CASE("cdc bootloader: SET_LINE_CODING 1200 resets after its status stage") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    uint8_t coding[7];
    coding_bytes(1200, coding);
    // Run the transfer stage by stage: the request must not act before the host has the
    // status ZLP, or the host would see a failed request and retry.
    rig.host.setup(kSetLineCoding);
    REQUIRE(rig.dcd.out[0].armed);
    rig.host.packet_out(0x00, coding, 7);
    CHECK(rig.bootloader_calls == 0);
    ControlResult st;
    CHECK(rig.host.status_in(st));
    CHECK(rig.bootloader_calls == 1);
    CHECK(rig.cdc.line_coding().rate_bps == 1200u);
}

TEST_CASE("cdc bootloader: other rates, and GET_LINE_CODING, do not reset") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    const uint32_t rates[5] = {1201, 2400, 9600, 115200, 1000000};
    for (uint32_t rate : rates) {
        uint8_t coding[7];
        coding_bytes(rate, coding);
        CHECK(!rig.host.control(kSetLineCoding, coding).stalled);
    }
    CHECK(!rig.host.control(kGetLineCoding).stalled);
    CHECK(rig.bootloader_calls == 0);
    CHECK(!rig.cdc.bootloader_requested());
}

TEST_CASE("cdc: reopening the port drops stale telemetry queued for the old session") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    const uint8_t old_data[100] = {1};
    CHECK(rig.cdc.write(old_data, 100) == 100);  // 64 go to the endpoint, 36 stay queued
    REQUIRE(rig.set_line_state(0x0000));
    REQUIRE(rig.set_line_state(0x0003));
    uint8_t pkt[64];
    uint16_t n = 0;
    CHECK(rig.host.bulk_in(0x81, pkt, n));  // the packet already in the endpoint
    CHECK(n == 64);
    CHECK(rig.host.bulk_in(0x81, pkt, n));  // the transfer ends there: a ZLP, not the 36
    CHECK(n == 0);
    CHECK(!rig.host.bulk_in(0x81, pkt, n));  // the queued 36 were dropped
    CHECK(rig.dcd.misuse == 0);
}
