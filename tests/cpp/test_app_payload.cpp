// The payload in the application: PAYLOAD_EVENTs scheduled ahead enter the preview and the
// wrench at their time; the online estimate from joint 2's Present Load; PAYLOAD.
#include <cmath>

#include "app/app_rig.hpp"
#include "core/arm/dynamics.hpp"
#include "core/dxl/joint.hpp"
#include "testing.hpp"

using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;
namespace arm = uavarm::arm;
namespace dxl = uavarm::dxl;

namespace {

constexpr float kReachTheta1 = 0.785f;
constexpr float kReachTheta2 = arm::kPi - 0.61f;  // 35 deg off the vertical

void set_param(AppRig& rig, proto::ParamId id, float value) {
    proto::SetParam p;
    p.param_id = static_cast<uint16_t>(id);
    p.value = value;
    rig.send(p);
    rig.run_for(20000);
}

// Session, torque, an empty arm reached out and resting.
void reach_out(AppRig& rig) {
    rig.run_for(100000);
    rig.open_session();
    set_param(rig, proto::ParamId::kM3Kg, 0.0f);
    rig.torque_on();
    proto::SetJointTarget out;
    out.joint_angle_rad[0] = kReachTheta1;
    out.joint_angle_rad[1] = kReachTheta2;
    rig.send(out);
    rig.run_for(3000000);
}

proto::PayloadEvent event(proto::PayloadEventKind kind, float mass_kg, uint32_t t_us,
                          proto::PayloadTiming timing = proto::PayloadTiming::kAfterDelay) {
    proto::PayloadEvent e;
    e.t_us = t_us;
    e.timing = timing;
    e.kind = kind;
    e.mass_kg = mass_kg;
    e.radius_m = 0.0f;
    return e;
}

// The Present Load register the joint-2 servo reports holding a payload of m3_kg at theta2.
uint16_t holding_load_raw(AppRig& rig, float theta2_rad, float m3_kg) {
    const arm::ArmParams p = rig.app.params().arm();
    const float tau = -arm::kGravity * std::sin(theta2_rad) * (0.5f * p.m2_kg * p.l2_m + m3_kg * p.l2_m);
    const float per_unit = dxl::load_units_to_joint_torque_nm(rig.app.servos().config().joint[1], 1.0f);
    const long units = std::lround(tau / per_unit);
    const uint16_t magnitude = static_cast<uint16_t>(units < 0 ? -units : units);
    return static_cast<uint16_t>(magnitude | (units < 0 ? 1024 : 0));
}

}  // namespace

TEST_CASE("app payload: a pick-up announced ahead is in the preview, then in the wrench") {
    AppRig& rig = fresh_rig();
    reach_out(rig);
    REQUIRE(rig.app.mode() == proto::Mode::kHold);
    const proto::Wrench before = rig.view.last_wrench;
    CHECK_EQ(before.payload_kg, 0.0f);
    const uint16_t changes0 = before.payload_changes;
    const uint16_t events0 = before.payload_events;
    const int acks = rig.view.acks;
    const uint16_t rev0 = rig.view.last_preview.payload_rev;
    rig.send(event(proto::PayloadEventKind::kPickUp, 0.4f, 250000));
    const uint64_t sent_us = rig.board.fake_clock.t_us;
    // The first second chunk (samples 16..31: 160..310 ms ahead) of the new schedule.
    for (int i = 0; i < 200; ++i) {
        rig.run_for(1000);
        if (rig.view.last_preview.payload_rev != rev0 && rig.view.last_preview.start_index == 16) break;
    }
    const proto::WrenchPreview pv = rig.view.last_preview;
    rig.run_for(120000);
    CHECK_EQ(rig.view.acks, acks + 1);
    // PAYLOAD says what is coming.
    const proto::Payload& pl = rig.view.last_payload;
    CHECK_EQ(pl.events_pending, 1);
    CHECK_EQ(pl.next_event_kg, 0.4f);
    CHECK(pl.next_event_us >= sent_us + 250000 && pl.next_event_us < sent_us + 252000);
    CHECK_EQ(pl.in_use_kg, 0.0f);
    const uint64_t pick_us = pl.next_event_us;
    // The newest preview covers the pick-up and is of the schedule that holds it: before its
    // time the empty arm, from it on 0.4 kg more weight.
    CHECK_EQ(pv.payload_rev, pl.payload_rev);
    REQUIRE(pv.start_index == 16);
    const uint64_t chunk_t0 = pv.t0_us + 16u * pv.dt_us;
    int stepped = 0;
    for (int k = 0; k < pv.count; ++k) {
        const uint64_t t = chunk_t0 + static_cast<uint64_t>(k) * pv.dt_us;
        const float fz = pv.force_b_n[3 * k + 2];
        if (t < pick_us) {
            CHECK_NEAR(fz, before.planned.force_b_n[2], 1e-4f);
        } else {
            CHECK_NEAR(fz, before.planned.force_b_n[2] - 0.4f * arm::kGravity, 1e-3f);
            stepped++;
        }
    }
    CHECK(stepped > 0 && stepped < pv.count);
    const float preview_after_fz = pv.force_b_n[3 * (pv.count - 1) + 2];
    const float preview_after_mx = pv.torque_b_nm[3 * (pv.count - 1)];
    // After the pick-up the wrench has the payload (both halves), as the preview promised.
    rig.run_for(250000);
    const proto::Wrench& w = rig.view.last_wrench;
    CHECK(w.t_us > pick_us);
    CHECK_EQ(w.payload_kg, 0.4f);
    CHECK_EQ(w.payload_changes, changes0 + 1);
    CHECK_EQ(w.payload_events, events0 + 1);
    CHECK_EQ(w.payload_rev, pl.payload_rev);  // taking effect is not a new schedule
    CHECK_NEAR(w.planned.force_b_n[2], preview_after_fz, 1e-3f);
    CHECK_NEAR(w.measured.force_b_n[2], preview_after_fz, 2e-3f);
    CHECK_NEAR(w.planned.torque_b_nm[0], preview_after_mx, 2e-3f);
    const proto::Payload& after = rig.view.last_payload;
    CHECK_EQ(after.in_use_kg, 0.4f);
    CHECK_EQ(after.configured_kg, 0.4f);
    CHECK_EQ(after.events_pending, 0);
    CHECK_EQ(after.events_applied, 1);
    CHECK(after.last_event_kind == proto::PayloadEventKind::kPickUp);
    CHECK_EQ(after.last_change_us, static_cast<uint32_t>(pick_us));
    CHECK_EQ(after.estimate_kg, 0.4f);  // the event is the estimator's new prior
    // Release it again right away (a delay of 0: at once).
    rig.send(event(proto::PayloadEventKind::kRelease, 0.0f, 0));
    rig.run_for(50000);
    CHECK_EQ(rig.view.last_wrench.payload_kg, 0.0f);
    CHECK_EQ(rig.view.last_wrench.payload_events, events0 + 2);
}

TEST_CASE("app payload: PAYLOAD_EVENT refusals, the pending limit and CANCEL") {
    AppRig& rig = fresh_rig();
    reach_out(rig);
    const auto nack_of = [&](const proto::PayloadEvent& e) {
        const int n = rig.view.nacks;
        rig.send(e);
        rig.run_for(10000);
        return rig.view.nacks == n + 1 ? rig.view.last_nack.code : proto::NackCode{};
    };
    using K = proto::PayloadEventKind;
    CHECK(nack_of(event(K::kNone, 0.2f, 1000)) == proto::NackCode::kBadValue);
    CHECK(nack_of(event(K::kPickUp, 0.0f, 1000)) == proto::NackCode::kBadValue);
    CHECK(nack_of(event(K::kRelease, 0.1f, 1000)) == proto::NackCode::kBadValue);
    CHECK(nack_of(event(K::kPickUp, 6.0f, 1000)) == proto::NackCode::kOverLimit);
    CHECK_EQ(rig.view.last_nack.detail, 3);
    CHECK(nack_of(event(K::kPickUp, NAN, 1000)) == proto::NackCode::kNotFinite);
    CHECK(nack_of(event(K::kPickUp, 0.2f, 61000000)) == proto::NackCode::kOverLimit);
    CHECK_EQ(rig.view.last_nack.detail, 0);
    const uint32_t now = static_cast<uint32_t>(rig.board.fake_clock.t_us);
    CHECK(nack_of(event(K::kPickUp, 0.2f, now - 2000000, proto::PayloadTiming::kAtTime)) ==
          proto::NackCode::kOverLimit);
    // Slightly late at a firmware time: taken at once.
    const int acks = rig.view.acks;
    rig.send(event(K::kChange, 0.05f, now - 1000, proto::PayloadTiming::kAtTime));
    rig.run_for(20000);
    CHECK_EQ(rig.view.acks, acks + 1);
    CHECK_EQ(rig.view.last_wrench.payload_kg, 0.05f);
    // Four pending at most.
    for (int i = 0; i < 4; ++i) rig.send(event(K::kChange, 0.1f + 0.1f * i, 5000000 + 1000 * i));
    rig.run_for(20000);
    CHECK(nack_of(event(K::kChange, 0.3f, 6000000)) == proto::NackCode::kBusy);
    rig.run_for(100000);
    CHECK_EQ(rig.view.last_payload.events_pending, 4);
    rig.send(event(K::kCancel, 0.0f, 0));
    rig.run_for(150000);
    CHECK_EQ(rig.view.last_payload.events_pending, 0);
    rig.run_for(5000000);
    CHECK_EQ(rig.view.last_wrench.payload_kg, 0.05f);
}

TEST_CASE("app payload: the estimate from joint 2's Present Load, adopted when asked") {
    AppRig& rig = fresh_rig();
    reach_out(rig);
    // The gripper holds 0.3 kg nobody told the firmware about (it is told 0 kg).
    rig.board.servo2.load_raw = holding_load_raw(rig, kReachTheta2, 0.3f);
    rig.run_for(1000000);
    const proto::Payload& p = rig.view.last_payload;
    CHECK(p.estimate_state == proto::PayloadEstimateState::kUpdating);
    CHECK(p.source == proto::PayloadSource::kConfigured);
    CHECK_NEAR(p.estimate_kg, 0.3f, 0.01f);
    CHECK(p.estimate_confident == 1);
    CHECK_NEAR(p.hold_sin_theta2, std::sin(0.61f), 0.01f);
    CHECK_EQ(p.in_use_kg, 0.0f);  // configured: not used
    const uint16_t changes = rig.view.last_wrench.payload_changes;
    const uint16_t events = rig.view.last_wrench.payload_events;
    const uint16_t rev = p.payload_rev;
    // Estimated: the wrench model follows the estimate (a change of its own, not an event).
    set_param(rig, proto::ParamId::kPayloadSource, 1.0f);
    rig.run_for(300000);
    CHECK(rig.view.last_payload.source == proto::PayloadSource::kEstimated);
    CHECK_NEAR(rig.view.last_payload.in_use_kg, 0.3f, 0.01f);
    CHECK_NEAR(rig.view.last_wrench.payload_kg, 0.3f, 0.01f);
    CHECK(rig.view.last_wrench.payload_changes > changes);
    CHECK_EQ(rig.view.last_wrench.payload_events, events);
    CHECK(rig.view.last_payload.payload_rev != rev);
    CHECK_EQ(rig.view.last_preview.payload_rev, rig.view.last_payload.payload_rev);
    // Back to configured: the configured payload again, exactly.
    set_param(rig, proto::ParamId::kPayloadSource, 0.0f);
    rig.run_for(200000);
    CHECK_EQ(rig.view.last_payload.in_use_kg, 0.0f);
    // Hanging straight down, the holding torque says nothing about the payload.
    proto::SetJointTarget down;
    down.joint_angle_rad[0] = kReachTheta1;
    down.joint_angle_rad[1] = arm::kPi;
    rig.send(down);
    rig.board.servo2.load_raw = 0;
    rig.run_for(3000000);
    CHECK(rig.view.last_payload.estimate_state == proto::PayloadEstimateState::kNotObservable);
    CHECK_NEAR(rig.view.last_payload.estimate_kg, 0.3f, 0.01f);
}

TEST_CASE("app payload: a CORRECT event is knowledge: a change of the payload, not an event") {
    AppRig& rig = fresh_rig();
    reach_out(rig);
    const proto::Wrench before = rig.view.last_wrench;
    rig.send(event(proto::PayloadEventKind::kPickUp, 0.2f, 100000));
    rig.run_for(300000);
    const uint16_t events = rig.view.last_wrench.payload_events;
    CHECK_EQ(events, before.payload_events + 1);
    const uint16_t applied = rig.view.last_payload.events_applied;
    // The host found the payload is 0.35 kg (it had been all along): announced ahead too, so
    // the previews hold it, but counted as a correction.
    const uint16_t rev = rig.view.last_preview.payload_rev;
    rig.send(event(proto::PayloadEventKind::kCorrect, 0.35f, 200000));
    rig.run_for(100000);
    CHECK(rig.view.last_preview.payload_rev != rev);
    CHECK_EQ(rig.view.last_payload.events_pending, 1);
    rig.run_for(300000);
    const proto::Wrench& w = rig.view.last_wrench;
    CHECK_EQ(w.payload_kg, 0.35f);
    CHECK_EQ(w.payload_changes, before.payload_changes + 2);
    CHECK_EQ(w.payload_events, events);  // not new weight
    const proto::Payload& p = rig.view.last_payload;
    CHECK_EQ(p.events_applied, applied);
    CHECK(p.last_event_kind == proto::PayloadEventKind::kPickUp);
    CHECK_EQ(p.configured_kg, 0.35f);  // the estimator's new prior
}
