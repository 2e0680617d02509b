#include "core/app/app.hpp"

#include <cmath>

namespace uavarm::app {

using proto::FaultBit;
using proto::Mode;
using proto::MsgId;
using proto::NackCode;
using proto::ParamId;

namespace {

constexpr uint32_t kTickUs = 1000;             // the 1 kHz tick
constexpr uint32_t kHousekeepingUs = 10000;    // watchdogs, LED, faults: 100 Hz
// Trajectory setpoints at 500 Hz: above the 400 Hz bus cycle that carries them to the
// servos, so every cycle gets a fresh goal; sampling at the full 1 kHz tick would double the
// soft-float cost for goals nobody sends.
constexpr uint32_t kTrajectoryUs = 2000;
constexpr uint32_t kOffPeriodUs = 100000;      // a telemetry task whose rate is 0 checks at 10 Hz
// Work that may wait for a quieter tick (preview samples and sends, the duration search of a
// replan) runs only while the loop pass has room for it within kStepBudgetUs, so that no pass
// blocks the loop for more than ~1 ms at 72 MHz however the periodic tasks line up. Costs are
// at 72 MHz and 1.5 cycles per instruction (the budget's assumption).
constexpr uint32_t kStepBudgetUs = 850;
constexpr uint32_t kPreviewWrenchUs = 200;  // one preview sample: ~9k instructions
constexpr uint32_t kPreviewSendUs = 500;    // both frames of a 32-sample preview: 11-24k
constexpr uint32_t kWrenchPhaseUs = 5000;   // first periods: see begin()
constexpr uint32_t kStatusPhaseUs = 1000;
constexpr uint32_t kPlanEvalUs = 600;       // one duration evaluation of a plan: ~27k
// The preview task runs at the trajectory rate and computes at most this many new wrenches
// per run, so a replan's whole new 32-sample window takes about 11 runs (22 ms) instead of one
// 5 ms block; it sends at its own rate whenever the window is complete.
constexpr int kPreviewWrenchesPerRun = 3;
// Every move is planned by the planner task (the last of each loop pass, one evaluation when
// the pass has room: 1 for a move from rest, 3-8 from a moving state, up to ~13 when it must
// brake first) and takes over 10 ms after the command from the state the plan has then.
constexpr uint32_t kReplanLeadUs = 10000;
constexpr size_t kRxBytesPerTick = 1024;       // bounds the time one tick spends decoding
constexpr float kLimitMarginRad = 0.035f;      // 2 deg of measurement beyond a joint limit
constexpr float kTrackingErrorRad = 0.35f;     // planned vs measured: 20 deg
constexpr uint64_t kTrackingErrorUs = 300000;  // ... for 300 ms
// Minimum-jerk peak speed is 1.875 x the mean speed (see core/arm/quintic.hpp).
constexpr float kQuinticPeakToMean = 1.875f;

uint32_t period_us(uint32_t hz) { return hz == 0 ? kOffPeriodUs : 1000000u / hz; }

dxl::ServoManagerConfig servo_config(const ParamTable& p) {
    dxl::ServoManagerConfig c = dxl::default_servo_config();
    c.count = 2;
    for (int j = 0; j < 2; ++j) {
        const JointServoConfig s = p.joint(j);
        c.joint[j].servo_id = s.servo_id;
        c.joint[j].gear_ratio = s.gear_ratio;
        c.joint[j].center_rad = s.center_rad;
        c.joint[j].direction = s.direction;
        c.joint[j].min_rad = s.min_rad;
        c.joint[j].max_rad = s.max_rad;
    }
    c.fault_action = p.fault_policy() == proto::FaultPolicy::kTorqueOff
                         ? dxl::FaultAction::kTorqueOff
                         : dxl::FaultAction::kHold;
    return c;
}

bool servo_params_equal(const dxl::ServoManagerConfig& a, const dxl::ServoManagerConfig& b) {
    for (int j = 0; j < 2; ++j) {
        const dxl::JointConfig& x = a.joint[j];
        const dxl::JointConfig& y = b.joint[j];
        if (x.servo_id != y.servo_id || x.gear_ratio != y.gear_ratio ||
            x.center_rad != y.center_rad || x.direction != y.direction ||
            x.min_rad != y.min_rad || x.max_rad != y.max_rad)
            return false;
    }
    return a.fault_action == b.fault_action;
}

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

// Servo manager fault flags (one byte per servo) to STATUS fault bits.
uint32_t map_servo_faults(uint32_t f) {
    uint32_t out = 0;
    const uint32_t no_reply = dxl::kFaultNoReply | dxl::kFaultMissing;
    const uint32_t hw = dxl::kFaultOverload | dxl::kFaultOverheat | dxl::kFaultVoltage |
                        dxl::kFaultWrongModel | dxl::kFaultConfig;
    if (f & dxl::servo_fault(0, no_reply)) out |= FaultBit::kServo1NoReply;
    if (f & dxl::servo_fault(1, no_reply)) out |= FaultBit::kServo2NoReply;
    if (f & dxl::servo_fault(0, hw)) out |= FaultBit::kServo1HwError;
    if (f & dxl::servo_fault(1, hw)) out |= FaultBit::kServo2HwError;
    return out;
}

arm::IkBranch map_branch(proto::IkBranch b) {
    switch (b) {
        case proto::IkBranch::kPrimary: return arm::IkBranch::kPrimary;
        case proto::IkBranch::kSecondary: return arm::IkBranch::kMirrored;
        case proto::IkBranch::kNearest: break;
    }
    return arm::IkBranch::kNearest;
}

}  // namespace

App::App(hal::Board& board)
    : board_(board),
      clock_(board.clock()),
      session_(board.host_link()),
      servos_(board.servo_bus(), dxl::default_servo_config()) {}

void App::begin() {
    const uint64_t now = clock_.now_us();
    boot_us_ = now;
    last_step_us_ = now;
    const hal::StoreStatus st = params_.load(board_.param_store());
    if (st == hal::StoreStatus::kCorrupt) raise_fault(FaultBit::kParamsDefaulted, now);
    const hal::BootInfo info = board_.boot_info();
    if (info.fault_type != 0) raise_fault(FaultBit::kCrashReset, now);

    task_index_[0] = sched_.add("link", kTickUs, &App::task_link, this);
    task_index_[1] = sched_.add("trajectory", kTrajectoryUs, &App::task_trajectory, this);
    task_index_[2] = sched_.add("joint_state", kOffPeriodUs, &App::task_joint_state, this);
    task_index_[3] = sched_.add("wrench", kOffPeriodUs, &App::task_wrench, this);
    task_index_[4] = sched_.add("preview", kOffPeriodUs, &App::task_preview, this);
    task_index_[5] = sched_.add("status", kOffPeriodUs, &App::task_status, this);
    task_index_[6] = sched_.add("housekeeping", kHousekeepingUs, &App::task_housekeeping, this);
    task_index_[7] = sched_.add("planner", kTickUs, &App::task_planner, this);  // runs last

    // The servo manager takes the loaded parameters; its boot sequence starts below.
    servos_.reconfigure(servo_config(params_));
    traj_.configure(params_.arm(), params_.motion_limits());
    traj_.reset(arm::JointAngles{}, now);
    params_generation_ = params_.generation();
    set_rates();
    // Phases: every task first runs in the first pass; these first periods move WRENCH to
    // 5 ms past the 10 ms grid of JOINT_STATE, housekeeping and the 2 ms trajectory and preview
    // tasks, and STATUS to 1 ms past it, so the heaviest periodic tasks never share a loop pass
    // (step() restores the periods after that pass).
    sched_.set_period(task_index_[3], kWrenchPhaseUs);
    sched_.set_period(task_index_[5], kStatusPhaseUs);
    phases_pending_ = true;
    servos_.begin(now);
    board_.set_led_mode(hal::kLedBooting);
}

void App::set_rates() {
    // The values the periodic tasks read, looked up once per parameter change (each lookup
    // searches the parameter table).
    hot_.joint_state_hz = params_.joint_state_hz();
    hot_.wrench_hz = params_.wrench_hz();
    hot_.status_hz = params_.status_hz();
    hot_.wrench_model = params_.wrench_model();
    hot_.uav_mass_kg = params_.uav_mass_kg();
    hot_.uav_inertia_b = params_.uav_inertia_b();
    sched_.set_period(task_index_[2], period_us(hot_.joint_state_hz));
    sched_.set_period(task_index_[3], period_us(hot_.wrench_hz));
    const uint32_t preview_hz = params_.preview_hz();
    sched_.set_period(task_index_[4], preview_hz == 0 ? kOffPeriodUs : kTrajectoryUs);
    preview_period_us_ = preview_hz == 0 ? 0 : period_us(preview_hz);
    int n = static_cast<int>(params_.preview_samples());
    if (n > arm::WrenchPreview::kMaxSamples) n = arm::WrenchPreview::kMaxSamples;
    const uint32_t dt_us = params_.preview_dt_us();
    if (preview_.step_us() != dt_us || preview_samples_ != n) {
        preview_.configure(dt_us, n);
        preview_samples_ = n;
    }
    sched_.set_period(task_index_[5], period_us(hot_.status_hz));
}

void App::apply_params(uint64_t now_us) {
    if (params_.generation() == params_generation_) return;
    params_generation_ = params_.generation();
    set_rates();
    const dxl::ServoManagerConfig cfg = servo_config(params_);
    if (!servo_params_equal(cfg, servos_.config())) {
        // Only reached with torque off (cmd_set_param refuses servo changes otherwise).
        servos_.reconfigure(cfg);
        servos_.begin(now_us);
        mode_ = Mode::kBoot;
    }
    const arm::JointState here = traj_.sample(now_us);
    traj_.configure(params_.arm(), params_.motion_limits());
    traj_.reset(arm::JointAngles{here.theta_rad[0], here.theta_rad[1]}, now_us);
}

bool App::room_in_step(uint32_t cost_us) const {
    return clock_.now_us() - step_start_us_ + cost_us <= kStepBudgetUs;
}

void App::step() {
    const uint64_t now = clock_.now_us();
    step_start_us_ = now;
    const uint64_t period = now - last_step_us_;
    last_step_us_ = now;
    loop_count_++;
    if (period > loop_period_max_us_) loop_period_max_us_ = static_cast<uint16_t>(period > 0xFFFF ? 0xFFFF : period);

    const uint64_t io_start = clock_.now_us();
    const uint32_t io_c0 = board_.cycle_count();
    const uint32_t cycles_before = servos_.stats().cycles;
    servos_.poll(now);
    update_measured(now);
    // Profile the polls that did bus work (a poll that only finds the bus idle is free).
    if (servos_.stats().cycles != cycles_before || servos_.master().busy()) {
        servo_io_.runs++;
        const uint32_t c = board_.cycle_count() - io_c0;
        servo_io_.total_cycles += c;
        if (c > servo_io_.worst_cycles) servo_io_.worst_cycles = c;
    }
    note_task_time(proto::Task::kServoIo, static_cast<uint32_t>(clock_.now_us() - io_start));

    const uint64_t due_before = sched_.next_due_us();
    if (due_before + kTickUs < now) loop_overruns_++;
    sched_.run_due(now, [this] { return clock_.now_us(); }, [this] { return board_.cycle_count(); });
    if (phases_pending_) {  // see begin()
        set_rates();
        phases_pending_ = false;
    }
    for (size_t i = 0; i < sched_.count(); ++i) {
        // Scheduler slots 0..6 map onto the schema's Task list.
        static constexpr proto::Task kTaskOf[8] = {
            proto::Task::kLinkRx,    proto::Task::kTrajectory, proto::Task::kTelemetry,
            proto::Task::kWrench,    proto::Task::kPreview,    proto::Task::kTelemetry,
            proto::Task::kHousekeeping, proto::Task::kTrajectory};
        if (i < 8) note_task_time(kTaskOf[i], sched_.timing(i).last_us);
    }
    const uint64_t busy = clock_.now_us() - now;
    if (busy > loop_busy_max_us_) loop_busy_max_us_ = static_cast<uint16_t>(busy > 0xFFFF ? 0xFFFF : busy);
}

uint64_t App::next_wake_us() const {
    const uint64_t wake = sched_.next_due_us();
    const uint64_t bus = servos_.next_event_us();
    return bus < wake ? bus : wake;
}

void App::note_task_time(proto::Task task, uint32_t us) {
    const size_t i = static_cast<size_t>(task);
    if (i < proto::kTaskCount && us > task_worst_us_[i])
        task_worst_us_[i] = static_cast<uint16_t>(us > 0xFFFF ? 0xFFFF : us);
}

// ----------------------------------------------------------------------------- tasks

void App::task_link(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    a.session_.receive(
        kRxBytesPerTick, now_us,
        [&a](const proto::FrameView& f, uint64_t t) { a.on_frame(f, t); },
        [&a](const proto::RejectInfo& r) { a.on_reject(r); });
    a.apply_params(now_us);
    if (a.board_.stop_button_pressed()) a.raise_fault(FaultBit::kStopButton, now_us);
}

void App::task_trajectory(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    a.plan_step(now_us, 0);  // a pending plan takes over at its start time, before sampling
    a.traj_.update(now_us);
    a.last_plan_ = a.traj_.sample(now_us);
    a.last_plan_t_us_ = now_us;
    if (!a.servos_.torque_on() || !a.servos_.ready()) return;
    a.servos_.set_goals(a.last_plan_.theta_rad, 2);
    if (a.mode_ == Mode::kMoving && !a.traj_.busy(now_us) && !a.traj_.planning())
        a.mode_ = Mode::kHold;
}

void App::task_joint_state(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    if (a.hot_.joint_state_hz == 0) return;
    const dxl::Measured& m = a.servos_.measured();
    proto::JointState js;
    js.t_us = static_cast<uint32_t>(a.measured_t_us_ != 0 ? a.measured_t_us_ : now_us);
    const arm::JointState at_sample = a.traj_.sample(a.measured_t_us_ != 0 ? a.measured_t_us_ : now_us);
    for (int j = 0; j < 2; ++j) {
        js.measured_angle_rad[j] = a.est_[j].valid() ? m.joint[j].angle_rad : 0.0f;
        js.measured_rate_rad_s[j] = a.est_[j].rate_rad_s();
        js.measured_accel_rad_s2[j] = a.est_[j].accel_rad_s2();
        js.planned_angle_rad[j] = at_sample.theta_rad[j];
        js.planned_rate_rad_s[j] = at_sample.dtheta_rad_s[j];
        js.planned_accel_rad_s2[j] = at_sample.ddtheta_rad_s2[j];
        js.servo_load[j] = m.joint[j].load;
    }
    js.trajectory_id = a.trajectory_id_;
    js.mode = a.mode_;
    a.session_.send(js);
}

void App::fill_wrench(const arm::JointState& s, float* force, float* torque, float* arm_com,
                      float* combined_com, float* arm_inertia, float* combined_inertia) {
    // One pass of the model per state (wrench and tensor share the sin/cos: ~7k instructions
    // on the M3), then r_c and both tensors about it (~2k).
    const arm::ArmDynamics d = arm::arm_dynamics(traj_.model(), s);
    if (hot_.wrench_model == proto::WrenchModel::kThesis) {
        const arm::ThesisWrench t = arm::thesis_wrench(traj_.params(), s, hot_.uav_mass_kg);
        put3(force, t.force_b_n);
        put3(torque, t.torque_c_nm);  // the thesis's torque is about r_c
    } else {
        put3(force, d.wrench.force_b_n);
        put3(torque, d.wrench.torque_b_nm);
    }
    put3(arm_com, d.wrench.com_b_m);
    const arm::ArmAndUav c = arm::combine_with_uav(d, hot_.uav_mass_kg, hot_.uav_inertia_b);
    put3(combined_com, c.combined_com_b_m);
    put6(arm_inertia, c.arm_inertia_c_kgm2);
    put6(combined_inertia, c.combined_inertia_c_kgm2);
}

void App::task_wrench(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    if (a.hot_.wrench_hz == 0) return;
    const uint64_t t = a.measured_t_us_ != 0 ? a.measured_t_us_ : now_us;
    proto::Wrench w;
    w.t_us = static_cast<uint32_t>(t);
    w.model = a.hot_.wrench_model;
    a.fill_wrench(a.traj_.sample(t), w.planned_force_b_n, w.planned_torque_b_nm,
                  w.planned_arm_com_b_m, w.planned_combined_com_b_m, w.planned_arm_inertia_kgm2,
                  w.planned_combined_inertia_kgm2);
    if (a.est_[0].valid() && a.est_[1].valid()) {
        a.fill_wrench(a.measured_state(), w.measured_force_b_n, w.measured_torque_b_nm,
                      w.measured_arm_com_b_m, w.measured_combined_com_b_m,
                      w.measured_arm_inertia_kgm2, w.measured_combined_inertia_kgm2);
    }
    a.session_.send(w);
}

void App::task_preview(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    if (a.preview_period_us_ == 0) return;  // rate 0: off
    // A preview is only worth sending while a host is listening (heartbeat alive): after a
    // heartbeat timeout the host must not act on a stale plan.
    if (!a.session_.open() || (a.faults_active_ & FaultBit::kHeartbeatTimeout) != 0) return;
    // While a replan is pending the plan is about to change under the new trajectory_id.
    if (a.traj_.planning()) return;
    // Only the samples new to the window are computed, a few per run and only while the loop
    // pass has room (kPreviewWrenchesPerRun, kStepBudgetUs).
    a.preview_.set_joint_offset(a.standing_.joint1_offset_rad(), a.standing_.joint2_sag_rad());
    a.preview_.update(a.traj_, now_us, 0);  // slide
    for (int k = 0; k < kPreviewWrenchesPerRun && a.preview_.missing() > 0 &&
                    a.room_in_step(kPreviewWrenchUs);
         ++k)
        a.preview_.update(a.traj_, now_us, 1);
    if (now_us < a.next_preview_us_ || !a.preview_.complete()) return;  // not due, or not whole
    if (!a.room_in_step(kPreviewSendUs)) return;                      // next run (2 ms)
    a.next_preview_us_ += a.preview_period_us_;
    if (a.next_preview_us_ <= now_us) a.next_preview_us_ = now_us + a.preview_period_us_;
    const uint32_t dt_us = a.preview_.step_us();
    const int count = a.preview_.size();
    a.preview_id_++;
    for (int start = 0; start < count; start += proto::kPreviewChunkSamples) {
        proto::WrenchPreview p;
        p.preview_id = a.preview_id_;
        p.trajectory_id = a.trajectory_id_;
        p.t0_us = static_cast<uint32_t>(a.preview_.t0_us());
        p.dt_us = dt_us;
        p.total_samples = static_cast<uint16_t>(count);
        p.start_index = static_cast<uint16_t>(start);
        const int in_chunk = (count - start) < proto::kPreviewChunkSamples
                                 ? (count - start)
                                 : static_cast<int>(proto::kPreviewChunkSamples);
        p.count = static_cast<uint8_t>(in_chunk);
        for (int k = 0; k < in_chunk; ++k) {
            put3(&p.force_b_n[3 * k], a.preview_.at(start + k).force_b_n);
            put3(&p.torque_b_nm[3 * k], a.preview_.at(start + k).torque_b_nm);
        }
        if (!a.session_.send(p)) break;  // a preview is whole or useless: stop at the first gap
    }
}

void App::task_planner(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    if (a.traj_.planning()) a.plan_step(now_us, a.room_in_step(kPlanEvalUs) ? 1 : 0);
}

void App::plan_step(uint64_t now_us, int max_evals) {
    if (!traj_.planning()) return;
    if (!traj_.plan_step(now_us, max_evals) && traj_.last_deferred_status() != arm::PlanStatus::kOk)
        log(proto::LogLevel::kWarn, "plan: limits not met exactly", now_us);
}

void App::task_status(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    if (a.hot_.status_hz == 0) return;
    proto::Status s;
    s.t_us = static_cast<uint32_t>(now_us);
    s.uptime_s = static_cast<uint32_t>((now_us - a.boot_us_) / 1000000u);
    s.mode = a.mode_;
    s.torque_on = a.servos_.torque_on() ? 1 : 0;
    s.session_open = a.session_.open() ? 1 : 0;
    s.fault_bits = a.faults_active_;
    s.fault_latched = a.faults_latched_;
    const proto::DecoderCounters& rx = a.session_.rx();
    s.rx_frames_ok = rx.frames_ok;
    s.rx_oversize = rx.oversize;
    s.rx_too_short = rx.too_short;
    s.rx_bad_crc = rx.bad_crc;
    s.rx_wrong_version = rx.wrong_version;
    s.rx_unknown_id = rx.unknown_id;
    s.rx_bad_length = rx.bad_length;
    s.rx_cobs_error = rx.cobs_error;
    s.rx_resyncs = rx.resyncs;
    const TxCounters& tx = a.session_.tx();
    s.rx_duplicates = tx.duplicates;
    s.tx_frames = tx.frames;
    s.tx_dropped = tx.dropped;
    s.nacks_sent = tx.nacks;
    s.logs_suppressed = tx.logs_suppressed;
    s.loop_count = a.loop_count_;
    s.loop_period_us = static_cast<uint16_t>(kTickUs);
    s.loop_period_max_us = a.loop_period_max_us_;
    s.loop_busy_max_us = a.loop_busy_max_us_;
    s.loop_overruns = a.loop_overruns_;
    for (size_t i = 0; i < proto::kTaskCount; ++i) s.task_worst_us[i] = a.task_worst_us_[i];
    s.stack_free_bytes = static_cast<uint16_t>(a.board_.stack_free_bytes());
    const dxl::Measured& m = a.servos_.measured();
    for (int j = 0; j < 2; ++j) s.servo_hw_error[j] = m.joint[j].hardware_error;
    const dxl::MasterStats& ms = a.servos_.master().stats();
    s.servo_timeouts[0] = ms.timeouts;  // the master counts per transaction, not per servo
    s.servo_crc_errors[0] = a.servos_.master().parser_stats().crc_errors;
    const uint64_t hb_age_ms = (now_us - a.last_heartbeat_us_) / 1000u;
    s.heartbeat_age_ms = static_cast<uint16_t>(hb_age_ms > 0xFFFF ? 0xFFFF : hb_age_ms);
    if (a.session_.send(s)) {
        a.loop_period_max_us_ = 0;
        a.loop_busy_max_us_ = 0;
        for (auto& w : a.task_worst_us_) w = 0;
    }
}

void App::task_housekeeping(void* self, uint64_t now_us) {
    App& a = *static_cast<App*>(self);
    a.update_faults(now_us);
    uint8_t led = hal::kLedIdle;
    if (a.mode_ == Mode::kBoot) led = hal::kLedBooting;
    else if (a.mode_ == Mode::kFault) led = hal::kLedFault;
    else if (a.session_.open()) led = hal::kLedLinked;
    a.board_.set_led_mode(led);
}

// ----------------------------------------------------------------------------- state

arm::JointState App::measured_state() const {
    // Angles as the servos read them (the estimator's smoothed angle lags); rates and
    // accelerations from the estimator.
    arm::JointState s;
    const dxl::Measured& m = servos_.measured();
    for (int j = 0; j < 2; ++j) {
        s.theta_rad[j] = m.joint[j].angle_rad;
        s.dtheta_rad_s[j] = est_[j].rate_rad_s();
        s.ddtheta_rad_s2[j] = est_[j].accel_rad_s2();
    }
    return s;
}

void App::update_measured(uint64_t now_us) {
    const dxl::Measured& m = servos_.measured();
    if (m.seq == measured_seq_) return;
    measured_seq_ = m.seq;
    if (!m.joint[0].valid || !m.joint[1].valid) return;
    measured_t_us_ = m.t_us;
    for (int j = 0; j < 2; ++j) est_[j].update(m.joint[j].angle_rad, m.t_us);
    if (mode_ == Mode::kBoot && servos_.ready()) mode_ = Mode::kIdle;
    // With torque off the plan follows the arm, so torque-on holds where it is.
    if (!torque_wanted_) {
        traj_.reset(arm::JointAngles{m.joint[0].angle_rad, m.joint[1].angle_rad}, now_us);
        standing_.reset();
    } else {
        const float angle_rad[2] = {m.joint[0].angle_rad, m.joint[1].angle_rad};
        standing_.update(last_plan_, angle_rad, m.t_us);
    }
}

void App::update_faults(uint64_t now_us) {
    uint32_t active = map_servo_faults(servos_.faults());
    if (session_.open() && now_us - last_heartbeat_us_ > params_.heartbeat_timeout_us()) {
        active |= FaultBit::kHeartbeatTimeout;
        session_.set_open(false);  // the host must HELLO again
        log(proto::LogLevel::kWarn, "heartbeat lost: holding, session closed", now_us);
    }
    if (board_.servo_bus().overruns() != 0) active |= FaultBit::kServoBusOverrun;
    if (loop_overruns_ != overruns_seen_) active |= FaultBit::kLoopOverrun;  // since last pass
    overruns_seen_ = loop_overruns_;
    const arm::ArmParams& p = traj_.params();
    if (est_[0].valid() && est_[1].valid()) {
        const float t1 = est_[0].angle_rad();
        const float t2 = est_[1].angle_rad();
        if (t1 < p.joint1.min_rad - kLimitMarginRad || t1 > p.joint1.max_rad + kLimitMarginRad)
            active |= FaultBit::kJoint1Limit;
        if (t2 < p.joint2.min_rad - kLimitMarginRad || t2 > p.joint2.max_rad + kLimitMarginRad)
            active |= FaultBit::kJoint2Limit;
        if (servos_.torque_on()) {
            // The setpoint of the last trajectory tick (at most 2 ms old) is close enough
            // for a 20 degree / 300 ms tracking check.
            const arm::JointState& plan = last_plan_;
            const bool bad = std::fabs(plan.theta_rad[0] - t1) > kTrackingErrorRad ||
                             std::fabs(plan.theta_rad[1] - t2) > kTrackingErrorRad;
            if (!bad) tracking_bad_since_us_ = 0;
            else if (tracking_bad_since_us_ == 0) tracking_bad_since_us_ = now_us;
            else if (now_us - tracking_bad_since_us_ > kTrackingErrorUs)
                active |= FaultBit::kTrackingError;
        } else {
            tracking_bad_since_us_ = 0;
        }
    }
    // Keep the stickier bits that only events set (stop button, crash, defaults).
    faults_active_ = active | (faults_active_ & (FaultBit::kStopButton | FaultBit::kCrashReset |
                                                 FaultBit::kParamsDefaulted |
                                                 FaultBit::kParamStoreFailed));
    raise_fault(active, now_us);
}

void App::raise_fault(uint32_t bits, uint64_t now_us) {
    faults_active_ |= bits;
    const uint32_t fresh = bits & ~faults_latched_;
    faults_latched_ |= bits;
    if ((fresh & kSevereFaults) != 0) apply_fault_policy(now_us);
}

void App::apply_fault_policy(uint64_t now_us) {
    if (mode_ == Mode::kBoot) return;  // nothing is moving yet
    if (params_.fault_policy() == proto::FaultPolicy::kTorqueOff) {
        set_torque(false);
    } else {
        traj_.stop_deferred(now_us, kReplanLeadUs);
    }
    if (mode_ != Mode::kIdle || torque_wanted_) mode_ = Mode::kFault;
    log(proto::LogLevel::kError, "fault latched: policy applied", now_us);
}

void App::log(proto::LogLevel level, const char* text, uint64_t now_us) {
    session_.log(level, text, now_us, params_.log_max_per_s());
}

// ----------------------------------------------------------------------------- commands

void App::on_reject(const proto::RejectInfo& r) {
    // A frame whose CRC passed but whose id or length is wrong was meant for us: say so.
    if (!r.header_valid || !session_.open()) return;
    if (r.reason == proto::RejectReason::kUnknownId)
        session_.nack(r.seq, r.msg_id, NackCode::kUnknownMessage, 0);
    else if (r.reason == proto::RejectReason::kBadLength)
        session_.nack(r.seq, r.msg_id, NackCode::kBadLength, 0);
}

void App::on_frame(const proto::FrameView& f, uint64_t now_us) {
    const uint64_t t0 = clock_.now_us();
    if (f.msg_id == static_cast<uint8_t>(MsgId::kHello)) {
        handle_hello(f, now_us);
    } else if (f.msg_id == static_cast<uint8_t>(MsgId::kHeartbeat)) {
        handle_heartbeat(f, now_us);
    } else if (!session_.open()) {
        session_.nack(f.seq, f.msg_id, NackCode::kNoSession, 0);
    } else if (const proto::CommandOutcome* seen = session_.dedupe().find(f.seq, f.msg_id, f.crc)) {
        // A retransmission: same answer, no second execution.
        session_.count_duplicate();
        if (seen->nack_code == 0) session_.ack(f.seq, f.msg_id);
        else session_.nack(f.seq, f.msg_id, static_cast<NackCode>(seen->nack_code), seen->detail);
    } else {
        uint16_t detail = 0;
        const NackCode code = execute(f, now_us, detail);
        session_.dedupe().record(f.seq, f.msg_id, f.crc,
                                 proto::CommandOutcome{static_cast<uint8_t>(code), detail});
        if (code == kAccepted) session_.ack(f.seq, f.msg_id);
        else session_.nack(f.seq, f.msg_id, code, detail);
        if (f.msg_id == static_cast<uint8_t>(MsgId::kEnterBootloader) && code == kAccepted) {
            board_.enter_bootloader();
        }
    }
    note_task_time(proto::Task::kDispatch, static_cast<uint32_t>(clock_.now_us() - t0));
}

void App::handle_hello(const proto::FrameView& f, uint64_t now_us) {
    proto::Hello h;
    if (!proto::decode_body(f.body, f.body_len, h)) return;  // the decoder checked the length
    const bool match = h.host_schema_hash == proto::kSchemaHash;
    proto::HelloReply r;
    r.hello_seq = f.seq;
    r.result = match ? proto::HelloResult::kOk : proto::HelloResult::kSchemaMismatch;
    r.schema_hash = proto::kSchemaHash;
    r.protocol_version = proto::kProtocolVersion;
    for (int i = 0; i < 3; ++i) r.fw_version[i] = kFwVersion[i];
#ifdef UAVARM_BUILD_ID
    r.build_id = UAVARM_BUILD_ID;
#endif
#if defined(UAVARM_TARGET_STM32)
    r.target = proto::Target::kBoard;
#else
    r.target = proto::Target::kNative;
#endif
    r.max_frame_bytes = static_cast<uint16_t>(proto::kMaxFrameBytes);
    const hal::BootInfo info = board_.boot_info();
    r.reset_cause = info.reset_cause;
    r.crash_pc = info.fault_pc;
    r.crash_lr = info.fault_lr;
    r.fw_time_us = static_cast<uint32_t>(clock_.now_us());
    session_.set_open(match);
    if (match) {
        last_heartbeat_us_ = now_us;
        // A new session ends a heartbeat-timeout fault; motion still needs a new command.
        faults_latched_ &= ~FaultBit::kHeartbeatTimeout;
        faults_active_ &= ~FaultBit::kHeartbeatTimeout;
        if (mode_ == Mode::kFault && (faults_latched_ & kSevereFaults) == 0)
            mode_ = torque_wanted_ ? Mode::kHold : Mode::kIdle;
    }
    session_.send(r);
    if (!match) log(proto::LogLevel::kError, "HELLO refused: schema hash differs", now_us);
}

void App::handle_heartbeat(const proto::FrameView& f, uint64_t now_us) {
    proto::Heartbeat h;
    if (!proto::decode_body(f.body, f.body_len, h)) return;
    if (!session_.open()) {
        session_.nack(f.seq, f.msg_id, NackCode::kNoSession, 0);
        return;
    }
    last_heartbeat_us_ = now_us;
    proto::TimeSync ts;
    ts.heartbeat_seq = f.seq;
    ts.host_time_us = h.host_time_us;
    ts.fw_rx_us = static_cast<uint32_t>(now_us);
    ts.fw_tx_us = static_cast<uint32_t>(clock_.now_us());
    session_.send(ts);
}

NackCode App::motion_allowed() const {
    if ((faults_latched_ & kSevereFaults) != 0 || mode_ == Mode::kFault) {
        return (faults_latched_ & (FaultBit::kServo1NoReply | FaultBit::kServo2NoReply |
                                   FaultBit::kServo1HwError | FaultBit::kServo2HwError)) != 0
                   ? NackCode::kServoFault
                   : NackCode::kWrongMode;
    }
    if (!servos_.ready()) return NackCode::kServoFault;
    // The requested state counts: the bus applies a torque change a cycle later, and a
    // command must not be refused (or accepted) on the stale one.
    if (!torque_wanted_) return NackCode::kWrongMode;
    return kAccepted;
}

NackCode App::execute(const proto::FrameView& f, uint64_t now_us, uint16_t& detail) {
    switch (static_cast<MsgId>(f.msg_id)) {
        case MsgId::kSetJointTarget: {
            proto::SetJointTarget m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_joint_target(m, now_us, detail);
        }
        case MsgId::kSetCartesianTarget: {
            proto::SetCartesianTarget m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_cartesian_target(m, now_us, detail);
        }
        case MsgId::kStop: {
            proto::Stop m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_stop(m, now_us);
        }
        case MsgId::kTorque: {
            proto::Torque m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_torque(m, now_us);
        }
        case MsgId::kSetParam: {
            proto::SetParam m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_set_param(m, f.seq, detail);
        }
        case MsgId::kGetParam: {
            proto::GetParam m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_get_param(m, f.seq, detail);
        }
        case MsgId::kParamsStore: {
            proto::ParamsStore m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_params_store(m, now_us);
        }
        case MsgId::kClearFaults: {
            proto::ClearFaults m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            return cmd_clear_faults(m, now_us);
        }
        case MsgId::kEnterBootloader: {
            proto::EnterBootloader m;
            if (!proto::decode_body(f.body, f.body_len, m)) return NackCode::kBadLength;
            if (m.magic != proto::kBootloaderMagic) return NackCode::kBadValue;
            set_torque(false);
            return kAccepted;
        }
        default:
            return NackCode::kUnknownMessage;
    }
}

NackCode App::cmd_joint_target(const proto::SetJointTarget& m, uint64_t now_us,
                               uint16_t& detail) {
    const int bad = proto::first_nonfinite_field(m);
    if (bad >= 0) {
        detail = static_cast<uint16_t>(bad);
        return NackCode::kNotFinite;
    }
    if (m.duration_s < 0.0f || m.max_speed_rad_s < 0.0f) return NackCode::kBadValue;
    const NackCode allowed = motion_allowed();
    if (allowed != kAccepted) return allowed;
    const arm::JointAngles target{m.joint_angle_rad[0], m.joint_angle_rad[1]};
    const arm::ArmParams& p = traj_.params();
    if (target.theta1_rad < p.joint1.min_rad || target.theta1_rad > p.joint1.max_rad) {
        detail = 0;
        return NackCode::kOverLimit;
    }
    if (target.theta2_rad < p.joint2.min_rad || target.theta2_rad > p.joint2.max_rad) {
        detail = 1;
        return NackCode::kOverLimit;
    }
    float min_duration = m.duration_s;
    if (m.max_speed_rad_s > 0.0f) {
        const arm::JointState now = traj_.sample(now_us);
        const float d1 = std::fabs(target.theta1_rad - now.theta_rad[0]);
        const float d2 = std::fabs(target.theta2_rad - now.theta_rad[1]);
        const float d = d1 > d2 ? d1 : d2;
        const float t = kQuinticPeakToMean * d / m.max_speed_rad_s;
        if (t > min_duration) min_duration = t;
    }
    const arm::PlanResult r = traj_.move_to_deferred(target, now_us, min_duration, kReplanLeadUs);
    if (r.status == arm::PlanStatus::kOutsideLimits) return NackCode::kOverLimit;
    if (r.status == arm::PlanStatus::kNotFinite) return NackCode::kNotFinite;
    if (r.status != arm::PlanStatus::kOk) return NackCode::kBusy;
    trajectory_id_++;
    mode_ = Mode::kMoving;
    return kAccepted;
}

NackCode App::cmd_cartesian_target(const proto::SetCartesianTarget& m, uint64_t now_us,
                                   uint16_t& detail) {
    const int bad = proto::first_nonfinite_field(m);
    if (bad >= 0) {
        detail = static_cast<uint16_t>(bad);
        return NackCode::kNotFinite;
    }
    if (!proto::is_valid(m.ik_branch) || m.duration_s < 0.0f || m.max_speed_rad_s < 0.0f)
        return NackCode::kBadValue;
    const NackCode allowed = motion_allowed();
    if (allowed != kAccepted) return allowed;
    const arm::Vec3 point{m.point_m_m[0], m.point_m_m[1], m.point_m_m[2]};
    const arm::PlanResult r =
        traj_.move_to_point(point, map_branch(m.ik_branch), now_us, m.duration_s, false,
                            kReplanLeadUs);
    if (r.status == arm::PlanStatus::kUnreachable) return NackCode::kUnreachable;
    if (r.status == arm::PlanStatus::kOutsideLimits) return NackCode::kUnreachable;
    if (r.status == arm::PlanStatus::kNotFinite) return NackCode::kNotFinite;
    if (r.status != arm::PlanStatus::kOk) return NackCode::kBusy;
    trajectory_id_++;
    mode_ = Mode::kMoving;
    return kAccepted;
}

NackCode App::cmd_stop(const proto::Stop& m, uint64_t now_us) {
    if (!proto::is_valid(m.kind)) return NackCode::kBadValue;
    if (m.kind == proto::StopKind::kFreeze && est_[0].valid() && est_[1].valid()) {
        traj_.reset(arm::JointAngles{est_[0].angle_rad(), est_[1].angle_rad()}, now_us);
        standing_.reset();  // the plan now holds the arm where it hangs
    } else {
        traj_.stop_deferred(now_us, kReplanLeadUs);
    }
    trajectory_id_++;
    if (mode_ == Mode::kMoving) mode_ = Mode::kHold;
    return kAccepted;
}

bool App::set_torque(bool on) {
    const bool ok = servos_.set_torque(on);
    torque_wanted_ = on && ok;
    return ok;
}

NackCode App::cmd_torque(const proto::Torque& m, uint64_t now_us) {
    if (m.enable > 1) return NackCode::kBadValue;
    if (m.enable == 0) {
        set_torque(false);
        if (mode_ == Mode::kHold || mode_ == Mode::kMoving) mode_ = Mode::kIdle;
        return kAccepted;
    }
    if ((faults_latched_ & kSevereFaults) != 0) return NackCode::kWrongMode;
    if (!servos_.ready() || !est_[0].valid() || !est_[1].valid()) return NackCode::kServoFault;
    traj_.reset(arm::JointAngles{est_[0].angle_rad(), est_[1].angle_rad()}, now_us);
    standing_.reset();
    if (!set_torque(true)) return NackCode::kServoFault;
    trajectory_id_++;
    mode_ = Mode::kHold;
    return kAccepted;
}

NackCode App::cmd_set_param(const proto::SetParam& m, uint16_t seq, uint16_t& detail) {
    detail = m.param_id;
    const int index = proto::find_param_index(m.param_id);
    if (index < 0) return NackCode::kUnknownParam;
    if (mode_ == Mode::kMoving) return NackCode::kBusy;
    const auto id = static_cast<ParamId>(m.param_id);
    const bool servo_param =
        (m.param_id >= static_cast<uint16_t>(ParamId::kJ1ServoId) &&
         m.param_id <= static_cast<uint16_t>(ParamId::kJ1Direction)) ||
        (m.param_id >= static_cast<uint16_t>(ParamId::kJ2ServoId) &&
         m.param_id <= static_cast<uint16_t>(ParamId::kJ2Direction));
    if (servo_param && (torque_wanted_ || servos_.torque_on())) return NackCode::kWrongMode;
    (void)id;
    const NackCode code = params_.set(m.param_id, m.value);
    if (code != kAccepted) return code;
    send_param_value(seq, static_cast<size_t>(index));
    return kAccepted;
}

void App::send_param_value(uint16_t seq, size_t index) {
    proto::ParamValue v;
    v.request_seq = seq;
    v.param_id = proto::kParams[index].id;
    v.value = params_.value_at(index);
    v.index = static_cast<uint16_t>(index);
    v.param_count = static_cast<uint16_t>(proto::kParamCount);
    session_.send(v);
}

NackCode App::cmd_get_param(const proto::GetParam& m, uint16_t seq, uint16_t& detail) {
    detail = m.param_id;
    if (m.param_id == proto::kParamIdAll) {
        const size_t frame = proto::wire_bytes_max(proto::ParamValue::kBodyBytes) + 1;  // + 0x00
        // Whole answer or none: the ACK/NACK must follow every PARAM_VALUE.
        if (board_.host_link().write_space() < (proto::kParamCount + 1) * frame)
            return NackCode::kBusy;
        for (size_t i = 0; i < proto::kParamCount; ++i) send_param_value(seq, i);
        return kAccepted;
    }
    const int index = proto::find_param_index(m.param_id);
    if (index < 0) return NackCode::kUnknownParam;
    send_param_value(seq, static_cast<size_t>(index));
    return kAccepted;
}

NackCode App::cmd_params_store(const proto::ParamsStore& m, uint64_t now_us) {
    if (!proto::is_valid(m.action)) return NackCode::kBadValue;
    if (mode_ == Mode::kMoving) return NackCode::kBusy;
    if (m.action == proto::ParamStoreAction::kSave) {
        if (params_.save(board_.param_store()) != hal::StoreStatus::kOk) {
            raise_fault(FaultBit::kParamStoreFailed, now_us);
            return NackCode::kStoreFailed;
        }
        return kAccepted;
    }
    // Geometry may change under the arm.
    if (torque_wanted_ || servos_.torque_on()) return NackCode::kWrongMode;
    if (m.action == proto::ParamStoreAction::kLoad) {
        const hal::StoreStatus st = params_.load(board_.param_store());
        if (st == hal::StoreStatus::kCorrupt) {
            raise_fault(FaultBit::kParamsDefaulted, now_us);
            return NackCode::kStoreFailed;
        }
        return kAccepted;
    }
    params_.set_defaults();
    return kAccepted;
}

NackCode App::cmd_clear_faults(const proto::ClearFaults& m, uint64_t now_us) {
    const uint32_t servo_bits = FaultBit::kServo1NoReply | FaultBit::kServo2NoReply |
                                FaultBit::kServo1HwError | FaultBit::kServo2HwError;
    if ((m.mask & faults_latched_ & servo_bits) != 0) servos_.clear_faults(now_us);
    faults_latched_ &= ~m.mask;
    faults_active_ &= ~(m.mask & (FaultBit::kStopButton | FaultBit::kCrashReset |
                                  FaultBit::kParamsDefaulted | FaultBit::kParamStoreFailed));
    if (mode_ == Mode::kFault && (faults_latched_ & kSevereFaults) == 0)
        mode_ = torque_wanted_ ? Mode::kHold : Mode::kIdle;
    return kAccepted;
}

}  // namespace uavarm::app
