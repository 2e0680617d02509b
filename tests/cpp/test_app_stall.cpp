// A stalled firmware loop (a board whose main loop hung for a while, a SIGSTOPped SIL process):
// after the stall the plan goes on from where it was (its time base is moved by the stall)
// instead of jumping to where wall time says it should be, and the heartbeat is judged on
// the real time since the last one before any frame queued during the stall is taken.
#include <cmath>

#include "app/app_rig.hpp"
#include "testing.hpp"

using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;

namespace {

constexpr float kJ1MaxVelRadS = proto::params::kDefaults[proto::params::kJ1MaxVelRadSIndex];

// Starts a 1.5 rad move of joint 1 and runs into its fast middle part.
void start_move(AppRig& rig) {
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 1.5f;
    t.joint_angle_rad[1] = uavarm::arm::kPi;
    rig.send(t);
    rig.run_for(700000);
    REQUIRE(rig.app.mode() == proto::Mode::kMoving);
}

// Largest change of joint 1's planned angle between consecutive JOINT_STATEs, against the
// plan's own step over the nominal interval (100 Hz).
float worst_planned_step(const AppRig& rig, int last_n) {
    float worst = 0.0f;
    for (int k = 0; k + 1 < last_n && k + 1 < rig.view.js_count; ++k) {
        const float d = std::fabs(rig.view.js_back(k).planned_angle_rad[0] -
                                  rig.view.js_back(k + 1).planned_angle_rad[0]);
        if (d > worst) worst = d;
    }
    return worst;
}

uint16_t goal_tick(const AppRig& rig) { return rig.board.servo1.get16(30); }

}  // namespace

TEST_CASE("app stall: after a 0.3 s freeze mid-move the setpoint goes on, no jump") {
    AppRig& rig = fresh_rig();
    start_move(rig);
    const float before = rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0];
    const uint16_t goal_before = goal_tick(rig);
    const int js_before = rig.view.js_count;
    rig.freeze_for(300000);
    rig.run_for(3000);  // the first passes after the stall
    const float after = rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0];
    // Wall time would have put the plan ~0.5 rad further (24 deg seen on the board).
    CHECK(std::fabs(after - before) < kJ1MaxVelRadS * 0.006f);
    CHECK(std::abs(static_cast<int>(goal_tick(rig)) - static_cast<int>(goal_before)) <= 3);
    rig.run_for(100000);
    const int js_new = rig.view.js_count - js_before;
    // Consecutive JOINT_STATEs across the stall: the plan's step over 10 ms (and a late pass).
    CHECK(worst_planned_step(rig, js_new + 1) <= kJ1MaxVelRadS * 0.02f + 1e-3f);
}

TEST_CASE("app stall: heartbeats queued during a 0.3 s freeze do not rescue the session") {
    AppRig& rig = fresh_rig();
    start_move(rig);
    rig.freeze_for(300000);  // > 250 ms; the host heartbeats at 20 Hz throughout
    rig.run_for(1000);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kHeartbeatTimeout) != 0);
    CHECK(!rig.app.session().open());
    CHECK(rig.app.mode() == proto::Mode::kFault);
    // The queued HEARTBEATs were refused: no session any more.
    rig.run_for(20000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    // It decelerates from where the plan was, within the limits: no jump either.
    rig.run_for(1500000);
    CHECK(worst_planned_step(rig, 150) <= kJ1MaxVelRadS * 0.02f + 1e-3f);
    CHECK(!rig.app.trajectory().busy(rig.board.fake_clock.t_us));
}

TEST_CASE("app stall: a 2 s freeze: HEARTBEAT_TIMEOUT, and the plan goes on from where it was") {
    AppRig& rig = fresh_rig();
    start_move(rig);
    const float before = rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0];
    rig.freeze_for(2000000);
    rig.run_for(2000);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kHeartbeatTimeout) != 0);
    const float after = rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0];
    CHECK(std::fabs(after - before) < kJ1MaxVelRadS * 0.006f);
}

TEST_CASE("app stall: a 0.1 s freeze keeps the session and the move ends at its target, later") {
    AppRig& rig = fresh_rig();
    start_move(rig);
    const uint64_t end_before = rig.app.trajectory().end_time_us();
    rig.freeze_for(100000);
    rig.run_for(1000);
    CHECK((rig.app.faults_latched() & proto::FaultBit::kHeartbeatTimeout) == 0);
    CHECK(rig.app.session().open());
    CHECK(rig.app.mode() == proto::Mode::kMoving);
    const uint64_t end_after = rig.app.trajectory().end_time_us();
    CHECK(end_after >= end_before + 95000 && end_after <= end_before + 100000);
    rig.run_for(3000000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    CHECK(std::fabs(rig.app.servos().measured().joint[0].angle_rad - 1.5f) < 0.01f);
    CHECK(worst_planned_step(rig, 300) <= kJ1MaxVelRadS * 0.02f + 1e-3f);
}

TEST_CASE("app stall: passes a few ms late (below the stall threshold) move the plan on wall time") {
    AppRig& rig = fresh_rig();
    start_move(rig);
    const uint64_t end_before = rig.app.trajectory().end_time_us();
    rig.freeze_for(4000);  // a busy host: not a stall
    rig.run_for(1000);
    CHECK_EQ(rig.app.trajectory().end_time_us(), end_before);
}
