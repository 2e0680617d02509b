// The USB device's event queue: the driver's interrupt only queues what happened, the main
// loop handles it (UsbDevice::task), in order, a bounded number per call; a full queue
// counts what it drops.
#include <cstring>

#include "core/usb/dcd.hpp"
#include "fakes/usb_fixture.hpp"
#include "testing.hpp"

using fakes::UsbRig;
using uavarm::usb::DcdEvent;
using uavarm::usb::DcdEventQueue;
using uavarm::usb::UsbDevice;

namespace {
const uint8_t kGetDevice18[8] = {0x80, 0x06, 0x00, 0x01, 0x00, 0x00, 0x12, 0x00};
const uint8_t kVendorRequest[8] = {0x40, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00};  // stalled
}  // namespace

TEST_CASE("usb events: each kind keeps its fields, in order") {
    DcdEventQueue q;
    const uint8_t packet[3] = {1, 2, 3};
    q.bus_reset();
    q.setup(kGetDevice18);
    q.transfer_done(0x01, packet, 3);
    q.transfer_done(0x81, nullptr, 0);
    q.suspend();
    q.resume();
    CHECK_EQ(q.size(), 6u);
    DcdEvent e;
    REQUIRE(q.pop(e));
    CHECK(e.kind == DcdEvent::Kind::kBusReset);
    REQUIRE(q.pop(e));
    CHECK(e.kind == DcdEvent::Kind::kSetup);
    CHECK(std::memcmp(e.setup, kGetDevice18, 8) == 0);
    REQUIRE(q.pop(e));
    CHECK(e.kind == DcdEvent::Kind::kTransferDone);
    CHECK(e.ep_addr == 0x01 && e.len == 3 && e.data == packet);
    REQUIRE(q.pop(e));
    CHECK(e.kind == DcdEvent::Kind::kTransferDone);
    CHECK(e.ep_addr == 0x81 && e.len == 0 && e.data == nullptr);
    REQUIRE(q.pop(e));
    CHECK(e.kind == DcdEvent::Kind::kSuspend);
    REQUIRE(q.pop(e));
    CHECK(e.kind == DcdEvent::Kind::kResume);
    CHECK(!q.pop(e));
    CHECK(q.empty());
    CHECK_EQ(q.overflows(), 0u);
}

TEST_CASE("usb events: nothing happens until the main loop runs the task") {
    UsbRig rig;
    rig.host.auto_task = false;
    rig.host.bus_reset();
    CHECK(rig.dev.state() == UsbDevice::kDetached);  // still queued
    CHECK(rig.dev.events_pending());
    CHECK(!rig.dcd.out[0].open);
    CHECK_EQ(rig.host.run_task(), 1u);
    CHECK(rig.dev.state() == UsbDevice::kDefault);
    CHECK(rig.dcd.out[0].open && rig.dcd.out[0].armed);
    CHECK(!rig.dev.events_pending());
    CHECK(rig.dcd.irq_enabled);  // unmasked again after each event
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb events: a bulk OUT packet waits in the driver's buffer, the endpoint NAKs") {
    UsbRig rig;
    REQUIRE(rig.open_port());
    rig.host.auto_task = false;
    uint8_t pkt[64];
    for (int k = 0; k < 64; ++k) pkt[k] = static_cast<uint8_t>(k);
    CHECK(rig.host.bulk_out(0x01, pkt, 64));
    CHECK(!rig.host.bulk_out(0x01, pkt, 64));  // not re-armed: NAK until the data is taken
    CHECK_EQ(rig.cdc.rx_available(), 0u);
    CHECK_EQ(rig.host.run_task(), 1u);
    CHECK_EQ(rig.cdc.rx_available(), 64u);
    CHECK(rig.dcd.out[1].armed);
    uint8_t got[64];
    CHECK_EQ(rig.cdc.read(got, 64), 64u);
    CHECK(std::memcmp(got, pkt, 64) == 0);
    CHECK(rig.dcd.misuse == 0);
}

TEST_CASE("usb events: task() is bounded; a full queue counts what it drops") {
    UsbRig rig;
    REQUIRE(rig.enumerate());
    rig.host.auto_task = false;
    // A host that keeps asking while the main loop is busy: every SETUP is queued whole.
    const size_t extra = 3;
    for (size_t i = 0; i < DcdEventQueue::kCapacity + extra; ++i) rig.host.setup(kVendorRequest);
    CHECK_EQ(rig.dev.events().size(), DcdEventQueue::kCapacity);
    CHECK_EQ(rig.dev.event_overflows(), extra);
    const uint32_t setups_before = rig.dev.setups();
    CHECK_EQ(rig.host.run_task(4), 4u);
    CHECK_EQ(rig.dev.setups(), setups_before + 4);
    CHECK_EQ(rig.dev.events().size(), DcdEventQueue::kCapacity - 4);
    CHECK_EQ(rig.host.run_task(), DcdEventQueue::kCapacity - 4);
    CHECK_EQ(rig.dev.setups(), setups_before + DcdEventQueue::kCapacity);
    CHECK_EQ(rig.host.run_task(), 0u);
    CHECK_EQ(rig.dev.stalled_requests(), DcdEventQueue::kCapacity);
    // The device is still well: the next request is answered normally.
    rig.host.auto_task = true;
    const fakes::ControlResult r = rig.host.control(kGetDevice18);
    CHECK(!r.stalled && !r.nak && r.len == 18);
    CHECK_EQ(rig.dev.event_overflows(), extra);  // counted, not reset by later traffic
    CHECK(rig.dcd.misuse == 0);
}
