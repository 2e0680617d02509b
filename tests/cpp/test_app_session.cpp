// The session and the command record across a session's end (issue 20): a retry of a
// command that ran is answered with its recorded outcome even after the heartbeat timeout
// closed the session; a new command without a session is refused NO_SESSION and runs
// nothing; and the record is one session's, so a host that restarted (HELLO, new random
// first sequence) never gets an old answer for a sequence number that meets an old one.
#include "app/app_rig.hpp"
#include "testing.hpp"

using uavarm::app::kNoSessionNotRun;
using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;
namespace params = uavarm::proto::params;

namespace {

proto::SetJointTarget joint_target(float theta1_rad) {
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = theta1_rad;
    t.joint_angle_rad[1] = uavarm::arm::kPi;
    t.duration_s = 1.0f;
    return t;
}

proto::SetParam status_rate(float hz) {
    proto::SetParam p;
    p.param_id = proto::kParams[params::kStatusHzIndex].id;
    p.value = hz;
    return p;
}

float status_hz(const AppRig& rig) { return rig.app.params().value_at(params::kStatusHzIndex); }

// Lets the heartbeat lapse until the firmware closes the session.
void lose_session(AppRig& rig) {
    rig.heartbeats = false;
    rig.run_for(400000);  // > heartbeat_timeout_ms 250
    REQUIRE(!rig.app.session().open());
    REQUIRE((rig.app.faults_latched() & proto::FaultBit::kHeartbeatTimeout) != 0);
}

}  // namespace

TEST_CASE("app session: after the heartbeat timeout a retry gets its recorded ACK, no NO_SESSION") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    const proto::SetJointTarget t = joint_target(0.4f);
    const uint16_t s = rig.send(t);
    rig.run_for(20000);
    REQUIRE(rig.view.last_ack.ack_seq == s);  // it ran; say its ACK was lost on the way
    const int queued = rig.app.trajectory().queued();
    const uint16_t trajectory = rig.view.last_joint_state.trajectory_id;
    lose_session(rig);

    const int acks = rig.view.acks;
    const int nacks = rig.view.nacks;
    rig.send_with_seq(t, s);  // the host's retry: same sequence, same bytes
    rig.run_for(20000);
    CHECK(rig.view.acks == acks + 1);
    CHECK(rig.view.last_ack.ack_seq == s);
    CHECK(rig.view.nacks == nacks);  // no NO_SESSION for it
    CHECK(rig.app.session().tx().duplicates == 1);
    CHECK(rig.view.last_joint_state.trajectory_id == trajectory);  // not run again
    CHECK(rig.app.trajectory().queued() <= queued);
}

TEST_CASE("app session: a recorded NACK is answered again after the session closed") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    const proto::SetJointTarget far = joint_target(9.0f);  // beyond joint 1's limit
    const uint16_t s = rig.send(far);
    rig.run_for(20000);
    REQUIRE(rig.view.last_nack.code == proto::NackCode::kOverLimit);
    lose_session(rig);
    rig.send_with_seq(far, s);
    rig.run_for(20000);
    CHECK(rig.view.last_nack.nack_seq == s);
    CHECK(rig.view.last_nack.code == proto::NackCode::kOverLimit);  // its answer, not NO_SESSION
    CHECK(rig.view.last_nack.detail == 0);
}

TEST_CASE("app session: a new command without a session is NO_SESSION, not run, and says so") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    rig.send(joint_target(0.2f));
    rig.run_for(20000);
    lose_session(rig);
    rig.run_for(1500000);  // the hold policy's deceleration is over
    const int queued = rig.app.trajectory().queued();
    const uint16_t trajectory = rig.view.last_joint_state.trajectory_id;
    const float where = rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0];
    const int param_values = rig.view.param_values;

    const uint16_t move = rig.send(joint_target(-0.5f));
    rig.run_for(20000);
    CHECK(rig.view.last_nack.nack_seq == move);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    CHECK(rig.view.last_nack.detail == kNoSessionNotRun);
    const uint16_t set = rig.send(status_rate(7.0f));
    rig.run_for(20000);
    CHECK(rig.view.last_nack.nack_seq == set);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    CHECK(rig.view.last_nack.detail == kNoSessionNotRun);

    rig.run_for(500000);
    CHECK(rig.view.param_values == param_values);
    CHECK(status_hz(rig) != 7.0f);
    CHECK(rig.app.trajectory().queued() == queued);
    CHECK(rig.view.last_joint_state.trajectory_id == trajectory);
    CHECK(rig.app.trajectory().sample(rig.board.fake_clock.t_us).theta_rad[0] == where);
    CHECK(rig.app.session().tx().duplicates == 0);
}

TEST_CASE("app session: a firmware with no session since it started cannot vouch (detail 0)") {
    AppRig& rig = fresh_rig();  // a restart: whatever ran before it is forgotten
    rig.run_for(100000);
    rig.send(status_rate(7.0f));
    rig.run_for(20000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    CHECK(rig.view.last_nack.detail == 0);
    CHECK(status_hz(rig) != 7.0f);
}

TEST_CASE("app session: a frame older than a dropped record entry is not vouched for") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    const uint16_t first = rig.send(status_rate(6.0f));
    rig.run_for(10000);
    for (size_t i = 0; i < proto::SeqDeduper::kSlots; ++i) {  // pushes the first one out
        rig.send(status_rate(static_cast<float>(8 + i % 2)));
        rig.run_for(10000);
    }
    lose_session(rig);
    const int param_values = rig.view.param_values;
    rig.send_with_seq(status_rate(6.0f), first);  // may have run: its entry is gone
    rig.run_for(20000);
    CHECK(rig.view.last_nack.nack_seq == first);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    CHECK(rig.view.last_nack.detail == 0);
    rig.send(status_rate(6.0f));  // newer than all of them: did not run
    rig.run_for(20000);
    CHECK(rig.view.last_nack.code == proto::NackCode::kNoSession);
    CHECK(rig.view.last_nack.detail == kNoSessionNotRun);
    CHECK(rig.view.param_values == param_values);
}

TEST_CASE("app session: a restarted host's sequence meeting an old one runs (timed-out session)") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    const proto::SetParam seven = status_rate(7.0f);
    const uint16_t s = rig.send(seven);
    rig.run_for(20000);
    rig.send(status_rate(9.0f));
    rig.run_for(20000);
    REQUIRE(status_hz(rig) == 9.0f);
    lose_session(rig);

    // A new host: HELLO, then by chance the old sequence with the very same bytes.
    rig.open_session();
    REQUIRE(rig.app.session().open());
    const int param_values = rig.view.param_values;
    const int acks = rig.view.acks;
    rig.send_with_seq(seven, s);
    rig.run_for(20000);
    CHECK(rig.view.acks == acks + 1);
    CHECK(rig.view.last_ack.ack_seq == s);
    CHECK(rig.view.param_values == param_values + 1);  // executed: PARAM_VALUE, then ACK
    CHECK(status_hz(rig) == 7.0f);  // an old answer would have left 9
    CHECK(rig.app.session().tx().duplicates == 0);
}

TEST_CASE("app session: a HELLO while a session is open starts a new one (host restarted fast)") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    const proto::SetJointTarget t = joint_target(0.5f);
    const uint16_t s = rig.send(t);
    rig.run_for(1500000);  // moved there
    rig.send(joint_target(0.0f));
    rig.run_for(1500000);  // and back
    const uint16_t trajectory = rig.view.last_joint_state.trajectory_id;

    rig.open_session();  // within the heartbeat timeout: the old session never closed
    rig.send_with_seq(t, s);
    rig.run_for(20000);
    CHECK(rig.view.last_ack.ack_seq == s);
    CHECK(rig.view.last_joint_state.trajectory_id == static_cast<uint16_t>(trajectory + 1));
    CHECK(rig.app.mode() == proto::Mode::kMoving);  // it runs: no stale ACK
    CHECK(rig.app.session().tx().duplicates == 0);
}
