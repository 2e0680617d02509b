// The loop, the task table, modes and policy. Commands, telemetry and fault evaluation are
// in app_commands.cpp, app_telemetry.cpp and app_faults.cpp.
#include "core/app/app.hpp"

#include "core/app/log_text.hpp"

namespace uavarm::app {

using proto::FaultBit;
using proto::Mode;
using proto::NackCode;
using proto::Task;

namespace {

constexpr uint32_t kHousekeepingUs = 10000;  // watchdogs, LED, faults: 100 Hz
// Trajectory setpoints at 500 Hz: above the 400 Hz bus cycle that carries them to the
// servos, so every cycle gets a fresh goal; sampling at the full 1 kHz tick would double the
// soft-float cost for goals nobody sends.
constexpr uint32_t kTrajectoryUs = 2000;
constexpr uint32_t kOffPeriodUs = 100000;  // a telemetry task whose rate is 0 checks at 10 Hz
// Work that may wait for a quieter tick (preview samples and sends, the duration search of a
// replan) runs only while the loop pass has room for it within kStepBudgetUs, so that no pass
// blocks the loop for more than ~1 ms at 72 MHz however the periodic tasks line up. Costs are
// at 72 MHz and 1.5 cycles per instruction (the budget's assumption).
constexpr uint32_t kStepBudgetUs = 850;
constexpr uint32_t kPlanEvalUs = 600;  // one duration evaluation of a plan: ~27k instructions
// Phases: every task first runs in the first pass; these first periods move WRENCH to 5 ms
// past the 10 ms grid of JOINT_STATE, housekeeping and the 2 ms trajectory and preview tasks,
// and STATUS to 1 ms past it, so the heaviest periodic tasks never share a loop pass.
constexpr uint32_t kWrenchPhaseUs = 5000;
constexpr uint32_t kStatusPhaseUs = 1000;
// The payload estimator at 20 Hz (its still windows: 50 ms of joint-2 reads), 7 ms past the
// grid: an odd millisecond, so never with the 2 ms trajectory and preview tasks either.
constexpr uint32_t kPayloadUs = 50000;
constexpr uint32_t kPayloadPhaseUs = 7000;
// A loop pass this much later than the previous one is a stall (the loop hung, the SIL
// process was stopped): three trajectory ticks, so that an un-anchored plan never moves more
// than v_max x 6 ms (0.012 rad at joint 1's 2 rad/s) between two setpoints.
constexpr uint64_t kStallUs = 3 * kTrajectoryUs;
constexpr uint64_t kStallLogUs = 50000;  // stalls this long get a LOG line

dxl::ServoManagerConfig servo_config(const ParamTable& p) {
    dxl::ServoManagerConfig c = dxl::default_servo_config();
    c.count = 2;
    const arm::ArmParams arm = p.arm();
    c.joint[0] = arm.joint1;
    c.joint[1] = arm.joint2;
    c.fault_action = p.app().fault_policy == proto::FaultPolicy::kTorqueOff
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

}  // namespace

// The schedule. Rows run in this order in every loop pass; the planner is last, so a replan
// spends only what the pass has left. "rate from": the parameter that sets the period (see
// TaskRow); preview then runs at its row's period while the rate is non-zero. Budgets: the
// worst run in `make fwbudget` at 72 MHz with margin; preview and planner do their heavy
// work only while the pass has room (room_in_step), so theirs are the step budget and one
// plan evaluation.
using P = AppParams;
constexpr App::Row App::kTaskTable[App::kTaskRows] = {
    // name         reported as         period_us        rate from          phase_us        budget_us      run
    {"link",         Task::kLinkRx,       kTickUs,         nullptr,           0,              300,           &App::task_link},
    {"trajectory",   Task::kTrajectory,   kTrajectoryUs,   nullptr,           0,              150,           &App::task_trajectory},
    {"joint_state",  Task::kTelemetry,    0,               &P::joint_state_hz, 0,             150,           &App::task_joint_state},
    {"wrench",       Task::kWrench,       0,               &P::wrench_hz,     kWrenchPhaseUs, 700,           &App::task_wrench},
    {"preview",      Task::kPreview,      kTrajectoryUs,   &P::preview_hz,    0,              kStepBudgetUs, &App::task_preview},
    {"status",       Task::kTelemetry,    0,               &P::status_hz,     kStatusPhaseUs, 200,           &App::task_status},
    {"housekeeping", Task::kHousekeeping, kHousekeepingUs, nullptr,           0,              50,            &App::task_housekeeping},
    {"payload",      Task::kWrench,       kPayloadUs,      nullptr,           kPayloadPhaseUs, 250,          &App::task_payload},
    {"planner",      Task::kTrajectory,   kTickUs,         nullptr,           0,              kPlanEvalUs,   &App::task_planner},
};

App::App(hal::Board& board)
    : board_(board),
      clock_(board.clock()),
      session_(board.host_link()),
      servos_(board.servo_bus(), dxl::default_servo_config()),
      sched_(kTaskTable) {}

void App::begin() {
    const uint64_t now = clock_.now_us();
    boot_us_ = now;
    last_step_us_ = now;
    note_params_loaded(params_.load(board_.param_store()), now);
    const hal::BootInfo info = board_.boot_info();
    if (info.watchdog_reset) {
        raise_fault(FaultBit::kWatchdogReset, now);
        log(proto::LogLevel::kError, "restarted by the loop watchdog", now);
    } else if (info.fault_type != 0) {
        raise_fault(FaultBit::kCrashReset, now);
    }

    // The servo manager takes the loaded parameters; its boot sequence starts below.
    servos_.reconfigure(servo_config(params_));
    traj_.configure(params_.arm(), params_.motion_limits());
    traj_.reset(arm::JointAngles{}, now);
    take_payload_params(params_.arm(), now, true);
    params_generation_ = params_.generation();
    set_rates();  // every row gets its period: the schedule starts with the next step()
    servos_.begin(now);
    // The restart policy: the servos may have kept torque on through our reset (they hold
    // their last goal); hold where they are, or turn the torque off explicitly.
    restore_torque_ = params_.app().boot_torque == proto::BootTorque::kHold;
    if (!restore_torque_) servos_.set_torque(false);
    board_.set_led_mode(hal::kLedBooting);
    // From here on a loop that stops running resets the board (fed by task_housekeeping).
    board_.watchdog().start();
}

uint32_t App::period_of(const Row& row) const {
    if (row.rate_hz == nullptr) return row.period_us;
    const uint32_t hz = app_.*row.rate_hz;
    if (hz == 0) return kOffPeriodUs;
    return row.period_us != 0 ? row.period_us : 1000000u / hz;
}

void App::set_rates() {
    // The values the periodic tasks read, loaded once per parameter change.
    app_ = params_.app();
    uav_ = params_.uav();
    heartbeat_timeout_us_ = static_cast<uint32_t>(app_.heartbeat_timeout_ms) * 1000u;
    for (size_t i = 0; i < kTaskRows; ++i) sched_.set_period(i, period_of(kTaskTable[i]));
    // The preview task runs at the trajectory rate (its row); whole previews go out at theirs.
    const uint32_t preview_hz = app_.preview_hz;
    preview_period_us_ = preview_hz == 0 ? 0 : 1000000u / preview_hz;
    int n = static_cast<int>(app_.preview_samples);
    if (n > arm::WrenchPreview::kMaxSamples) n = arm::WrenchPreview::kMaxSamples;
    const uint32_t dt_us = static_cast<uint32_t>(app_.preview_dt_ms) * 1000u;
    if (preview_.step_us() != dt_us || preview_samples_ != n) {
        preview_.configure(dt_us, n);
        preview_samples_ = n;
    }
}

void App::apply_params(uint64_t now_us) {
    if (params_.generation() == params_generation_) return;
    params_generation_ = params_.generation();
    set_rates();
    const dxl::ServoManagerConfig cfg = servo_config(params_);
    if (!servo_params_equal(cfg, servos_.config())) {
        // Only reached with torque off (on_set_param refuses servo changes otherwise).
        servos_.reconfigure(cfg);
        servos_.begin(now_us);
        mode_ = Mode::kBoot;
    }
    const arm::JointState here = traj_.sample(now_us);
    const arm::ArmParams arm = params_.arm();
    traj_.configure(arm, params_.motion_limits());
    traj_.reset(arm::JointAngles{here.theta_rad[0], here.theta_rad[1]}, now_us);
    take_payload_params(arm, now_us, false);
}

bool App::room_in_step(uint32_t cost_us) const {
    return clock_.now_us() - step_start_us_ + cost_us <= kStepBudgetUs;
}

// ----------------------------------------------------------------------------- the loop

void App::step() {
    const uint64_t now = clock_.now_us();
    // Before anything was due: the board woke the loop because input arrived (host bytes or
    // a servo reply). Host frames are then taken in this pass, not at the next 1 ms tick.
    const bool woke_for_input = loop_count_ > 0 && now < next_wake_us();
    step_start_us_ = now;
    const uint64_t period = now - last_step_us_;
    if (loop_count_ > 0 && period > kStallUs) on_stall(now, period);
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
    note_task_time(Task::kServoIo, static_cast<uint32_t>(clock_.now_us() - io_start));

    const uint64_t due_before = sched_.next_due_us();
    if (due_before + kTickUs < now) loop_overruns_++;
    if (woke_for_input) sched_.make_due(kLinkRow, now);
    sched_.run_due(*this, now, [this] { return clock_.now_us(); },
                   [this] { return board_.cycle_count(); });
    for (size_t i = 0; i < kTaskRows; ++i)
        note_task_time(kTaskTable[i].report_as, sched_.timing(i).last_us);
    const uint64_t busy = clock_.now_us() - now;
    if (busy > loop_busy_max_us_) loop_busy_max_us_ = static_cast<uint16_t>(busy > 0xFFFF ? 0xFFFF : busy);
}

void App::on_stall(uint64_t now_us, uint64_t gap_us) {
    // Re-anchor the plan rather than decelerate from the measured state: while the loop
    // stood still the servos held (or reached) the last goal they were sent, which is the
    // plan's state at the stall, so the plan resumed from that state matches the arm without
    // waiting for a fresh servo read (the bus stalled too: the latest reading is as old as
    // the stall); the command the host gave, its trajectory_id and its preview keep their
    // meaning, just later; and it costs one pass over the queue, not a plan search on a pass
    // that is late already. The plan advances one tick over the stalled pass.
    traj_.delay(last_step_us_, gap_us - kTickUs);
    if (preview_period_us_ != 0) next_preview_us_ = now_us;  // a fresh preview at once
    reanchor_us_ = now_us;
    tracking_bad_since_us_ = 0;
    stalls_++;
    if (gap_us < kStallLogUs) return;  // short ones show in STATUS loop_period_max_us
    LogText t;
    t.add("loop stalled ").num(static_cast<uint32_t>(gap_us / 1000u)).add(" ms: plan delayed");
    log(proto::LogLevel::kWarn, t.c_str(), now_us);
}

void App::feed_watchdog_if_healthy() {
    // Healthy: the scheduler is running its table, the rows that move the arm and listen to
    // the host (link, trajectory) included, since the previous feed. A hang anywhere (a
    // task, the bus poll, the USB work between passes, an interrupt storm) stops the feed.
    static_assert(kTaskTable[kLinkRow].run == &App::task_link &&
                      kTaskTable[kTrajectoryRow].run == &App::task_trajectory,
                  "the rows the watchdog feed checks");
    const uint32_t link = sched_.timing(kLinkRow).runs;
    const uint32_t traj = sched_.timing(kTrajectoryRow).runs;
    const bool healthy = link != fed_link_runs_ && traj != fed_traj_runs_;
    fed_link_runs_ = link;
    fed_traj_runs_ = traj;
    if (healthy) board_.watchdog().feed();
}

void App::check_heartbeat(uint64_t now_us) {
    if (!session_.open() || now_us - last_heartbeat_us_ <= heartbeat_timeout_us_) return;
    session_.set_open(false);  // the host must HELLO again
    log(proto::LogLevel::kWarn, "heartbeat lost: session closed", now_us);
    raise_fault(FaultBit::kHeartbeatTimeout, now_us);
}

uint64_t App::telemetry_t_us(uint64_t now_us) const {
    // The latest servo read's time, unless it is from before a stall (the plan was moved
    // since, so its time no longer names the same planned state).
    return measured_t_us_ != 0 && measured_t_us_ >= reanchor_us_ ? measured_t_us_ : now_us;
}

uint64_t App::next_wake_us() const {
    const uint64_t wake = sched_.next_due_us();
    const uint64_t bus = servos_.next_event_us();
    return bus < wake ? bus : wake;
}

void App::note_task_time(Task task, uint32_t us) {
    const size_t i = static_cast<size_t>(task);
    if (i < proto::kTaskCount && us > task_worst_us_[i])
        task_worst_us_[i] = static_cast<uint16_t>(us > 0xFFFF ? 0xFFFF : us);
}

void App::log(proto::LogLevel level, const char* text, uint64_t now_us) {
    session_.log(level, text, now_us, params_.app().log_max_per_s);
}

void App::note_params_loaded(hal::StoreStatus st, uint64_t now_us) {
    if (st == hal::StoreStatus::kCorrupt) {
        raise_fault(FaultBit::kParamsDefaulted, now_us);
        log(proto::LogLevel::kError, "params: stored record corrupt, all defaults", now_us);
    } else if (params_.defaulted_on_load() > 0) {
        raise_fault(FaultBit::kParamsDefaulted, now_us);
        LogText t;
        t.add("params: ").num(params_.defaulted_on_load()).add(" stored values refused, defaults (first id ")
            .hex(params_.first_defaulted_id(), 2).add(")");
        log(proto::LogLevel::kError, t.c_str(), now_us);
    }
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
    // Each joint with the time its own servo was read: with per-servo reads the other joint's
    // value is a transaction older, and feeding it again with the newer time would look like
    // a joint that stood still and then jumped.
    for (int j = 0; j < 2; ++j) {
        if (m.joint[j].valid && m.joint[j].t_us != est_t_us_[j]) {
            est_t_us_[j] = m.joint[j].t_us;
            est_[j].update(m.joint[j].angle_rad, m.joint[j].t_us);
            // Joint 2's holding torque for the payload estimator: integer sums while still.
            if (j == 1 && pay_.window_open && arm::Trajectory::at_rest(last_plan_)) {
                const uint16_t tick = m.joint[1].tick;
                pay_.window_tick_sum += tick;
                pay_.window_load_sum += m.joint[1].load_units;
                pay_.window_reads++;
                if (tick < pay_.window_tick_min) pay_.window_tick_min = tick;
                if (tick > pay_.window_tick_max) pay_.window_tick_max = tick;
            }
        }
    }
    if (!m.joint[0].valid || !m.joint[1].valid) return;
    measured_t_us_ = m.t_us;
    if (mode_ == Mode::kBoot && servos_.ready()) finish_boot(now_us);
    // With torque off the plan follows the arm, so torque-on holds where it is.
    if (!torque_wanted_) {
        traj_.reset(arm::JointAngles{m.joint[0].angle_rad, m.joint[1].angle_rad}, now_us);
        standing_.reset();
    } else {
        const float angle_rad[2] = {m.joint[0].angle_rad, m.joint[1].angle_rad};
        standing_.update(last_plan_, angle_rad, m.t_us);
    }
}

// ----------------------------------------------------------------------------- tasks

void App::task_trajectory(uint64_t now_us) {
    if (payload_.pending() > 0 && payload_.pending_at(0).t_us <= now_us) apply_payload_events(now_us);
    plan_step(now_us, 0);  // a pending plan takes over at its start time, before sampling
    traj_.update(now_us);
    last_plan_ = traj_.sample(now_us);
    last_plan_t_us_ = now_us;
    if (!servos_.torque_on() || !servos_.ready()) return;
    servos_.set_goals(last_plan_.theta_rad, 2);
    if (mode_ == Mode::kMoving && !traj_.busy(now_us) && !traj_.planning()) mode_ = Mode::kHold;
}

void App::task_planner(uint64_t now_us) {
    if (traj_.planning()) plan_step(now_us, room_in_step(kPlanEvalUs) ? 1 : 0);
}

void App::plan_step(uint64_t now_us, int max_evals) {
    if (!traj_.planning()) return;
    if (!traj_.plan_step(now_us, max_evals) && traj_.last_deferred_status() != arm::PlanStatus::kOk)
        log(proto::LogLevel::kWarn, "plan: limits not met exactly", now_us);
}

void App::task_housekeeping(uint64_t now_us) {
    feed_watchdog_if_healthy();
    update_faults(now_us);
    log_boot_retry(now_us);
    uint8_t led = hal::kLedIdle;
    if (mode_ == Mode::kBoot) led = hal::kLedBooting;
    else if (mode_ == Mode::kFault) led = hal::kLedFault;
    else if (session_.open()) led = hal::kLedLinked;
    board_.set_led_mode(led);
}

// ----------------------------------------------------------------------------- policy

bool App::set_torque(bool on) {
    const bool ok = servos_.set_torque(on);
    torque_wanted_ = on && ok;
    return ok;
}

bool App::hold_present_pose(uint64_t now_us, bool even_if_faulted) {
    if ((!even_if_faulted && (faults_latched_ & kSevereFaults) != 0) || !servos_.ready())
        return false;
    const dxl::Measured& m = servos_.measured();
    if (!m.joint[0].valid || !m.joint[1].valid) return false;
    // The servos' own reading, not the filtered estimate: the bus holds exactly these ticks.
    traj_.reset(arm::JointAngles{m.joint[0].angle_rad, m.joint[1].angle_rad}, now_us);
    standing_.reset();
    if (!set_torque(true)) return false;
    trajectory_id_++;
    return true;
}

void App::finish_boot(uint64_t now_us) {
    // With fault_policy HOLD a fault latched meanwhile (a joint hanging past its limit) does
    // not stop the hold: holding still is what that policy does anyway.
    const bool policy_holds = params_.app().fault_policy == proto::FaultPolicy::kHold;
    if (restore_torque_ && !torque_wanted_ && !hold_present_pose(now_us, policy_holds)) {
        restore_torque_ = false;
        log(proto::LogLevel::kWarn, "boot: torque could not be put on: torque off", now_us);
    }
    if (restore_torque_ && !servos_.torque_on()) return;  // BOOT until the bus has applied it
    const bool held = restore_torque_;
    restore_torque_ = false;
    mode_ = torque_wanted_ ? Mode::kHold : Mode::kIdle;
    if (held) log(proto::LogLevel::kInfo, "boot: holding the pose the servos report", now_us);
    // A fault latched during BOOT waited for this (the policy does nothing while booting).
    if ((faults_latched_ & kSevereFaults) != 0) apply_fault_policy(now_us);
}

void App::log_boot_retry(uint64_t now_us) {
    const uint32_t retries = servos_.boot_retries();
    if (retries == boot_retries_logged_) return;
    boot_retries_logged_ = retries;
    const uint32_t missing = servos_.pending_faults();
    if (missing == 0) return;
    LogText t;
    t.add("boot: servo id");
    const char* sep = " ";
    for (int j = 0; j < 2; ++j) {
        if (!(missing & dxl::servo_fault(static_cast<size_t>(j), dxl::kFaultMissing))) continue;
        t.add(sep).num(servos_.config().joint[j].servo_id);
        sep = ", ";
    }
    t.add(" not answering, ping ").num(retries + 1).add(" in ")
        .num(servos_.boot_retry_delay_us() / 1000u).add(" ms");
    log(proto::LogLevel::kWarn, t.c_str(), now_us);
}

NackCode App::motion_allowed() const {
    if (mode_ == Mode::kBoot) return NackCode::kServoFault;  // servos booting
    if ((faults_latched_ & kSevereFaults) != 0 || mode_ == Mode::kFault) {
        return (faults_latched_ & kServoFaults) != 0 ? NackCode::kServoFault
                                                     : NackCode::kWrongMode;
    }
    if (!servos_.ready()) return NackCode::kServoFault;
    // The requested state counts: the bus applies a torque change a cycle later, and a
    // command must not be refused (or accepted) on the stale one.
    if (!torque_wanted_) return NackCode::kWrongMode;
    return kAccepted;
}

void App::apply_fault_policy(uint64_t now_us) {
    if (mode_ == Mode::kBoot) return;  // nothing is moving yet
    if (params_.app().fault_policy == proto::FaultPolicy::kTorqueOff) {
        if (torque_wanted_) torque_lost_to_fault_ = true;  // CLEAR_FAULTS puts it back
        set_torque(false);
    } else {
        traj_.stop_deferred(now_us, kReplanLeadUs);
    }
    if (mode_ != Mode::kIdle || torque_wanted_) mode_ = Mode::kFault;
    log(proto::LogLevel::kError, "fault latched: policy applied", now_us);
}

void App::leave_fault_mode_if_clear() {
    if (mode_ == Mode::kFault && (faults_latched_ & kSevereFaults) == 0)
        mode_ = torque_wanted_ ? Mode::kHold : Mode::kIdle;
}

}  // namespace uavarm::app
