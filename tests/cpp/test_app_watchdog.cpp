// The application's side of the watchdog seam, on the fake watchdog: started at boot, fed
// by the healthy loop (the housekeeping row, when the link and trajectory rows ran since the
// last feed), left unfed by a stalled loop, and a watchdog reset reported as WATCHDOG_RESET
// in HELLO_REPLY and STATUS (the IWDG/WWDG/native implementations are in firmware/stm32 and
// firmware/native; docs/board.md).
#include "app/app_rig.hpp"
#include "testing.hpp"

using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;

TEST_CASE("app watchdog: started at boot and fed by the running loop, well inside its timeout") {
    AppRig& rig = fresh_rig();
    CHECK(rig.board.dog.started);
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 1.0f;
    t.joint_angle_rad[1] = uavarm::arm::kPi + 0.3f;
    rig.send(t);
    rig.run_for(2000000);
    CHECK(rig.board.dog.feeds >= 200);  // every housekeeping pass (10 ms)
    CHECK(rig.board.dog.worst_gap_us <= 20000);
    CHECK(rig.board.dog.worst_gap_us < rig.board.dog.timeout_us() / 2);
    CHECK(!rig.board.dog.expired());
    CHECK_EQ(rig.board.dog.late_feeds, 0u);
}

TEST_CASE("app watchdog: a stalled loop leaves it unfed past its timeout (the board resets)") {
    AppRig& rig = fresh_rig();
    rig.run_for(200000);
    rig.freeze_for(30000);
    CHECK(!rig.board.dog.expired());  // half the timeout: a long pass, not a hang
    rig.run_for(20000);
    rig.freeze_for(70000);
    CHECK(rig.board.dog.expired());
    rig.run_for(20000);
    CHECK_EQ(rig.board.dog.late_feeds, 1u);
}

TEST_CASE("app watchdog: a watchdog reset shows as WATCHDOG_RESET in HELLO_REPLY and STATUS") {
    AppRig& rig = fresh_rig(false);
    rig.board.boot.reset_cause = 4;  // the board's code for its loop watchdog
    rig.board.boot.watchdog_reset = true;
    rig.board.boot.fault_type = 8;  // the early warning recorded where the loop was
    rig.board.boot.fault_pc = 0x08005ABCu;
    rig.begin();
    rig.run_for(300000);
    rig.open_session();
    CHECK_EQ(rig.view.last_hello.reset_cause, 4);
    CHECK_EQ(rig.view.last_hello.crash_pc, 0x08005ABCu);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kWatchdogReset) != 0);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kCrashReset) == 0);
    rig.run_for(300000);
    CHECK((rig.view.last_status.fault_bits & proto::FaultBit::kWatchdogReset) != 0);
    CHECK((rig.view.last_status.fault_latched & proto::FaultBit::kWatchdogReset) != 0);
    // Not severe: after the reset the arm holds (boot_torque HOLD) and takes commands.
    CHECK(rig.app.mode() == proto::Mode::kHold);
    // Reported until the host clears it.
    proto::ClearFaults c;
    c.mask = proto::FaultBit::kWatchdogReset;
    rig.send(c);
    rig.run_for(300000);
    CHECK((rig.view.last_status.fault_bits & proto::FaultBit::kWatchdogReset) == 0);
    CHECK((rig.view.last_status.fault_latched & proto::FaultBit::kWatchdogReset) == 0);
}

TEST_CASE("app watchdog: a crash record is CRASH_RESET, a plain start neither") {
    {
        AppRig& rig = fresh_rig(false);
        rig.board.boot.fault_type = 1;  // HardFault
        rig.board.boot.reset_cause = 2;
        rig.begin();
        CHECK((rig.app.faults_latched() & proto::FaultBit::kCrashReset) != 0);
        CHECK((rig.app.faults_latched() & proto::FaultBit::kWatchdogReset) == 0);
    }
    {
        AppRig& rig = fresh_rig();
        CHECK((rig.app.faults_latched() &
               (proto::FaultBit::kCrashReset | proto::FaultBit::kWatchdogReset)) == 0);
    }
}
