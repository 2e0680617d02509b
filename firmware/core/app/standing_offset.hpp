// The servos' standing offsets: where the arm really hangs against where the plan holds it.
//
// A position-controlled servo under a steady load sits off its goal by the error its P gain
// needs for that torque: the XL-320 holding a 0.5 kg payload out at 140 degrees sags by ~25
// ticks, 2.7 degrees at joint 2 behind the 8/3 stage, and the payload's radius about joint 1
// (so the arm's yaw inertia, ~r^2) is 11 % smaller than planned. The preview predicts the
// wrench of the arm as it will hang: plan + these offsets. They are learnt only while the whole
// plan rests (a moving joint's tracking lag is no sag), held while it moves, and offsets within
// a servo tick's quantization are taken as none.
#pragma once

#include <cstdint>

#include "core/arm/dynamics.hpp"

namespace uavarm::app {

class StandingOffset {
public:
    static constexpr float kTauS = 0.25f;          // smoothing of the measured offset
    static constexpr float kDeadbandRad = 0.006f;  // ~1.2 ticks at joint 1: quantization
    static constexpr float kMaxRad = 0.2f;         // beyond: a tracking fault, not a sag

    void reset();
    // plan: the setpoint at (about) the measurement time; angle_rad: the measured angles.
    void update(const arm::JointState& plan, const float angle_rad[2], uint64_t t_us);
    // The smoothed offset of a joint (0 or 1) with the deadband applied (rad).
    float offset_rad(int joint) const;

private:
    float raw_rad_[2] = {0.0f, 0.0f};
    uint64_t last_t_us_ = 0;
    bool started_ = false;
};

}  // namespace uavarm::app
