// The restart policy and the boot retries, end to end on fake XL-320s: what the arm does after
// a board reset in flight, on the first boot on the bench, after CLEAR_FAULTS, and when the
// servos are powered after the board.
#include <cmath>
#include <cstring>

#include "app/app_rig.hpp"
#include "testing.hpp"

using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
using uavarm::testfakes::FakeXl320;
namespace proto = uavarm::proto;

namespace {

// Servos as a board reset in flight leaves them: configured by an earlier boot (EEPROM) and
// holding `tick` with torque on.
void servos_holding(AppRig& rig, uint16_t tick1, uint16_t tick2) {
    FakeXl320* servos[2] = {&rig.board.servo1, &rig.board.servo2};
    const uint16_t ticks[2] = {tick1, tick2};
    for (int i = 0; i < 2; ++i) {
        servos[i]->set8(5, 5);
        servos[i]->set8(17, 2);
        servos[i]->set8(24, 1);
        servos[i]->set16(30, ticks[i]);
        servos[i]->advance_to(0);
        servos[i]->advance_to(500000);
    }
}

void store_param(AppRig& rig, proto::ParamId id, float value) {
    uint8_t blob[8] = {1, 0};
    const uint16_t i = static_cast<uint16_t>(id);
    blob[2] = static_cast<uint8_t>(i);
    blob[3] = static_cast<uint8_t>(i >> 8);
    std::memcpy(blob + 4, &value, 4);
    rig.board.store.save(blob, sizeof(blob));
}

int tick_error(const FakeXl320& s, uint16_t tick) {
    return std::abs(static_cast<int>(s.get16(37)) - static_cast<int>(tick));
}

}  // namespace

TEST_CASE("app restart: a reset in flight: the servos kept holding, the new boot never lets go") {
    AppRig& rig = fresh_rig(false);
    servos_holding(rig, 600, 450);
    rig.begin();
    rig.run_for(300000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(rig.app.servos().torque_on());
    CHECK_EQ(rig.board.servo1.torque_off_writes, 0u);
    CHECK_EQ(rig.board.servo2.torque_off_writes, 0u);
    CHECK_EQ(rig.board.servo1.get8(24), 1);
    CHECK(tick_error(rig.board.servo1, 600) <= 1);
    CHECK(tick_error(rig.board.servo2, 450) <= 1);
    // The plan holds the same pose: motion from here starts where the arm is.
    const auto& m = rig.app.servos().measured();
    const auto plan = rig.app.trajectory().sample(rig.board.fake_clock.t_us);
    CHECK_NEAR(plan.theta_rad[0], m.joint[0].angle_rad, 1e-5);
    CHECK_NEAR(plan.theta_rad[1], m.joint[1].angle_rad, 1e-5);
    CHECK((rig.app.faults_latched() & uavarm::app::kSevereFaults) == 0);
}

TEST_CASE("app restart: first boot on the bench (factory servos) holds the present pose") {
    AppRig& rig = fresh_rig(false);
    rig.begin();
    rig.run_for(300000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(rig.app.servos().torque_on());
    // Configured on the way (torque was off anyway), then torque on at the present position.
    CHECK_EQ(rig.board.servo1.get8(5), 5);
    CHECK_EQ(rig.board.servo1.get8(24), 1);
    CHECK_EQ(rig.board.servo1.get16(30), rig.board.servo1.get16(37));
    CHECK_EQ(rig.board.servo2.get16(30), rig.board.servo2.get16(37));
}

TEST_CASE("app restart: boot_torque OFF turns the torque off after a restart (IDLE)") {
    AppRig& rig = fresh_rig(false);
    servos_holding(rig, 600, 450);
    store_param(rig, proto::ParamId::kBootTorque, 1.0f);
    rig.begin();
    rig.run_for(300000);
    CHECK(rig.app.params().app().boot_torque == proto::BootTorque::kOff);
    CHECK(rig.app.mode() == proto::Mode::kIdle);
    CHECK(!rig.app.servos().torque_on());
    CHECK_EQ(rig.board.servo1.get8(24), 0);
    CHECK_EQ(rig.board.servo2.get8(24), 0);
}

TEST_CASE("app restart: TORQUE 0 while BOOT still holds cancels the hold") {
    AppRig& rig = fresh_rig(false);
    rig.board.servo1.no_reply = true;  // keeps the boot going
    rig.begin();
    rig.open_session();
    rig.torque_off();
    rig.board.servo1.no_reply = false;
    rig.run_for(700000);
    CHECK(rig.app.mode() == proto::Mode::kIdle);
    CHECK(!rig.app.servos().torque_on());
}

TEST_CASE("app restart: CLEAR_FAULTS after the torque-off policy holds where the arm is") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    proto::SetParam sp;
    sp.param_id = static_cast<uint16_t>(proto::ParamId::kFaultPolicy);
    sp.value = 1.0f;  // TORQUE_OFF
    rig.send(sp);
    rig.run_for(5000);
    REQUIRE(rig.app.params().app().fault_policy == proto::FaultPolicy::kTorqueOff);
    rig.torque_on();
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 0.5f;
    t.joint_angle_rad[1] = uavarm::arm::kPi;
    rig.send(t);
    rig.run_for(1500000);
    rig.board.button = true;  // STOP_BUTTON: severe, policy torque off
    rig.run_for(50000);
    REQUIRE(rig.app.mode() == proto::Mode::kFault);
    REQUIRE(!rig.app.servos().torque_on());
    CHECK_EQ(rig.board.servo1.get8(24), 0);
    const uint16_t where = rig.board.servo1.get16(37);
    proto::ClearFaults c;
    c.mask = proto::FaultBit::kStopButton;
    const uint16_t s = rig.send(c);
    rig.run_for(30000);
    CHECK(rig.view.last_ack.ack_seq == s);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(rig.app.servos().torque_on());
    CHECK_EQ(rig.board.servo1.get8(24), 1);
    CHECK(tick_error(rig.board.servo1, where) <= 1);
    CHECK_EQ(rig.board.servo1.get16(30), where);
}

TEST_CASE("app restart: CLEAR_FAULTS of a servo fault boots the servos again and holds") {
    AppRig& rig = fresh_rig();
    rig.run_for(200000);
    rig.open_session();
    rig.torque_on();
    REQUIRE(rig.app.servos().torque_on());
    rig.board.servo2.no_reply = true;
    rig.run_for(200000);
    REQUIRE((rig.app.faults_latched() & proto::FaultBit::kServo2NoReply) != 0);
    REQUIRE(rig.app.mode() == proto::Mode::kFault);
    rig.board.servo2.no_reply = false;
    proto::ClearFaults c;
    c.mask = proto::FaultBit::kServo2NoReply;
    rig.send(c);
    rig.run_for(300000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(rig.app.servos().torque_on());
    CHECK_EQ(rig.board.servo1.torque_off_writes, 0u);  // servo 1 held throughout
    CHECK_EQ(rig.board.servo2.torque_off_writes, 0u);
    CHECK_EQ(rig.app.faults_latched() & uavarm::app::kServoFaults, 0u);
}

TEST_CASE("app boot: servos powered 3 s late: BOOT, NO_REPLY active not latched, LOG per retry") {
    AppRig& rig = fresh_rig(false);
    rig.board.servo1.no_reply = true;
    rig.board.servo2.no_reply = true;
    rig.begin();
    rig.open_session();
    rig.run_for(3000000);
    const uint32_t no_reply = proto::FaultBit::kServo1NoReply | proto::FaultBit::kServo2NoReply;
    CHECK(rig.app.mode() == proto::Mode::kBoot);
    CHECK_EQ(rig.app.faults_active() & no_reply, no_reply);
    CHECK_EQ(rig.app.faults_latched() & no_reply, 0u);
    CHECK_EQ(rig.view.last_status.fault_bits & no_reply, no_reply);
    CHECK_EQ(rig.view.last_status.fault_latched & no_reply, 0u);
    CHECK(rig.view.last_status.mode == proto::Mode::kBoot);
    // A LOG line per ping round: 10, 20, ... 320 ms, then every 500 ms.
    CHECK(rig.view.logs >= 9);
    const char* text = reinterpret_cast<const char*>(rig.view.last_log.text);
    CHECK(std::strstr(text, "not answering") != nullptr);
    CHECK(std::strstr(text, "in 500 ms") != nullptr);
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 0.3f;
    t.joint_angle_rad[1] = uavarm::arm::kPi;
    rig.send(t);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kServoFault);
    // Powered: the next round finds them; the boot ends holding the pose, nothing latched.
    rig.board.servo1.no_reply = false;
    rig.board.servo2.no_reply = false;
    rig.run_for(600000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(rig.app.servos().torque_on());
    CHECK_EQ(rig.app.faults_active() & no_reply, 0u);
    CHECK_EQ(rig.app.faults_latched() & no_reply, 0u);
}
