// Rate and acceleration of a joint from its sampled angle: a fading-memory polynomial
// (alpha-beta-gamma) filter. The servos report position at ~400 Hz in 0.29 deg ticks (0.11
// deg at joint 2 behind the 8/3 stage); differencing that twice would be mostly noise.
//
// The samples are not evenly spaced (a per-servo read, a retried transaction, a late loop
// pass: from microseconds to tens of milliseconds apart), so the gains are not fixed: the
// filter forgets with a fixed time constant, and each update's discount is
// theta = exp(-dt / time_constant) for that update's spacing dt, from which the critically
// damped fading-memory gains follow (alpha = 1 - theta^3, beta = 1.5 (1 - theta^2)(1 - theta),
// gamma = 0.5 (1 - theta)^3). A sample microseconds after the previous one then moves the
// estimate by almost nothing (theta near 1), and one after a long gap is taken nearly at face
// value (theta near 0), where fixed gains divided a tick of noise by the tiny dt (and dt^2).
#pragma once

#include <cstdint>

namespace uavarm::app {

class JointEstimator {
public:
    // theta = 0.85 at the 2.5 ms bus cycle, the filter the firmware was tuned with.
    static constexpr float kDefaultTimeConstantS = 0.01538f;
    // Longer gaps (a servo silent, the loop stalled) restart the filter at the new sample.
    static constexpr uint64_t kMaxGapUs = 100000;

    explicit JointEstimator(float time_constant_s = kDefaultTimeConstantS);

    void reset(float angle_rad, uint64_t t_us);
    // A new sample at t_us (ignored unless strictly after the previous one).
    void update(float angle_rad, uint64_t t_us);

    bool valid() const { return valid_; }
    float angle_rad() const { return x_; }
    float rate_rad_s() const { return v_; }
    float accel_rad_s2() const { return a_; }

private:
    float inv_tau_;  // 1 / time constant, 1/s
    float x_ = 0.0f, v_ = 0.0f, a_ = 0.0f;
    uint64_t t_us_ = 0;
    bool valid_ = false;
};

}  // namespace uavarm::app
