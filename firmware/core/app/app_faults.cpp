// Fault evaluation: what the servos, the heartbeat, the loop and the joints report, turned
// into STATUS fault bits, and latching. What a latched fault does is policy (app.cpp).
#include <cmath>

#include "core/app/app.hpp"

namespace uavarm::app {

using proto::FaultBit;

namespace {

constexpr float kLimitMarginRad = 0.035f;      // 2 deg of measurement beyond a joint limit
constexpr float kTrackingErrorRad = 0.35f;     // planned vs measured: 20 deg
constexpr uint64_t kTrackingErrorUs = 300000;  // ... for 300 ms

// Servo manager fault flags (one byte per servo) to STATUS fault bits.
uint32_t map_servo_faults(uint32_t f) {
    uint32_t out = 0;
    if (f & dxl::servo_fault(0, kDxlNoReplyFlags)) out |= FaultBit::kServo1NoReply;
    if (f & dxl::servo_fault(1, kDxlNoReplyFlags)) out |= FaultBit::kServo2NoReply;
    if (f & dxl::servo_fault(0, kDxlHardwareFlags)) out |= FaultBit::kServo1HwError;
    if (f & dxl::servo_fault(1, kDxlHardwareFlags)) out |= FaultBit::kServo2HwError;
    return out;
}

}  // namespace

void App::update_faults(uint64_t now_us) {
    check_heartbeat(now_us);  // also before every frame is taken (task_link)
    uint32_t active = map_servo_faults(servos_.faults());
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
    // Servos the boot is still pinging (not powered yet): NO_REPLY while it lasts, never
    // latched, so that nothing but the answer is needed to go on.
    const uint32_t waiting = map_servo_faults(servos_.pending_faults());
    // Keep the stickier bits that only events set (stop button, crash, defaults).
    faults_active_ = active | waiting | (faults_active_ & kEventFaults);
    raise_fault(active, now_us);
}

void App::raise_fault(uint32_t bits, uint64_t now_us) {
    faults_active_ |= bits;
    const uint32_t fresh = bits & ~faults_latched_;
    faults_latched_ |= bits;
    if ((fresh & kSevereFaults) != 0) apply_fault_policy(now_us);
}

}  // namespace uavarm::app
