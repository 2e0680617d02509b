// The firmware application: commands from the host, the trajectory, the servo bus, the
// wrench and its preview, telemetry, and the failsafes, on a fixed-rate schedule.
//
// Modes: BOOT (servos being pinged) -> IDLE (torque off) -> HOLD (torque on, still) <->
// MOVING; FAULT while a severe fault is latched (the fault policy was applied: decelerate
// and hold, or torque off) until CLEAR_FAULTS. Motion commands need an open session (a
// HELLO with the same schema hash) and torque on; every refusal is a NACK with a reason and
// moves nothing.
#pragma once

#include <cstdint>

#include "core/app/joint_estimator.hpp"
#include "core/app/params.hpp"
#include "core/app/scheduler.hpp"
#include "core/app/session.hpp"
#include "core/app/standing_offset.hpp"
#include "core/arm/dynamics.hpp"
#include "core/arm/preview.hpp"
#include "core/arm/thesis_model.hpp"
#include "core/arm/trajectory.hpp"
#include "core/dxl/servo_manager.hpp"
#include "hal/board.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

// Faults that stop motion and apply the fault policy when they latch.
constexpr uint32_t kSevereFaults =
    proto::FaultBit::kHeartbeatTimeout | proto::FaultBit::kServo1NoReply |
    proto::FaultBit::kServo2NoReply | proto::FaultBit::kServo1HwError |
    proto::FaultBit::kServo2HwError | proto::FaultBit::kJoint1Limit |
    proto::FaultBit::kJoint2Limit | proto::FaultBit::kTrackingError |
    proto::FaultBit::kStopButton;

// Firmware version reported in HELLO_REPLY.
constexpr uint8_t kFwVersion[3] = {0, 1, 0};

class App {
public:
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
    const ParamTable& params() const { return params_; }
    const Scheduler& scheduler() const { return sched_; }
    // Cycle profile of the servo bus work done outside the scheduler (for the budget).
    const TaskTiming& servo_io_timing() const { return servo_io_; }

private:
    // Scheduled tasks (static trampolines for the scheduler's function pointers).
    static void task_link(void* self, uint64_t now_us);
    static void task_trajectory(void* self, uint64_t now_us);
    static void task_joint_state(void* self, uint64_t now_us);
    static void task_wrench(void* self, uint64_t now_us);
    static void task_preview(void* self, uint64_t now_us);
    static void task_status(void* self, uint64_t now_us);
    static void task_housekeeping(void* self, uint64_t now_us);
    static void task_planner(void* self, uint64_t now_us);
    // Advances a pending plan (logs a plan that could not meet the limits exactly).
    void plan_step(uint64_t now_us, int max_evals);
    // The current loop pass can still spend cost_us within its budget.
    bool room_in_step(uint32_t cost_us) const;

    void on_frame(const proto::FrameView& f, uint64_t now_us);
    void on_reject(const proto::RejectInfo& r);
    // Executes a command (never called for a duplicate); returns kAccepted or the NACK code,
    // with detail set for the NACK.
    proto::NackCode execute(const proto::FrameView& f, uint64_t now_us, uint16_t& detail);
    proto::NackCode cmd_joint_target(const proto::SetJointTarget& m, uint64_t now_us,
                                     uint16_t& detail);
    proto::NackCode cmd_cartesian_target(const proto::SetCartesianTarget& m, uint64_t now_us,
                                         uint16_t& detail);
    proto::NackCode cmd_stop(const proto::Stop& m, uint64_t now_us);
    proto::NackCode cmd_torque(const proto::Torque& m, uint64_t now_us);
    proto::NackCode cmd_set_param(const proto::SetParam& m, uint16_t seq, uint16_t& detail);
    proto::NackCode cmd_get_param(const proto::GetParam& m, uint16_t seq, uint16_t& detail);
    proto::NackCode cmd_params_store(const proto::ParamsStore& m, uint64_t now_us);
    proto::NackCode cmd_clear_faults(const proto::ClearFaults& m, uint64_t now_us);
    void handle_hello(const proto::FrameView& f, uint64_t now_us);
    void handle_heartbeat(const proto::FrameView& f, uint64_t now_us);
    proto::NackCode motion_allowed() const;
    // Asks the servos for torque on/off and remembers the request (the bus applies it a
    // cycle later; modes and refusals follow the request, not the stale bus state).
    bool set_torque(bool on);

    void apply_params(uint64_t now_us);
    void set_rates();
    void update_measured(uint64_t now_us);
    void update_faults(uint64_t now_us);
    void raise_fault(uint32_t bits, uint64_t now_us);
    void apply_fault_policy(uint64_t now_us);
    void send_param_value(uint16_t seq, size_t index);
    void log(proto::LogLevel level, const char* text, uint64_t now_us);
    arm::JointState measured_state() const;
    void fill_wrench(const arm::JointState& s, float* force, float* torque, float* arm_com,
                     float* combined_com, float* arm_inertia, float* combined_inertia);
    void note_task_time(proto::Task task, uint32_t us);
    uint16_t task_id(proto::Task task) const { return static_cast<uint16_t>(task); }

    hal::Board& board_;
    hal::Clock& clock_;
    ParamTable params_;
    Session session_;
    arm::Trajectory traj_;
    arm::WrenchPreview preview_;
    struct HotParams {  // set by set_rates() whenever a parameter changes
        uint32_t joint_state_hz = 0;
        uint32_t wrench_hz = 0;
        uint32_t status_hz = 0;
        proto::WrenchModel wrench_model = proto::WrenchModel::kExact;
        float uav_mass_kg = 0.0f;
        arm::Sym3 uav_inertia_b{};
    };
    HotParams hot_;
    int preview_samples_ = 0;
    uint32_t preview_period_us_ = 0;  // between two sends; 0: off
    uint64_t next_preview_us_ = 0;
    arm::JointState last_plan_{};  // setpoint of the last trajectory tick
    uint64_t last_plan_t_us_ = 0;
    dxl::ServoManager servos_;
    Scheduler sched_;
    JointEstimator est_[2];
    StandingOffset standing_;  // servo sag under load, for the preview

    proto::Mode mode_ = proto::Mode::kBoot;
    uint32_t faults_active_ = 0;
    uint32_t faults_latched_ = 0;
    uint32_t params_generation_ = 0;
    uint32_t measured_seq_ = 0;
    uint64_t measured_t_us_ = 0;
    uint64_t last_heartbeat_us_ = 0;
    uint64_t tracking_bad_since_us_ = 0;
    uint64_t boot_us_ = 0;
    uint16_t trajectory_id_ = 0;
    uint16_t preview_id_ = 0;
    bool torque_wanted_ = false;

    // Loop timing since the last STATUS.
    uint64_t last_step_us_ = 0;
    uint64_t step_start_us_ = 0;  // start of the current loop pass
    bool phases_pending_ = false;  // the first pass has not run yet (see begin())
    uint32_t loop_count_ = 0;
    uint32_t loop_overruns_ = 0;
    uint32_t overruns_seen_ = 0;
    uint16_t loop_period_max_us_ = 0;
    uint16_t loop_busy_max_us_ = 0;
    uint16_t task_worst_us_[proto::kTaskCount] = {};

    int task_index_[8] = {};
    TaskTiming servo_io_;
};

}  // namespace uavarm::app
