#include "core/app/standing_offset.hpp"

#include <cmath>

#include "core/arm/fastmath.hpp"
#include "core/arm/trajectory.hpp"

namespace uavarm::app {

namespace {

float clamp_max(float v) {
    if (v > StandingOffset::kMaxRad) return StandingOffset::kMaxRad;
    if (v < -StandingOffset::kMaxRad) return -StandingOffset::kMaxRad;
    return v;
}

float deadband(float v) { return std::fabs(v) < StandingOffset::kDeadbandRad ? 0.0f : v; }

}  // namespace

void StandingOffset::reset() {
    offset1_rad_ = sag2_rad_ = 0.0f;
    started_ = false;
}

void StandingOffset::update(const arm::JointState& plan, const float angle_rad[2],
                            uint64_t t_us) {
    if (!arm::Trajectory::at_rest(plan)) {
        last_t_us_ = t_us;  // hold; the time spent moving is not smoothing time
        return;
    }
    float gain = 1.0f;
    if (started_) {
        const float dt_s = t_us > last_t_us_ ? static_cast<float>(t_us - last_t_us_) * 1e-6f : 0.0f;
        gain = dt_s < kTauS ? dt_s / kTauS : 1.0f;
    }
    started_ = true;
    last_t_us_ = t_us;
    const float d1 = angle_rad[0] - plan.theta_rad[0];
    if (d1 == d1) offset1_rad_ += gain * (clamp_max(d1) - offset1_rad_);  // NaN: nothing learnt
    const float d2 = angle_rad[1] - plan.theta_rad[1];
    const float s2 = arm::sincos_f(plan.theta_rad[1]).s;
    if (d2 == d2 && std::fabs(s2) >= kMinSin) sag2_rad_ += gain * (clamp_max(d2 / s2) - sag2_rad_);
}

float StandingOffset::joint1_offset_rad() const { return deadband(offset1_rad_); }

float StandingOffset::joint2_sag_rad() const { return deadband(sag2_rad_); }

}  // namespace uavarm::app
