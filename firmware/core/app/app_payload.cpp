// The payload: what the wrench model and the preview use over time (the schedule: m3_kg, the
// PAYLOAD_EVENTs the host sends ahead of a pick-up or release), the online estimate from
// joint 2's holding torque, payload_source, and PAYLOAD.
#include <cmath>

#include "core/app/app.hpp"
#include "core/dxl/joint.hpp"

namespace uavarm::app {

using proto::NackCode;
using proto::PayloadEstimateState;
using proto::PayloadEventKind;
using proto::PayloadSource;

namespace {

// An event is taken at most this far ahead; one this late (the host's clock map was off, the
// command was retried) takes effect on arrival, an older one is refused.
constexpr int64_t kMaxLeadUs = 60000000;
constexpr int64_t kMaxLateUs = 1000000;
// Still: joint 2's reads of a window within this many ticks of each other (0.22 deg at the
// joint). Joint 1 turns about the vertical and holds no weight: its flicker by a tick (the
// UAV's yaw jerks on its servo) does not matter, nor does a filtered rate's spike at each
// tick flip ...
constexpr uint16_t kStillTicks = 2;
// ... for this long, and this long after a payload event took effect (the servo settles
// under its new load): the tracking lag and the transient are no holding torque.
constexpr uint64_t kSettleUs = 300000;
constexpr uint16_t kMinWindowReads = 5;  // of the ~20 joint-2 reads in a 50 ms window
// payload_source ESTIMATED*: the payload in use follows the estimate in steps of at least
// this much, at most this often (each step starts the preview over: ~300k instructions).
constexpr float kAdoptStepKg = 0.02f;
constexpr uint64_t kAdoptIntervalUs = 500000;

float clamp(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

const proto::ParamInfo& m3_info() { return proto::kParams[proto::params::kM3KgIndex]; }
const proto::ParamInfo& radius_info() {
    return proto::kParams[proto::params::kPayloadRadiusMIndex];
}

}  // namespace

void App::take_payload_params(const arm::ArmParams& arm, uint64_t now_us, bool boot) {
    payload_.configure(arm);  // the geometry and the other masses; the slots keep their payloads
    if (boot) {
        payload_.reset(arm.m3_kg, arm.payload_radius_m);
    } else if (arm.m3_kg != pay_.param_kg || arm.payload_radius_m != pay_.param_radius_m) {
        change_payload_now(arm.m3_kg, arm.payload_radius_m, now_us);
    } else {
        return;
    }
    pay_.param_kg = pay_.configured_kg = arm.m3_kg;
    pay_.param_radius_m = pay_.configured_radius_m = arm.payload_radius_m;
    payload_est_.reset(arm.m3_kg, now_us);
}

void App::change_payload_now(float mass_kg, float radius_m, uint64_t now_us) {
    payload_.set_now(mass_kg, radius_m, now_us);
    pay_.latest_is_event = false;
    pay_.changes++;
    pay_.last_change_us = now_us;
}

void App::apply_payload_events(uint64_t now_us) {
    // Corrections (CORRECT) among the due ones are changes of the payload in use, not events:
    // the weight did not change, only what the firmware knows of it.
    int corrections = 0;
    for (int i = 0; i < payload_.pending() && payload_.pending_at(i).t_us <= now_us; ++i)
        if (payload_.pending_at(i).tag == static_cast<uint8_t>(PayloadEventKind::kCorrect)) ++corrections;
    const int n = payload_.advance(now_us);
    if (n == 0) return;
    const arm::PayloadSchedule::Slot& s = payload_.in_use();
    const bool correction = s.tag == static_cast<uint8_t>(PayloadEventKind::kCorrect);
    pay_.events_applied = static_cast<uint16_t>(pay_.events_applied + n - corrections);
    pay_.changes = static_cast<uint16_t>(pay_.changes + n);
    pay_.latest_is_event = !correction;
    pay_.last_change_us = s.t_us;
    if (!correction) {
        pay_.event_us = s.t_us;  // the load moved: let it settle before the next window
        pay_.last_kind = static_cast<PayloadEventKind>(s.tag);
    }
    // The event is the configuration from now on, and the estimator's new prior.
    pay_.configured_kg = s.mass_kg;
    pay_.configured_radius_m = s.radius_m;
    payload_est_.reset(s.mass_kg, now_us);
    pay_.window_reads = 0;  // the window straddles the change
    pay_.window_tick_sum = 0;
    pay_.window_load_sum = 0;
    pay_.window_tick_min = 0xFFFF;
    pay_.window_tick_max = 0;
}

NackCode App::on_payload_event(const proto::PayloadEvent& m, Incoming& in) {
    const int bad = proto::first_nonfinite_field(m);
    if (bad >= 0) {
        in.detail = static_cast<uint16_t>(bad);
        return NackCode::kNotFinite;
    }
    if (!proto::is_valid(m.timing) || !proto::is_valid(m.kind) || m.kind == PayloadEventKind::kNone) {
        in.detail = proto::is_valid(m.timing) ? 2 : 1;  // the field: kind or timing
        return NackCode::kBadValue;
    }
    if (m.kind == PayloadEventKind::kCancel) {
        payload_.cancel_pending();
        return kAccepted;
    }
    in.detail = 3;  // mass_kg
    if (m.mass_kg < m3_info().min_value || m.mass_kg > m3_info().max_value) return NackCode::kOverLimit;
    if ((m.kind == PayloadEventKind::kPickUp && !(m.mass_kg > 0.0f)) ||
        (m.kind == PayloadEventKind::kRelease && m.mass_kg != 0.0f))
        return NackCode::kBadValue;
    in.detail = 4;  // radius_m
    if (m.radius_m < radius_info().min_value || m.radius_m > radius_info().max_value)
        return NackCode::kOverLimit;
    // When, as a signed distance from now (the firmware clock modulo 2^32 wraps every 71.6
    // minutes; the difference of two u32 times read as i32 is right within +-35 minutes).
    const uint64_t now_us = in.now_us;
    const int64_t ahead_us =
        m.timing == proto::PayloadTiming::kAtTime
            ? static_cast<int64_t>(static_cast<int32_t>(m.t_us - static_cast<uint32_t>(now_us)))
            : static_cast<int64_t>(m.t_us);
    in.detail = 0;  // t_us
    if (ahead_us > kMaxLeadUs || ahead_us < -kMaxLateUs) return NackCode::kOverLimit;
    const uint64_t at_us = ahead_us <= 0 ? now_us : now_us + static_cast<uint64_t>(ahead_us);
    if (!payload_.schedule(at_us, m.mass_kg, m.radius_m, static_cast<uint8_t>(m.kind)))
        return NackCode::kBusy;
    return kAccepted;
}

void App::task_payload(uint64_t now_us) {
    estimate_payload(now_us);
    adopt_payload_estimate(now_us);
    if (app_.payload_hz != 0 && now_us >= pay_.next_send_us) send_payload(now_us);
}

void App::estimate_payload(uint64_t now_us) {
    // The window since the last run: joint 2's reads while the plan rested.
    const uint16_t reads = pay_.window_reads;
    const uint32_t tick_sum = pay_.window_tick_sum;
    const int32_t load_sum = pay_.window_load_sum;
    const bool steady = reads >= kMinWindowReads &&
                        pay_.window_tick_max - pay_.window_tick_min <= kStillTicks;
    const bool had_window = pay_.window_open;
    pay_.window_reads = 0;
    pay_.window_tick_sum = 0;
    pay_.window_load_sum = 0;
    pay_.window_tick_min = 0xFFFF;
    pay_.window_tick_max = 0;

    const dxl::Measured& m = servos_.measured();
    const bool holding = torque_wanted_ && servos_.torque_on() && servos_.ready() &&
                         m.joint[0].valid && m.joint[1].valid && est_[0].valid() &&
                         est_[1].valid() && (faults_latched_ & kSevereFaults) == 0;
    const bool resting = holding && arm::Trajectory::at_rest(last_plan_);
    pay_.window_open = resting;  // the next window gathers while the plan rests
    const bool still = resting && had_window && steady;
    if (!still) {
        pay_.state = holding ? PayloadEstimateState::kMoving : PayloadEstimateState::kOff;
        pay_.still_since_us = 0;
        return;
    }
    if (pay_.still_since_us == 0) pay_.still_since_us = now_us;
    const uint64_t settling_from =
        pay_.event_us > pay_.still_since_us ? pay_.event_us : pay_.still_since_us;
    if (now_us < settling_from + kSettleUs) {
        pay_.state = PayloadEstimateState::kMoving;  // settling
        return;
    }
    const float n = static_cast<float>(reads);
    const dxl::JointConfig& j2 = servos_.config().joint[1];
    const float theta2_rad = dxl::mean_tick_to_joint_rad(j2, static_cast<float>(tick_sum) / n);
    const float torque_nm = dxl::load_units_to_joint_torque_nm(j2, static_cast<float>(load_sum) / n);
    const arm::ArmParams& p = traj_.params();
    const bool observed =
        payload_est_.update(theta2_rad, torque_nm, 0.5f * p.m2_kg * p.l2_m, p.l2_m, now_us);
    pay_.state = observed ? PayloadEstimateState::kUpdating : PayloadEstimateState::kNotObservable;
}

void App::adopt_payload_estimate(uint64_t now_us) {
    const arm::PayloadSchedule::Slot& use = payload_.in_use();
    if (app_.payload_source == PayloadSource::kConfigured) {
        // Back from an estimated source: the configured payload again, exactly.
        if (use.mass_kg != pay_.configured_kg || use.radius_m != pay_.configured_radius_m)
            change_payload_now(pay_.configured_kg, pay_.configured_radius_m, now_us);
        return;
    }
    if (payload_est_.samples() == 0) return;  // nothing learnt since the last (re)start
    if (app_.payload_source == PayloadSource::kEstimatedWhenConfident && !payload_est_.confident())
        return;
    const float want = clamp(payload_est_.mass_kg(), m3_info().min_value, m3_info().max_value);
    if (std::fabs(want - use.mass_kg) <= kAdoptStepKg) return;
    if (pay_.last_adopt_us != 0 && now_us - pay_.last_adopt_us < kAdoptIntervalUs) return;
    pay_.last_adopt_us = now_us;
    change_payload_now(want, use.radius_m, now_us);
}

void App::send_payload(uint64_t now_us) {
    const uint64_t period_us = 1000000u / app_.payload_hz;
    pay_.next_send_us += period_us;
    if (pay_.next_send_us <= now_us) pay_.next_send_us = now_us + period_us;
    const arm::PayloadSchedule::Slot& use = payload_.in_use();
    proto::Payload p;
    p.t_us = static_cast<uint32_t>(now_us);
    p.source = app_.payload_source;
    p.in_use_kg = use.mass_kg;
    p.in_use_radius_m = use.radius_m;
    p.configured_kg = pay_.configured_kg;
    p.payload_rev = static_cast<uint16_t>(payload_.revision());
    p.changes = pay_.changes;
    p.last_change_us = static_cast<uint32_t>(pay_.last_change_us);
    p.last_event_kind = pay_.last_kind;
    p.events_applied = pay_.events_applied;
    p.events_pending = static_cast<uint8_t>(payload_.pending());
    if (payload_.pending() > 0) {
        p.next_event_us = static_cast<uint32_t>(payload_.pending_at(0).t_us);
        p.next_event_kg = payload_.pending_at(0).mass_kg;
        p.next_event_kind = static_cast<PayloadEventKind>(payload_.pending_at(0).tag);
    }
    p.estimate_kg = payload_est_.mass_kg();
    p.estimate_sigma_kg = payload_est_.sigma_kg();
    p.estimate_state = pay_.state;
    p.estimate_confident = payload_est_.confident() ? 1 : 0;
    p.estimate_samples = payload_est_.samples();
    p.estimate_restarts = payload_est_.restarts();
    p.hold_sin_theta2 = payload_est_.last_abs_sin();
    session_.send(p);
}

}  // namespace uavarm::app
