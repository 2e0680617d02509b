// The servo manager on fake XL-320s: boot report, start-up configuration, the bus cycle rate,
// goals through the real bytes, limits refused, and faults (silence, overload) that hold or
// torque off and block motion.
#include <cmath>

#include "core/dxl/protocol.hpp"
#include "core/dxl/servo_manager.hpp"
#include "fakes/dxl_fake_bus.hpp"
#include "testing.hpp"

using namespace uavarm::dxl;
using uavarm::testfakes::DxlFakeClock;
using uavarm::testfakes::FakeDxlBus;
using uavarm::testfakes::FakeXl320;

namespace {

constexpr float kPi = 3.14159265f;

struct Rig {
    DxlFakeClock clock;
    FakeDxlBus bus{clock};
    FakeXl320 s1{1};
    FakeXl320 s2{2};
    Rig() {
        bus.attach(s1);
        bus.attach(s2);
    }
};

void run_for(Rig& rig, ServoManager& m, uint64_t us, uint32_t step_us = 100) {
    const uint64_t end = rig.clock.t_us + us;
    while (rig.clock.t_us < end) {
        rig.clock.t_us += step_us;
        m.poll(rig.clock.t_us);
    }
}

// Boots and returns once ready (or after 500 ms of simulated time).
bool boot(Rig& rig, ServoManager& m) {
    m.begin(rig.clock.t_us);
    for (int i = 0; i < 5000 && !m.ready(); ++i) run_for(rig, m, 100);
    return m.ready();
}

bool torque_on(Rig& rig, ServoManager& m) {
    if (!m.set_torque(true)) return false;
    for (int i = 0; i < 100 && !m.torque_on(); ++i) run_for(rig, m, 100);
    return m.torque_on();
}

}  // namespace

TEST_CASE("dxl manager: boot pings, reports model 350, sets the return delay low") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    const BootReport& r = m.boot_report();
    CHECK(r.done);
    CHECK_EQ(r.count, 2);
    for (int i = 0; i < 2; ++i) {
        CHECK(r.servo[i].answered);
        CHECK_EQ(r.servo[i].model, 350);
        CHECK_EQ(r.servo[i].firmware, 30);
        CHECK_EQ(r.servo[i].return_delay_reg, 5);
        CHECK_EQ(r.servo[i].ccw_limit, 1023);
    }
    CHECK(r.sync_read);
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(rig.s1.get8(5), 5);
    CHECK_EQ(rig.s2.get8(17), 2);
    CHECK_EQ(rig.s1.get8(24), 0);  // torque stays off until asked
    CHECK(!m.torque_on());
    CHECK_EQ(m.master().config().return_delay_us, 10u);
    CHECK(m.measured().joint[0].valid && m.measured().joint[1].valid);
    CHECK_NEAR(m.measured().joint[1].angle_rad, kPi, 1e-4f);
}

TEST_CASE("dxl manager: a servo missing at boot is pinged again, not latched; motion waits") {
    Rig rig;
    rig.s2.no_reply = true;
    ServoManager m(rig.bus, default_servo_config());
    m.begin(rig.clock.t_us);
    run_for(rig, m, 200000);
    CHECK(!m.ready());
    CHECK(m.boot_report().servo[0].answered);
    CHECK(!m.boot_report().servo[1].answered);
    CHECK_EQ(m.faults(), 0u);  // nothing latched while it is being waited for
    CHECK_EQ(m.pending_faults(), servo_fault(1, kFaultMissing));
    CHECK(!m.set_torque(true));
    const float goal[2] = {0.1f, kPi};
    CHECK(m.set_goals(goal, 2) == GoalResult::kNotReady);
    rig.s2.no_reply = false;
    run_for(rig, m, 600000);
    CHECK(m.ready());
    CHECK(m.boot_report().servo[1].answered);
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(m.pending_faults(), 0u);
}

TEST_CASE("dxl manager: servos powered 3 s after the board: pings back off 10 ms to 500 ms") {
    Rig rig;
    rig.s1.no_reply = true;
    rig.s2.no_reply = true;
    ServoManager m(rig.bus, default_servo_config());
    m.begin(rig.clock.t_us);
    const uint64_t t0 = rig.clock.t_us;
    uint32_t retries_seen = 0;
    uint32_t last_retry_delay = 0;
    bool delays_grow = true;
    while (rig.clock.t_us - t0 < 3000000) {
        run_for(rig, m, 1000);
        CHECK(!m.ready());
        if (m.boot_retries() != retries_seen) {
            retries_seen = m.boot_retries();
            const uint32_t d = m.boot_retry_delay_us();
            if (d < last_retry_delay || d > 500000) delays_grow = false;
            last_retry_delay = d;
        }
    }
    CHECK(delays_grow);
    CHECK_EQ(last_retry_delay, 500000u);
    // 10+20+...+320 ms, then every 500 ms: 11 rounds in 3 s, 2 pings (and their resends) each.
    CHECK(retries_seen >= 9 && retries_seen <= 12);
    CHECK(rig.bus.packets_sent <= 4u * (retries_seen + 1));
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(m.pending_faults(), servo_fault(0, kFaultMissing) | servo_fault(1, kFaultMissing));
    // Powered: the next round (at most 500 ms away) finds them and the boot completes.
    rig.s1.no_reply = false;
    rig.s2.no_reply = false;
    const uint64_t t_power = rig.clock.t_us;
    while (!m.ready() && rig.clock.t_us - t_power < 1000000) run_for(rig, m, 1000);
    CHECK(m.ready());
    CHECK(rig.clock.t_us - t_power <= 520000);
    CHECK_EQ(m.faults(), 0u);
    CHECK(m.measured().joint[0].valid && m.measured().joint[1].valid);
}

TEST_CASE("dxl manager: one missed read at boot is retried, not latched") {
    Rig rig;
    rig.s2.drop_reads = 2;  // the first read and the master's resend of it
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(m.boot_report().servo[1].return_delay_reg, 5);
    CHECK_EQ(m.boot_inspect_retries(), 0u);
}

TEST_CASE("dxl manager: a servo silent to every read is configured only after 3 rounds") {
    // Answers pings, never a read (a dead read path): taken for Status Return Level 0 after
    // three rounds with an answered ping each, configured, and the verify read latches.
    Rig rig;
    rig.s2.drop_reads = 100000;
    ServoManager m(rig.bus, default_servo_config());
    m.begin(rig.clock.t_us);
    run_for(rig, m, 20000);
    CHECK(!m.ready());
    CHECK_EQ(rig.s2.torque_off_writes, 0u);  // not yet: one round may still be a slow bus
    for (int i = 0; i < 5000 && !m.ready(); ++i) run_for(rig, m, 100);
    REQUIRE(m.ready());
    CHECK(m.faults() & servo_fault(1, kFaultConfig));
    CHECK(!(m.faults() & servo_fault(0, kFaultConfig)));
    CHECK_EQ(m.boot_inspect_retries(), 2u);
}

TEST_CASE("dxl manager: a servo at Status Return Level 0 is found and configured") {
    Rig rig;
    rig.s1.set8(5, 5);   // configured at an earlier boot
    rig.s2.set8(17, 0);  // answers pings only
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(rig.s2.get8(17), 2);
    CHECK_EQ(rig.s2.get8(5), 5);
    CHECK(m.boot_report().servo[1].configured);
    CHECK(!m.boot_report().servo[0].configured);
}

TEST_CASE("dxl manager: a slow servo holding the arm at boot is never torqued off") {
    // A board reset in flight on a loaded bus: the configured servo, torque on, misses its
    // first two rounds of reads (late replies) and the ping of the first round. The boot
    // backs off and reads again; the arm keeps its torque and no fault is raised.
    Rig rig;
    FakeXl320* servos[2] = {&rig.s1, &rig.s2};
    for (FakeXl320* s : servos) {
        s->set8(5, 5);
        s->set8(17, 2);
        s->set8(24, 1);
    }
    rig.s2.drop_reads = 2 * 3 * 2;  // two rounds of 3 reads, each with the master's resend
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(rig.s2.torque_off_writes, 0u);
    CHECK_EQ(rig.s2.get8(24), 1);
    CHECK(!m.boot_report().servo[1].configured);
    CHECK(m.boot_report().servo[1].torque_on);
    CHECK_EQ(m.boot_inspect_retries(), 2u);
}

TEST_CASE("dxl manager: a servo gone while inspected is reported missing, not configured") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    m.begin(rig.clock.t_us);
    // Let the pings pass, then silence servo 2 entirely.
    for (int i = 0; i < 100 && m.boot_report().servo[1].answered == false; ++i)
        run_for(rig, m, 100);
    REQUIRE(m.boot_report().servo[1].answered);
    rig.s2.no_reply = true;
    run_for(rig, m, 300000);
    CHECK(!m.ready());
    CHECK(m.pending_faults() & servo_fault(1, kFaultMissing));
    CHECK_EQ(rig.s2.torque_off_writes, 0u);
    rig.s2.no_reply = false;  // back: the boot goes on where it was
    for (int i = 0; i < 10000 && !m.ready(); ++i) run_for(rig, m, 100);
    REQUIRE(m.ready());
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(m.pending_faults(), 0u);
}

TEST_CASE("dxl manager: boot leaves the torque of configured servos alone") {
    // A reset of the board in flight: the servos kept their configuration (EEPROM) and are
    // holding their last goal with torque on. Booting again must not drop the arm.
    Rig rig;
    FakeXl320* servos[2] = {&rig.s1, &rig.s2};
    for (FakeXl320* s : servos) {
        s->set8(5, 5);
        s->set8(17, 2);
        s->set8(24, 1);
        s->set16(30, 600);
        s->advance_to(0);
        s->advance_to(100000);
        REQUIRE(s->get16(37) == 600);
    }
    rig.clock.t_us = 100000;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK_EQ(m.faults(), 0u);
    for (FakeXl320* s : servos) {
        CHECK_EQ(s->torque_off_writes, 0u);
        CHECK_EQ(s->get8(24), 1);
        CHECK_EQ(s->get16(30), 600);
    }
    CHECK(m.boot_report().servo[0].torque_on);
    // The manager has not commanded torque since its boot: the app decides (hold or off).
    CHECK(!m.torque_on());
    REQUIRE(torque_on(rig, m));  // holds where they are, no jump
    for (FakeXl320* s : servos) {
        CHECK_EQ(s->torque_off_writes, 0u);
        CHECK_EQ(s->get16(30), 600);
    }
}

TEST_CASE("dxl manager: a servo with other settings is configured with torque off, then checked") {
    Rig rig;
    rig.s1.set8(5, 5);
    rig.s1.set8(17, 2);
    rig.s1.set8(24, 1);  // configured and holding
    rig.s2.set8(24, 1);  // holding, but at the factory return delay (500 us): needs writes
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(rig.s1.torque_off_writes, 0u);
    CHECK_EQ(rig.s2.torque_off_writes, 1u);  // the EEPROM is locked while torque is on
    CHECK_EQ(rig.s2.get8(5), 5);
    CHECK_EQ(rig.s1.get8(24), 1);
}
TEST_CASE("dxl manager: a servo with another model number is a fault") {
    Rig rig;
    rig.s1.model = 1030;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK_EQ(m.boot_report().servo[0].model, 1030);
    CHECK(m.faults() & servo_fault(0, kFaultWrongModel));
    CHECK(m.motion_blocked());
}

TEST_CASE("dxl manager: falls back to per-servo reads when sync read gets no answer") {
    Rig rig;
    rig.s1.sync_read_unsupported = true;
    rig.s2.sync_read_unsupported = true;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    CHECK(!m.boot_report().sync_read);
    CHECK_EQ(m.faults(), 0u);
    const uint32_t seq = m.measured().seq;
    run_for(rig, m, 100000);
    CHECK(m.measured().seq >= seq + 2 * 39);  // two reads a cycle at 400 Hz
    CHECK(m.measured().joint[0].valid && m.measured().joint[1].valid);
    CHECK_EQ(m.faults(), 0u);
}

TEST_CASE("dxl manager: per-servo reads stamp each joint with the time it was read") {
    Rig rig;
    rig.s1.sync_read_unsupported = true;
    rig.s2.sync_read_unsupported = true;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    REQUIRE(!m.boot_report().sync_read);
    for (int k = 0; k < 20; ++k) {
        run_for(rig, m, 2500);
        const Measured& meas = m.measured();
        // Joint 1's read follows joint 0's by one transaction (~0.3 ms of wire and delay),
        // and the latest read's time is the newer of the two.
        CHECK(meas.joint[0].t_us != meas.joint[1].t_us);
        const uint64_t newest =
            meas.joint[0].t_us > meas.joint[1].t_us ? meas.joint[0].t_us : meas.joint[1].t_us;
        CHECK_EQ(meas.t_us, newest);
        CHECK(rig.clock.t_us - meas.joint[0].t_us < 2 * 2500);
        CHECK(rig.clock.t_us - meas.joint[1].t_us < 2 * 2500);
    }
}

TEST_CASE("dxl manager: a sync read stamps both joints with its one time") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    run_for(rig, m, 10000);
    CHECK_EQ(m.measured().joint[0].t_us, m.measured().t_us);
    CHECK_EQ(m.measured().joint[1].t_us, m.measured().t_us);
}

TEST_CASE("dxl manager: torque on holds, then goals move the servos to the joint angles") {
    Rig rig;
    rig.s1.ticks_per_ms = 5.0f;
    rig.s2.ticks_per_ms = 5.0f;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    const float early[2] = {0.2f, kPi};
    CHECK(m.set_goals(early, 2) == GoalResult::kTorqueOff);
    REQUIRE(torque_on(rig, m));
    CHECK_EQ(rig.s1.get8(24), 1);
    CHECK_EQ(rig.s1.get16(30), 512);  // held where it was
    const float goal[2] = {0.5f, kPi + 0.3f};
    REQUIRE(m.set_goals(goal, 2) == GoalResult::kOk);
    run_for(rig, m, 200000);
    uint16_t t1 = 0;
    uint16_t t2 = 0;
    joint_to_tick(m.config().joint[0], goal[0], t1);
    joint_to_tick(m.config().joint[1], goal[1], t2);
    CHECK_EQ(rig.s1.get16(30), t1);
    CHECK_EQ(rig.s2.get16(30), t2);
    CHECK_NEAR(m.measured().joint[0].angle_rad, goal[0], kTickRad);
    CHECK_NEAR(m.measured().joint[1].angle_rad, goal[1], kTickRad / 2.6f);
}

TEST_CASE("dxl manager: goals outside the limits, NaN or of the wrong count move nothing") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    REQUIRE(torque_on(rig, m));
    run_for(rig, m, 5000);
    const uint32_t writes1 = rig.s1.goal_writes;
    const uint32_t writes2 = rig.s2.goal_writes;
    const float outside[2] = {0.0f, kPi + 1.2f};
    CHECK(m.set_goals(outside, 2) == GoalResult::kOutOfLimits);
    const float nan_goal[2] = {std::nanf(""), kPi};
    CHECK(m.set_goals(nan_goal, 2) == GoalResult::kNotFinite);
    CHECK(m.set_goals(outside, 1) == GoalResult::kBadCount);
    run_for(rig, m, 20000);
    CHECK_EQ(rig.s1.goal_writes, writes1);
    CHECK_EQ(rig.s2.goal_writes, writes2);
}

TEST_CASE("dxl manager: cycle rate >= 400 Hz for both servos, wire time per cycle") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    REQUIRE(torque_on(rig, m));
    const uint32_t cycles0 = m.stats().cycles;
    const uint32_t seq0 = m.measured().seq;
    const uint64_t busy0 = rig.bus.busy_us;
    // New goals every cycle: a sync write and a sync read per cycle.
    float goal[2] = {0.0f, kPi};
    for (int k = 0; k < 400; ++k) {
        goal[0] = 0.2f * std::sin(0.01f * static_cast<float>(k));
        CHECK(m.set_goals(goal, 2) == GoalResult::kOk);
        run_for(rig, m, 2500);
    }
    const uint32_t cycles = m.stats().cycles - cycles0;
    CHECK(cycles >= 399);
    CHECK(m.measured().seq - seq0 >= 399);
    CHECK_EQ(m.stats().overruns, 0u);
    CHECK(m.stats().worst_cycle_us < 1200);
    const uint64_t wire_per_cycle = (rig.bus.busy_us - busy0) / cycles;
    // sync write 20 B + sync read 16 B + 2 x 17 B replies = 70 bytes = 700 us.
    CHECK(wire_per_cycle >= 690 && wire_per_cycle <= 710);
    std::printf("  dxl cycle: %u cycles in 1 s, wire %u us/cycle, worst cycle %u us\n",
                static_cast<unsigned>(cycles),
                static_cast<unsigned>(wire_per_cycle),
                static_cast<unsigned>(m.stats().worst_cycle_us));
    CHECK_EQ(m.faults(), 0u);
}

TEST_CASE("dxl manager: polled only at the 1 kHz tick it still averages 400 cycles/s") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    REQUIRE(torque_on(rig, m));
    const uint32_t cycles0 = m.stats().cycles;
    float goal[2] = {0.0f, kPi};
    for (int k = 0; k < 200; ++k) {
        goal[0] = 0.1f * static_cast<float>(k % 5);
        CHECK(m.set_goals(goal, 2) == GoalResult::kOk);
        run_for(rig, m, 5000, 1000);
    }
    CHECK(m.stats().cycles - cycles0 >= 399);
    CHECK_EQ(m.faults(), 0u);
}

TEST_CASE("dxl manager: measurement timestamps follow the cycles") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    uint64_t last = m.measured().t_us;
    for (int k = 0; k < 20; ++k) {
        run_for(rig, m, 2500);
        CHECK(m.measured().t_us > last);
        CHECK(m.measured().t_us <= rig.clock.t_us);
        CHECK(rig.clock.t_us - m.measured().t_us < 2 * 2500);
        last = m.measured().t_us;
    }
}

TEST_CASE("dxl manager: a servo that stops answering faults after N cycles; the arm holds") {
    Rig rig;
    rig.s1.ticks_per_ms = 0.5f;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    REQUIRE(torque_on(rig, m));
    const float goal[2] = {1.0f, kPi};
    REQUIRE(m.set_goals(goal, 2) == GoalResult::kOk);
    run_for(rig, m, 20000);  // servo 1 is on its way
    rig.s2.no_reply = true;
    run_for(rig, m, 4 * 2500);
    CHECK_EQ(m.faults(), 0u);  // 4 misses: not yet
    run_for(rig, m, 3 * 2500);
    CHECK(m.faults() & servo_fault(1, kFaultNoReply));
    CHECK(m.motion_blocked());
    CHECK(!m.measured().joint[1].valid);
    // Hold: servo 1's goal became where it was, so it stops short of 1.0 rad.
    run_for(rig, m, 5000);
    const uint16_t held = rig.s1.get16(30);
    uint16_t far = 0;
    joint_to_tick(m.config().joint[0], 1.0f, far);
    CHECK(held < far);
    CHECK(std::abs(static_cast<int>(held) - static_cast<int>(rig.s1.get16(37))) <= 2);
    CHECK_EQ(rig.s1.get8(24), 1);  // still holding with torque
    const uint32_t writes = rig.s1.goal_writes;
    CHECK(m.set_goals(goal, 2) == GoalResult::kFaulted);
    run_for(rig, m, 20000);
    CHECK_EQ(rig.s1.goal_writes, writes);
    CHECK_EQ(rig.s1.get16(30), held);
}

TEST_CASE("dxl manager: overload alert -> Hardware Error Status -> fault, torque off") {
    Rig rig;
    ServoManagerConfig cfg = default_servo_config();
    cfg.fault_action = FaultAction::kTorqueOff;
    ServoManager m(rig.bus, cfg);
    REQUIRE(boot(rig, m));
    REQUIRE(torque_on(rig, m));
    rig.s1.raise_hardware_error(uavarm::dxl::xl320::kHwOverload);
    run_for(rig, m, 3 * 2500);
    CHECK(m.faults() & servo_fault(0, kFaultOverload));
    CHECK(!(m.faults() & servo_fault(1, kFaultOverload)));
    CHECK_EQ(m.measured().joint[0].hardware_error, uavarm::dxl::xl320::kHwOverload);
    CHECK(m.motion_blocked());
    run_for(rig, m, 5000);
    CHECK_EQ(rig.s1.get8(24), 0);
    CHECK_EQ(rig.s2.get8(24), 0);
    CHECK(!m.torque_on());
    const float goal[2] = {0.1f, kPi};
    CHECK(m.set_goals(goal, 2) == GoalResult::kFaulted);
    CHECK(!m.set_torque(true));
}

TEST_CASE("dxl manager: overheating is reported too") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    rig.s2.raise_hardware_error(uavarm::dxl::xl320::kHwOverheating);
    run_for(rig, m, 3 * 2500);
    CHECK(m.faults() & servo_fault(1, kFaultOverheat));
}

TEST_CASE("dxl manager: clear_faults reboots the overloaded servo and boots again") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    rig.s1.raise_hardware_error(uavarm::dxl::xl320::kHwOverload);
    run_for(rig, m, 3 * 2500);
    REQUIRE(m.faults() & servo_fault(0, kFaultOverload));
    m.clear_faults(rig.clock.t_us);
    for (int i = 0; i < 5000 && !m.ready(); ++i) run_for(rig, m, 100);
    CHECK(m.ready());
    CHECK_EQ(rig.s1.reboots, 1u);
    CHECK_EQ(rig.s2.reboots, 0u);
    CHECK_EQ(m.faults(), 0u);
    CHECK_EQ(rig.s1.get8(50), 0);
    CHECK(!m.motion_blocked());
}

TEST_CASE("dxl manager: replies with bad CRCs now and then do not fault a servo") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    for (int k = 0; k < 20; ++k) {
        rig.s2.corrupt_next = 1;
        run_for(rig, m, 2 * 2500);
    }
    CHECK_EQ(m.faults(), 0u);
    CHECK(m.master().parser_stats().crc_errors >= 20u);
}

TEST_CASE("dxl manager: LED colour goes out by sync write") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    m.set_led(uavarm::dxl::xl320::kLedGreen);
    run_for(rig, m, 5000);
    CHECK_EQ(rig.s1.get8(25), 2);
    CHECK_EQ(rig.s2.get8(25), 2);
}

TEST_CASE("dxl manager: reconfigure returns to the state of a new manager with the config") {
    Rig rig;
    ServoManager m(rig.bus, default_servo_config());
    REQUIRE(boot(rig, m));
    REQUIRE(torque_on(rig, m));
    const float goal[2] = {0.5f, kPi};
    REQUIRE(m.set_goals(goal, 2) == GoalResult::kOk);
    rig.s2.no_reply = true;
    run_for(rig, m, 8 * 2500);
    REQUIRE(m.faults() != 0u);
    REQUIRE(m.stats().cycles > 0u);
    rig.s2.no_reply = false;
    REQUIRE(m.master().stats().transactions > 0u);

    ServoManagerConfig cfg = default_servo_config();
    cfg.joint[0].servo_id = 2;
    cfg.joint[1].servo_id = 1;
    cfg.fault_action = FaultAction::kTorqueOff;
    m.reconfigure(cfg);
    const ServoManager fresh(rig.bus, cfg);
    CHECK(!m.ready() && !fresh.ready());
    CHECK(!m.torque_on());
    CHECK_EQ(m.faults(), fresh.faults());
    CHECK(!m.motion_blocked());
    CHECK_EQ(m.config().joint[0].servo_id, 2);
    CHECK(m.config().fault_action == FaultAction::kTorqueOff);
    CHECK_EQ(m.stats().cycles, 0u);
    CHECK_EQ(m.stats().goal_writes, 0u);
    CHECK_EQ(m.stats().missed_replies, 0u);
    CHECK_EQ(m.master().stats().transactions, 0u);
    CHECK_EQ(m.master().parser_stats().packets, 0u);
    CHECK(!m.master().busy());
    CHECK(m.master().result() == TxnResult::kNone);
    CHECK_EQ(m.master().config().return_delay_us, fresh.master().config().return_delay_us);
    CHECK(!m.boot_report().done);
    CHECK_EQ(m.boot_report().count, 0);
    CHECK_EQ(m.measured().seq, 0u);
    CHECK(!m.measured().joint[0].valid && !m.measured().joint[1].valid);
    CHECK_EQ(m.next_event_us(), fresh.next_event_us());
    CHECK(m.set_goals(goal, 2) == GoalResult::kNotReady);
    CHECK(!m.set_torque(true));
    // Off until begin(); then it boots the servos under their new ids.
    run_for(rig, m, 5000);
    CHECK_EQ(m.master().stats().transactions, 0u);
    REQUIRE(boot(rig, m));
    CHECK(m.boot_report().servo[0].id == 2 && m.boot_report().servo[0].answered);
    CHECK(m.boot_report().servo[1].id == 1 && m.boot_report().servo[1].answered);
    CHECK_EQ(m.faults(), 0u);
}
