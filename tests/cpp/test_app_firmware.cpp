// The firmware application end to end on fake seams: real frames in and out, real
// Protocol 2.0 bytes to fake XL-320s.
#include <cmath>

#include "app/app_rig.hpp"
#include "core/arm/kinematics.hpp"
#include "testing.hpp"

using uavarm::app::App;
using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;
namespace arm = uavarm::arm;

namespace {

// Joint angles the fake servos actually sit at, through the same conversion as the firmware.
arm::JointAngles servo_joint_angles(AppRig& rig) {
    const auto& m = rig.app.servos().measured();
    return arm::JointAngles{m.joint[0].angle_rad, m.joint[1].angle_rad};
}

}  // namespace

TEST_CASE("app: boots, pings both servos and holds where they are (boot_torque HOLD)") {
    AppRig& rig = fresh_rig();
    rig.run_for(200000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(rig.app.servos().torque_on());
    CHECK_EQ(rig.board.servo1.get16(30), 512);  // the goal is where the horn was
    CHECK_EQ(rig.board.servo2.get16(30), 512);
    CHECK(rig.app.servos().boot_report().done);
    CHECK(rig.app.servos().boot_report().servo[0].answered);
    CHECK(rig.app.servos().boot_report().servo[1].answered);
    CHECK(rig.app.servos().boot_report().servo[0].model == 350);
}

TEST_CASE("app: HELLO with the right schema opens a session; a wrong one is refused") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    proto::Hello bad;
    bad.host_schema_hash = proto::kSchemaHash ^ 1u;
    rig.send(bad);
    rig.run_for(5000);
    CHECK(rig.view.hello_replies == 1);
    CHECK(rig.view.last_hello.result == proto::HelloResult::kSchemaMismatch);
    CHECK(rig.view.last_hello.schema_hash == proto::kSchemaHash);
    CHECK(!rig.app.session().open());
    proto::Torque t;
    t.enable = 0;
    rig.send(t);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    CHECK(rig.app.servos().torque_on());  // not executed: still holding from boot

    rig.board.build = 0x2E535CE6u;  // what the image's id block says
    rig.open_session();
    CHECK(rig.view.last_hello.result == proto::HelloResult::kOk);
    CHECK(rig.view.last_hello.build_id == 0x2E535CE6u);
    CHECK(rig.app.session().open());
    CHECK(rig.view.time_syncs > 0);
}

TEST_CASE("app: a Cartesian target is reached through Protocol 2.0 within 1 mm") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    CHECK(rig.app.mode() == proto::Mode::kHold);
    const arm::ArmParams p = rig.app.trajectory().params();
    const arm::JointAngles goal{0.6f, arm::kPi + 0.5f};
    const arm::Vec3 target = arm::forward_kinematics_m(p, goal);
    proto::SetCartesianTarget c;
    c.point_m_m[0] = target.x;
    c.point_m_m[1] = target.y;
    c.point_m_m[2] = target.z;
    c.ik_branch = proto::IkBranch::kNearest;
    const uint16_t s = rig.send(c);
    rig.run_for(20000);
    CHECK(rig.view.last_ack.ack_seq == s);
    CHECK(rig.app.mode() == proto::Mode::kMoving);
    rig.run_for(4000000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    const arm::Vec3 reached = arm::forward_kinematics_m(p, servo_joint_angles(rig));
    const float err = std::sqrt((reached.x - target.x) * (reached.x - target.x) +
                                (reached.y - target.y) * (reached.y - target.y) +
                                (reached.z - target.z) * (reached.z - target.z));
    CHECK(err < 0.001f);
    CHECK(rig.view.joint_states > 300);
    CHECK(rig.view.wrenches > 300);
    CHECK(rig.view.previews > 0);
    // Holding still: the measured wrench is the arm's weight, straight down.
    const float total_kg = p.m1_kg + p.m2_kg + p.m3_kg;
    CHECK_NEAR(rig.view.last_wrench.planned.force_b_n[2], -total_kg * arm::kGravity, 0.05);
}

TEST_CASE("app: bad commands are NACKed with a reason and move nothing") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    const uint32_t goal_writes_before = rig.board.servo1.goal_writes + rig.board.servo2.goal_writes;
    const uint16_t traj_before = static_cast<uint16_t>(rig.app.trajectory().queued());

    proto::SetJointTarget nan_target;
    nan_target.joint_angle_rad[0] = std::nanf("");
    nan_target.joint_angle_rad[1] = arm::kPi;
    rig.send(nan_target);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNotFinite);

    proto::SetJointTarget over;
    over.joint_angle_rad[0] = 0.0f;
    over.joint_angle_rad[1] = 1.0f;  // far outside joint 2's travel
    rig.send(over);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kOverLimit);
    CHECK(rig.view.last_nack.detail == 1);

    proto::SetCartesianTarget far;
    far.point_m_m[0] = 1.0f;  // l2 is 0.25 m
    far.point_m_m[2] = -0.1f;
    rig.send(far);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kUnreachable);

    proto::SetCartesianTarget inf_target;
    inf_target.point_m_m[2] = INFINITY;
    rig.send(inf_target);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNotFinite);

    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(static_cast<uint16_t>(rig.app.trajectory().queued()) == traj_before);
    // The holding goal may be re-sent, but it never changes.
    const auto& m = rig.app.servos().measured();
    rig.run_for(200000);
    CHECK(std::fabs(m.joint[0].angle_rad - rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0]) < 0.01f);
    (void)goal_writes_before;
    CHECK(rig.board.servo1.get16(30) == rig.board.servo1.get16(37) ||
          std::abs(static_cast<int>(rig.board.servo1.get16(30)) - static_cast<int>(rig.board.servo1.get16(37))) <= 1);
}

TEST_CASE("app: a retransmitted command is acknowledged again but runs once") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 0.3f;
    t.joint_angle_rad[1] = arm::kPi;
    const uint16_t s = rig.send(t);
    rig.run_for(5000);
    const int acks = rig.view.acks;
    const uint16_t id_after_first = rig.view.last_joint_state.trajectory_id;
    rig.run_for(15000);
    const uint16_t id_then = rig.view.last_joint_state.trajectory_id;
    rig.send_with_seq(t, s);  // same sequence, same bytes
    rig.run_for(20000);
    CHECK(rig.view.acks == acks + 1);
    CHECK(rig.view.last_ack.ack_seq == s);
    CHECK(rig.view.last_joint_state.trajectory_id == id_then);
    CHECK(rig.app.session().tx().duplicates == 1);
    (void)id_after_first;
}

TEST_CASE("app: lost heartbeat holds, closes the session and stops the preview") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 1.5f;
    t.joint_angle_rad[1] = arm::kPi;
    t.duration_s = 3.0f;
    rig.send(t);
    rig.run_for(500000);
    CHECK(rig.app.mode() == proto::Mode::kMoving);
    rig.heartbeats = false;
    rig.run_for(400000);  // > 250 ms
    CHECK((rig.app.faults_latched() & proto::FaultBit::kHeartbeatTimeout) != 0);
    CHECK(!rig.app.session().open());
    CHECK(rig.app.mode() == proto::Mode::kFault);
    const int previews = rig.view.previews;
    rig.run_for(2000000);
    CHECK(rig.view.previews == previews);
    // It decelerated and stopped well short of the 1.5 rad target.
    const float where = rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0];
    CHECK(where < 1.2f);
    CHECK(!rig.app.trajectory().busy(rig.board.fake_clock.t_us));
    // A new session ends the heartbeat fault but moves nothing by itself.
    rig.open_session();
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(std::fabs(rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0] - where) < 1e-4f);
}

TEST_CASE("app: a servo that stops answering latches a fault and blocks motion") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    rig.board.servo2.no_reply = true;
    rig.run_for(200000);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kServo2NoReply) != 0);
    CHECK(rig.app.mode() == proto::Mode::kFault);
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 0.5f;
    t.joint_angle_rad[1] = arm::kPi;
    rig.send(t);
    rig.run_for(20000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kServoFault);
    CHECK(!rig.app.trajectory().busy(rig.board.fake_clock.t_us));
}

TEST_CASE("app: an overload alert latches a hardware-error fault") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    rig.board.servo1.raise_hardware_error(0x01);  // overload bit of Hardware Error Status
    rig.run_for(200000);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kServo1HwError) != 0);
    CHECK(rig.app.mode() == proto::Mode::kFault);
}

TEST_CASE("app: garbage on the link is counted and never acted on") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_off();
    const uint8_t garbage[] = {0x13, 0x37, 0x00, 0xFF, 0x01, 0x02, 0x03, 0x00, 0x05, 0x00};
    rig.send_raw(garbage, sizeof(garbage));
    rig.run_for(10000);
    CHECK(rig.app.session().rx().rejected() >= 2);
    CHECK(!rig.app.servos().torque_on());
    // Still answering afterwards.
    rig.torque_on();
    CHECK(rig.app.servos().torque_on());
}

TEST_CASE("app: parameters: checked, read back, saved and loaded") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_off();  // LOAD and DEFAULTS change the geometry: refused with torque on
    proto::SetParam sp;
    sp.param_id = static_cast<uint16_t>(proto::ParamId::kM3Kg);
    sp.value = 0.3f;
    rig.send(sp);
    rig.run_for(5000);
    CHECK(rig.view.last_param.param_id == sp.param_id);
    CHECK_NEAR(rig.view.last_param.value, 0.3f, 1e-6);
    CHECK_NEAR(rig.app.trajectory().params().m3_kg, 0.3f, 1e-6);
    sp.value = -1.0f;
    rig.send(sp);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kOverLimit);
    sp.param_id = 0x7777;
    rig.send(sp);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kUnknownParam);

    proto::GetParam all;
    all.param_id = proto::kParamIdAll;
    const int before = rig.view.param_values;
    rig.send(all);
    rig.run_for(5000);
    CHECK(rig.view.param_values - before == static_cast<int>(proto::kParamCount));

    proto::ParamsStore save;
    save.action = proto::ParamStoreAction::kSave;
    rig.send(save);
    rig.run_for(5000);
    CHECK(rig.board.store.saves == 1);
    proto::ParamsStore defaults;
    defaults.action = proto::ParamStoreAction::kDefaults;
    rig.send(defaults);
    rig.run_for(5000);
    CHECK_NEAR(rig.app.params().arm().m3_kg, arm::ArmParams().m3_kg, 1e-6);  // the default
    proto::ParamsStore load;
    load.action = proto::ParamStoreAction::kLoad;
    rig.send(load);
    rig.run_for(5000);
    CHECK_NEAR(rig.app.params().arm().m3_kg, 0.3f, 1e-6);
}

TEST_CASE("app: ENTER_BOOTLOADER needs the magic and torques off first") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    proto::EnterBootloader e;
    e.magic = 0x12345678u;
    rig.send(e);
    rig.run_for(5000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kBadValue);
    CHECK(rig.board.bootloader_requests == 0);
    e.magic = proto::kBootloaderMagic;
    rig.send(e);
    rig.run_for(5000);
    CHECK(rig.board.bootloader_requests == 1);
}

TEST_CASE("app: a move right after TORQUE on is taken; right after TORQUE off it is refused") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    proto::Torque on;
    on.enable = 1;
    rig.send(on);
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 0.4f;
    t.joint_angle_rad[1] = arm::kPi;
    const uint16_t s = rig.send(t);  // same tick: the bus has not applied the torque yet
    rig.run_for(3000);
    CHECK(rig.view.last_ack.ack_seq == s);
    rig.run_for(1500000);
    CHECK(std::fabs(rig.app.servos().measured().joint[0].angle_rad - 0.4f) < 0.02f);

    proto::Torque off;
    off.enable = 0;
    rig.send(off);
    t.joint_angle_rad[0] = -0.4f;
    rig.send(t);
    rig.run_for(3000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kWrongMode);
    CHECK(rig.app.mode() == proto::Mode::kIdle);
}

TEST_CASE("app: every frame to the host starts with a 0x00 delimiter") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    proto::Hello h;
    h.host_schema_hash = proto::kSchemaHash;
    rig.send(h);
    rig.app.step();
    uint8_t first = 0xAA;
    CHECK(rig.board.link.to_host.pop(&first, 1) == 1);
    CHECK(first == 0x00);
}
