// Telemetry: JOINT_STATE, WRENCH, WRENCH_PREVIEW and STATUS, each a task of the table.
#include "core/app/app.hpp"

namespace uavarm::app {

using proto::FaultBit;

namespace {

constexpr uint32_t kPreviewWrenchUs = 200;  // one preview sample: ~9k instructions
constexpr uint32_t kPreviewSendUs = 500;    // both frames of a 32-sample preview: 11-24k
// The preview task runs at the trajectory rate and computes at most this many new wrenches
// per run, so a replan's whole new 32-sample window takes about 11 runs (22 ms) instead of one
// 5 ms block; it sends at its own rate whenever the window is complete.
constexpr int kPreviewWrenchesPerRun = 3;

void put3(float* out, arm::Vec3 v) {
    out[0] = v.x;
    out[1] = v.y;
    out[2] = v.z;
}

void put6(float* out, const arm::Sym3& t) {
    out[0] = t.xx;
    out[1] = t.yy;
    out[2] = t.zz;
    out[3] = t.xy;
    out[4] = t.xz;
    out[5] = t.yz;
}

}  // namespace

void App::task_joint_state(uint64_t now_us) {
    if (app_.joint_state_hz == 0) return;
    const dxl::Measured& m = servos_.measured();
    proto::JointState js;
    const uint64_t t = telemetry_t_us(now_us);
    js.t_us = static_cast<uint32_t>(t);
    const arm::JointState at_sample = traj_.sample(t);
    for (int j = 0; j < 2; ++j) {
        js.measured_angle_rad[j] = est_[j].valid() ? m.joint[j].angle_rad : 0.0f;
        js.measured_rate_rad_s[j] = est_[j].rate_rad_s();
        js.measured_accel_rad_s2[j] = est_[j].accel_rad_s2();
        js.planned_angle_rad[j] = at_sample.theta_rad[j];
        js.planned_rate_rad_s[j] = at_sample.dtheta_rad_s[j];
        js.planned_accel_rad_s2[j] = at_sample.ddtheta_rad_s2[j];
        js.servo_load[j] = m.joint[j].load;
    }
    js.trajectory_id = trajectory_id_;
    js.mode = mode_;
    session_.send(js);
}

void App::fill_wrench(const arm::JointState& s, uint64_t t_us, proto::WrenchState& out) {
    // One pass of the model per state (wrench and tensor share the sin/cos: ~7k instructions
    // on the M3), then r_c and both tensors about it (~2k).
    const arm::ArmDynamics d = arm::arm_dynamics(payload_.model_at(t_us), s);
    if (app_.wrench_model == proto::WrenchModel::kThesis) {
        const arm::ThesisWrench t = arm::thesis_wrench(payload_.params_at(t_us), s, uav_.mass_kg);
        put3(out.force_b_n, t.force_b_n);
        put3(out.torque_b_nm, t.torque_c_nm);  // the thesis's torque is about r_c
    } else {
        put3(out.force_b_n, d.wrench.force_b_n);
        put3(out.torque_b_nm, d.wrench.torque_b_nm);
    }
    put3(out.arm_com_b_m, d.wrench.com_b_m);
    const arm::ArmAndUav c = arm::combine_with_uav(d, uav_.mass_kg, uav_.inertia_kgm2);
    put3(out.combined_com_b_m, c.combined_com_b_m);
    put6(out.arm_inertia_kgm2, c.arm_inertia_c_kgm2);
    put6(out.combined_inertia_kgm2, c.combined_inertia_c_kgm2);
}

void App::task_wrench(uint64_t now_us) {
    if (app_.wrench_hz == 0) return;
    const uint64_t t = telemetry_t_us(now_us);
    proto::Wrench w;
    w.t_us = static_cast<uint32_t>(t);
    w.model = app_.wrench_model;
    fill_wrench(traj_.sample(t), t, w.planned);
    if (est_[0].valid() && est_[1].valid()) fill_wrench(measured_state(), t, w.measured);
    const arm::PayloadSchedule::Slot& used = payload_.at(t);
    w.payload_kg = used.mass_kg;
    w.payload_rev = static_cast<uint16_t>(payload_.revision());
    // A change that took effect after t (the servo read is a little older than now) is not
    // in this wrench yet.
    const bool before_latest = t < payload_.in_use().t_us && pay_.changes > 0;
    w.payload_changes = static_cast<uint16_t>(pay_.changes - (before_latest ? 1 : 0));
    const bool event_after = before_latest && pay_.latest_is_event && pay_.events_applied > 0;
    w.payload_events = static_cast<uint16_t>(pay_.events_applied - (event_after ? 1 : 0));
    session_.send(w);
}

void App::task_preview(uint64_t now_us) {
    if (preview_period_us_ == 0) return;  // rate 0: off
    // A preview is only worth sending while a host is listening (heartbeat alive): after a
    // heartbeat timeout the host must not act on a stale plan.
    if (!session_.open() || (faults_active_ & FaultBit::kHeartbeatTimeout) != 0) return;
    // While a replan is pending the plan is about to change under the new trajectory_id.
    if (traj_.planning()) return;
    // Only the samples new to the window are computed, a few per run and only while the loop
    // pass has room (kPreviewWrenchesPerRun, kStepBudgetUs).
    preview_.set_joint_offset(standing_.joint1_offset_rad(), standing_.joint2_sag_rad());
    preview_.update(traj_, now_us, 0, &payload_);  // slide
    for (int k = 0; k < kPreviewWrenchesPerRun && preview_.missing() > 0 &&
                    room_in_step(kPreviewWrenchUs);
         ++k)
        preview_.update(traj_, now_us, 1, &payload_);
    if (now_us < next_preview_us_ || !preview_.complete()) return;  // not due, or not whole
    if (!room_in_step(kPreviewSendUs)) return;                      // next run (2 ms)
    send_preview(now_us);
}

void App::send_preview(uint64_t now_us) {
    next_preview_us_ += preview_period_us_;
    if (next_preview_us_ <= now_us) next_preview_us_ = now_us + preview_period_us_;
    const uint32_t dt_us = preview_.step_us();
    const int count = preview_.size();
    preview_id_++;
    for (int start = 0; start < count; start += proto::kPreviewChunkSamples) {
        proto::WrenchPreview p;
        p.preview_id = preview_id_;
        p.trajectory_id = trajectory_id_;
        p.t0_us = static_cast<uint32_t>(preview_.t0_us());
        p.dt_us = dt_us;
        p.total_samples = static_cast<uint16_t>(count);
        p.start_index = static_cast<uint16_t>(start);
        const int in_chunk = (count - start) < proto::kPreviewChunkSamples
                                 ? (count - start)
                                 : static_cast<int>(proto::kPreviewChunkSamples);
        p.count = static_cast<uint8_t>(in_chunk);
        p.payload_rev = static_cast<uint16_t>(preview_.payload_revision());
        for (int k = 0; k < in_chunk; ++k) {
            put3(&p.force_b_n[3 * k], preview_.at(start + k).force_b_n);
            put3(&p.torque_b_nm[3 * k], preview_.at(start + k).torque_b_nm);
        }
        if (!session_.send(p)) break;  // a preview is whole or useless: stop at the first gap
    }
}

void App::task_status(uint64_t now_us) {
    if (app_.status_hz == 0) return;
    proto::Status s;
    s.t_us = static_cast<uint32_t>(now_us);
    s.uptime_s = static_cast<uint32_t>((now_us - boot_us_) / 1000000u);
    s.mode = mode_;
    s.torque_on = servos_.torque_on() ? 1 : 0;
    s.session_open = session_.open() ? 1 : 0;
    s.fault_bits = faults_active_;
    s.fault_latched = faults_latched_;
    const proto::DecoderCounters& rx = session_.rx();
    s.rx_frames_ok = rx.frames_ok;
    s.rx_oversize = rx.oversize;
    s.rx_too_short = rx.too_short;
    s.rx_bad_crc = rx.bad_crc;
    s.rx_wrong_version = rx.wrong_version;
    s.rx_unknown_id = rx.unknown_id;
    s.rx_bad_length = rx.bad_length;
    s.rx_cobs_error = rx.cobs_error;
    s.rx_resyncs = rx.resyncs;
    const TxCounters& tx = session_.tx();
    s.rx_duplicates = tx.duplicates;
    s.tx_frames = tx.frames;
    s.tx_dropped = tx.dropped;
    s.nacks_sent = tx.nacks;
    s.logs_suppressed = tx.logs_suppressed;
    s.loop_count = loop_count_;
    s.loop_period_us = static_cast<uint16_t>(kTickUs);
    s.loop_period_max_us = loop_period_max_us_;
    s.loop_busy_max_us = loop_busy_max_us_;
    s.loop_overruns = loop_overruns_;
    for (size_t i = 0; i < proto::kTaskCount; ++i) s.task_worst_us[i] = task_worst_us_[i];
    s.stack_free_bytes = static_cast<uint16_t>(board_.stack_free_bytes());
    const dxl::Measured& m = servos_.measured();
    for (int j = 0; j < 2; ++j) s.servo_hw_error[j] = m.joint[j].hardware_error;
    const dxl::MasterStats& ms = servos_.master().stats();
    s.servo_timeouts[0] = ms.timeouts;  // the master counts per transaction, not per servo
    s.servo_crc_errors[0] = servos_.master().parser_stats().crc_errors;
    const uint64_t hb_age_ms = (now_us - last_heartbeat_us_) / 1000u;
    s.heartbeat_age_ms = static_cast<uint16_t>(hb_age_ms > 0xFFFF ? 0xFFFF : hb_age_ms);
    if (session_.send(s)) {
        loop_period_max_us_ = 0;
        loop_busy_max_us_ = 0;
        for (auto& w : task_worst_us_) w = 0;
    }
}

}  // namespace uavarm::app
