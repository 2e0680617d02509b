// The firmware application: commands from the host, the trajectory, the servo bus, the
// wrench and its preview, telemetry, and the failsafes, on a fixed-rate schedule.
//
// One class in five files: app.cpp (the loop, the task table, modes and policy),
// app_commands.cpp (frames in, commands, replies), app_telemetry.cpp (JOINT_STATE, WRENCH,
// WRENCH_PREVIEW, STATUS), app_faults.cpp (fault evaluation and latching; the fault bit
// groups are in fault_masks.hpp), app_payload.cpp (the payload schedule, PAYLOAD_EVENT, the
// payload estimator and PAYLOAD).
//
// Modes: BOOT (servos being pinged, then the restart policy applied) -> HOLD (torque on,
// still; boot_torque HOLD) or IDLE (torque off; boot_torque OFF); HOLD <-> MOVING, IDLE <->
// HOLD by TORQUE; FAULT while a severe fault is latched (the fault policy was applied:
// decelerate and hold, or torque off) until CLEAR_FAULTS, which (boot_torque HOLD) puts the
// torque back on, holding the pose the servos report, when the fault had taken it. Motion
// commands need an open session (a HELLO with the same schema hash) and torque on; every
// refusal is a NACK with a reason and moves nothing.
#pragma once

#include <cstdint>

#include "core/app/fault_masks.hpp"
#include "core/app/joint_estimator.hpp"
#include "core/app/params.hpp"
#include "core/app/payload_estimator.hpp"
#include "core/app/scheduler.hpp"
#include "core/app/session.hpp"
#include "core/app/standing_offset.hpp"
#include "core/arm/dynamics.hpp"
#include "core/arm/payload.hpp"
#include "core/arm/preview.hpp"
#include "core/arm/thesis_model.hpp"
#include "core/arm/trajectory.hpp"
#include "core/dxl/servo_manager.hpp"
#include "hal/board.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

// Firmware version reported in HELLO_REPLY.
constexpr uint8_t kFwVersion[3] = {0, 1, 0};

constexpr uint32_t kTickUs = 1000;  // the 1 kHz tick: STATUS.loop_period_us
// Every move is planned by the planner task (the last of each loop pass, one evaluation when
// the pass has room: 1 for a move from rest, 3-8 from a moving state, up to ~13 when it must
// brake first) and takes over this long after the command from the state the plan has then.
constexpr uint32_t kReplanLeadUs = 10000;

class App {
public:
    static constexpr size_t kTaskRows = 9;
    static constexpr size_t kLinkRow = 0;        // kTaskTable rows the watchdog feed checks
    static constexpr size_t kTrajectoryRow = 1;
    using Row = TaskRow<App>;
    using Schedule = Scheduler<App, kTaskRows>;
    // The task table (app.cpp), run in this order in every loop pass.
    static const Row kTaskTable[kTaskRows];  // defined constexpr

    explicit App(hal::Board& board);

    // Loads the parameters, configures every module and starts the servo boot sequence.
    void begin();
    // One pass of the main loop at the board clock's current time.
    void step();
    // When the loop must run next (the board sleeps until then or until input arrives).
    uint64_t next_wake_us() const;

    proto::Mode mode() const { return mode_; }
    uint32_t faults_active() const { return faults_active_; }
    uint32_t faults_latched() const { return faults_latched_; }
    const arm::Trajectory& trajectory() const { return traj_; }
    const arm::WrenchPreview& preview() const { return preview_; }
    const dxl::ServoManager& servos() const { return servos_; }
    const Session& session() const { return session_; }
    // The payload the wrench model uses over time, and its online estimate.
    const arm::PayloadSchedule& payload() const { return payload_; }
    const PayloadEstimator& payload_estimator() const { return payload_est_; }
    proto::PayloadEstimateState payload_estimate_state() const { return pay_.state; }
    const ParamTable& params() const { return params_; }
    const Schedule& scheduler() const { return sched_; }
    // Loop passes that came more than 6 ms after the previous one (the plan was re-anchored).
    uint32_t stalls() const { return stalls_; }
    // Cycle profile of the servo bus work done outside the scheduler (for the budget).
    const TaskTiming& servo_io_timing() const { return servo_io_; }

private:
    // ---- the loop (app.cpp)
    uint32_t period_of(const Row& row) const;  // from the row and the parameters
    void set_rates();
    void apply_params(uint64_t now_us);
    // The current loop pass can still spend cost_us within its budget.
    bool room_in_step(uint32_t cost_us) const;
    void note_task_time(proto::Task task, uint32_t us);
    void update_measured(uint64_t now_us);
    // A loop pass gap_us after the previous one (more than kStallUs): the plan's time base
    // moves by the stall, so the setpoint goes on from where it was.
    void on_stall(uint64_t now_us, uint64_t gap_us);
    // Feeds the watchdog when the link and trajectory rows ran since the last feed.
    void feed_watchdog_if_healthy();
    // HEARTBEAT_TIMEOUT (session closed, fault policy) when the last HEARTBEAT is older than
    // heartbeat_timeout_ms at now_us.
    void check_heartbeat(uint64_t now_us);
    // The time telemetry reports the state at: the latest servo read's, or now.
    uint64_t telemetry_t_us(uint64_t now_us) const;
    arm::JointState measured_state() const;
    void log(proto::LogLevel level, const char* text, uint64_t now_us);
    // After a parameter load: PARAMS_DEFAULTED and a LOG line when the record was corrupt or
    // values in it were refused.
    void note_params_loaded(hal::StoreStatus st, uint64_t now_us);

    // ---- tasks: the rows of kTaskTable
    void task_link(uint64_t now_us);          // app_commands.cpp
    void task_trajectory(uint64_t now_us);    // app.cpp
    void task_joint_state(uint64_t now_us);   // app_telemetry.cpp
    void task_wrench(uint64_t now_us);        // app_telemetry.cpp
    void task_preview(uint64_t now_us);       // app_telemetry.cpp
    void task_status(uint64_t now_us);        // app_telemetry.cpp
    void task_housekeeping(uint64_t now_us);  // app.cpp
    void task_payload(uint64_t now_us);       // app_payload.cpp
    void task_planner(uint64_t now_us);       // app.cpp
    // Advances a pending plan (logs a plan that could not meet the limits exactly).
    void plan_step(uint64_t now_us, int max_evals);

    // ---- modes and policy (app.cpp)
    // Asks the servos for torque on/off and remembers the request (the bus applies it a
    // cycle later; modes and refusals follow the request, not the stale bus state).
    bool set_torque(bool on);
    // Torque on, holding the pose the servos report (the plan is reset there first, so
    // nothing moves): TORQUE 1 and the restart policy. False when the servos are not ready,
    // a position is unknown or (unless even_if_faulted) a severe fault is latched.
    bool hold_present_pose(uint64_t now_us, bool even_if_faulted = false);
    // The restart policy at the end of BOOT: torque on holding (boot_torque HOLD), then HOLD
    // once the bus has applied it; or IDLE.
    void finish_boot(uint64_t now_us);
    // A LOG line for each new boot ping round that found a servo missing.
    void log_boot_retry(uint64_t now_us);
    proto::NackCode motion_allowed() const;
    void apply_fault_policy(uint64_t now_us);
    // FAULT ends once no severe fault is latched: back to HOLD or IDLE as torque was asked.
    void leave_fault_mode_if_clear();

    // ---- the payload (app_payload.cpp)
    // At begin() (boot) and whenever the parameters change: the arm the payload hangs from;
    // m3_kg / payload_radius_m set anew become the payload in use at once.
    void take_payload_params(const arm::ArmParams& arm, uint64_t now_us, bool boot);
    // The scheduled changes due at now_us take effect (from the trajectory task, 500 Hz).
    void apply_payload_events(uint64_t now_us);
    void change_payload_now(float mass_kg, float radius_m, uint64_t now_us);
    // One still window into the estimator, and its state.
    void estimate_payload(uint64_t now_us);
    // payload_source: the payload in use follows the estimate (or goes back to the configured).
    void adopt_payload_estimate(uint64_t now_us);
    void send_payload(uint64_t now_us);

    // ---- faults (app_faults.cpp)
    void update_faults(uint64_t now_us);
    void raise_fault(uint32_t bits, uint64_t now_us);

    // ---- commands (app_commands.cpp)
    // What a handler knows about the frame it runs for, and the NACK detail it may set.
    struct Incoming {
        const proto::FrameView& frame;
        uint64_t now_us;
        uint16_t detail;  // the joint, parameter or field a NACK is about
    };
    void on_frame(const proto::FrameView& f, uint64_t now_us);
    void on_reject(const proto::RejectInfo& r);
    // Decodes the frame and runs its handler (proto::dispatch); returns kAccepted or the
    // NACK code, with in.detail set for the NACK. Never called for a duplicate.
    proto::NackCode dispatch(Incoming& in);
    // The handlers proto::dispatch calls, one per host -> firmware message of the schema.
    // HELLO and HEARTBEAT answer themselves (HELLO_REPLY, TIME_SYNC); the commands return
    // kAccepted (ACK) or why not (NACK).
    template <class R, class H, class... A>
    friend R proto::dispatch(uint8_t, const uint8_t*, size_t, H&, R, R, A&&...);
    proto::NackCode on_hello(const proto::Hello& m, Incoming& in);
    proto::NackCode on_heartbeat(const proto::Heartbeat& m, Incoming& in);
    proto::NackCode on_set_joint_target(const proto::SetJointTarget& m, Incoming& in);
    proto::NackCode on_set_cartesian_target(const proto::SetCartesianTarget& m, Incoming& in);
    proto::NackCode on_stop(const proto::Stop& m, Incoming& in);
    proto::NackCode on_torque(const proto::Torque& m, Incoming& in);
    proto::NackCode on_set_param(const proto::SetParam& m, Incoming& in);
    proto::NackCode on_get_param(const proto::GetParam& m, Incoming& in);
    proto::NackCode on_params_store(const proto::ParamsStore& m, Incoming& in);
    proto::NackCode on_clear_faults(const proto::ClearFaults& m, Incoming& in);
    proto::NackCode on_enter_bootloader(const proto::EnterBootloader& m, Incoming& in);
    proto::NackCode on_payload_event(const proto::PayloadEvent& m, Incoming& in);  // app_payload.cpp
    void send_param_value(uint16_t seq, size_t index);

    // ---- telemetry (app_telemetry.cpp)
    // The wrench, centres of mass and inertia at one joint state, with the payload in force
    // at t_us (one half of WRENCH).
    void fill_wrench(const arm::JointState& s, uint64_t t_us, proto::WrenchState& out);
    void send_preview(uint64_t now_us);  // both frames of a whole window, when due

    hal::Board& board_;
    hal::Clock& clock_;
    ParamTable params_;
    Session session_;
    arm::Trajectory traj_;
    arm::WrenchPreview preview_;
    // What the periodic tasks read, loaded by set_rates() whenever a parameter changes (the
    // rare paths read params_ itself, which a SET_PARAM changes at once).
    AppParams app_;
    UavParams uav_;
    uint32_t heartbeat_timeout_us_ = 0;  // checked before every link pass (1 kHz)
    int preview_samples_ = 0;
    uint32_t preview_period_us_ = 0;  // between two sends; 0: off
    uint64_t next_preview_us_ = 0;
    arm::JointState last_plan_{};  // setpoint of the last trajectory tick
    uint64_t last_plan_t_us_ = 0;
    dxl::ServoManager servos_;
    Schedule sched_;
    JointEstimator est_[2];
    uint64_t est_t_us_[2] = {};  // time of the servo read each estimator last took
    StandingOffset standing_;  // servo sag under load, for the preview
    // The payload (app_payload.cpp): the schedule the wrench and the preview read, the
    // estimator, the still window it learns from (joint 2's reads summed while the plan
    // rests), and what PAYLOAD reports.
    arm::PayloadSchedule payload_;
    PayloadEstimator payload_est_;
    struct PayloadBook {
        float configured_kg = 0.0f;  // the prior: m3_kg as the events that took effect replaced it
        float configured_radius_m = 0.0f;
        float param_kg = 0.0f;  // m3_kg and payload_radius_m as last loaded: a change is a SET_PARAM
        float param_radius_m = 0.0f;
        uint64_t last_change_us = 0;  // the payload in use changed (any cause)
        uint64_t event_us = 0;        // an event took effect: the load moved, let it settle
        uint64_t last_adopt_us = 0;
        uint64_t still_since_us = 0;  // holding still since (0: not)
        uint64_t next_send_us = 0;
        uint32_t window_tick_sum = 0;
        int32_t window_load_sum = 0;
        uint16_t window_reads = 0;
        uint16_t window_tick_min = 0xFFFF;
        uint16_t window_tick_max = 0;
        bool window_open = false;
        uint16_t changes = 0;
        uint16_t events_applied = 0;
        bool latest_is_event = false;  // the latest change was a PAYLOAD_EVENT (not set now)
        proto::PayloadEventKind last_kind = proto::PayloadEventKind::kNone;
        proto::PayloadEstimateState state = proto::PayloadEstimateState::kOff;
    } pay_;

    proto::Mode mode_ = proto::Mode::kBoot;
    uint32_t faults_active_ = 0;
    uint32_t faults_latched_ = 0;
    uint32_t params_generation_ = 0;
    uint32_t measured_seq_ = 0;
    uint64_t measured_t_us_ = 0;
    uint64_t last_heartbeat_us_ = 0;
    uint64_t tracking_bad_since_us_ = 0;
    uint64_t boot_us_ = 0;
    uint64_t reanchor_us_ = 0;  // end of the latest stall (the plan's time base moved)
    uint32_t stalls_ = 0;
    uint32_t fed_link_runs_ = 0;  // the rows' run counts at the last watchdog feed
    uint32_t fed_traj_runs_ = 0;
    uint16_t trajectory_id_ = 0;
    uint16_t preview_id_ = 0;
    bool torque_wanted_ = false;
    // The restart policy asks for torque on at the end of BOOT (boot_torque HOLD after a
    // restart or a CLEAR_FAULTS that re-booted the servos); a TORQUE command cancels it.
    bool restore_torque_ = false;
    // A fault took the torque (policy TORQUE_OFF, or a servo re-boot): CLEAR_FAULTS puts it back.
    bool torque_lost_to_fault_ = false;
    uint32_t boot_retries_logged_ = 0;

    // Loop timing since the last STATUS.
    uint64_t last_step_us_ = 0;
    uint64_t step_start_us_ = 0;  // start of the current loop pass
    uint32_t loop_count_ = 0;
    uint32_t loop_overruns_ = 0;
    uint32_t overruns_seen_ = 0;
    uint16_t loop_period_max_us_ = 0;
    uint16_t loop_busy_max_us_ = 0;
    uint16_t task_worst_us_[proto::kTaskCount] = {};

    TaskTiming servo_io_;
};

}  // namespace uavarm::app
