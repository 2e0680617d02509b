// The servos' standing offsets: where the arm really hangs against where the plan holds it.
//
// A position-controlled servo under a steady load sits off its goal by the error its P gain
// needs for that torque, like a torsional spring: the XL-320 holding a 0.5 kg payload out at
// 140 degrees sags by ~25 ticks, 2.7 degrees at joint 2 behind the 8/3 stage, and the payload's
// radius about joint 1 (so the arm's yaw inertia, ~r^2) is 11 % smaller than planned. Joint 2's
// load is the link's weight, ~sin(theta2), so its sag is learnt as a compliance: the sag at
// |sin theta2| = 1, which predicts it along a plan that moves joint 2 too (and flips its sign
// across the hanging pose). Joint 1 (vertical axis, no weight to hold) keeps a plain offset.
// Both are learnt only while the whole plan rests (a moving joint's tracking lag is no sag),
// held while it moves; offsets within a servo tick's quantization are taken as none.
#pragma once

#include <cstdint>

#include "core/arm/dynamics.hpp"

namespace uavarm::app {

class StandingOffset {
public:
    static constexpr float kTauS = 0.25f;          // smoothing of the measured offsets
    static constexpr float kDeadbandRad = 0.006f;  // ~1.2 ticks at joint 1: quantization
    static constexpr float kMaxRad = 0.2f;         // beyond: a tracking fault, not a sag
    static constexpr float kMinSin = 0.3f;         // joint 2 near hanging: too little load

    void reset();
    // plan: the setpoint at (about) the measurement time; angle_rad: the measured angles.
    void update(const arm::JointState& plan, const float angle_rad[2], uint64_t t_us);
    // Joint 1's offset (rad), deadband applied.
    float joint1_offset_rad() const;
    // Joint 2's sag at |sin theta2| = 1 (rad): its offset at theta2 is this times sin(theta2).
    float joint2_sag_rad() const;

private:
    float offset1_rad_ = 0.0f;
    float sag2_rad_ = 0.0f;
    uint64_t last_t_us_ = 0;
    bool started_ = false;
};

}  // namespace uavarm::app
