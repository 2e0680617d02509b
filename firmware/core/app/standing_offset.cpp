#include "core/app/standing_offset.hpp"

#include <cmath>

namespace uavarm::app {

namespace {

constexpr float kRestEps = 1e-6f;

bool plan_rests(const arm::JointState& s) {
    for (int j = 0; j < 2; ++j)
        if (std::fabs(s.dtheta_rad_s[j]) > kRestEps || std::fabs(s.ddtheta_rad_s2[j]) > kRestEps)
            return false;
    return true;
}

float clamp_offset(float v) {
    if (v > StandingOffset::kMaxRad) return StandingOffset::kMaxRad;
    if (v < -StandingOffset::kMaxRad) return -StandingOffset::kMaxRad;
    return v;
}

}  // namespace

void StandingOffset::reset() {
    raw_rad_[0] = raw_rad_[1] = 0.0f;
    started_ = false;
}

void StandingOffset::update(const arm::JointState& plan, const float angle_rad[2],
                            uint64_t t_us) {
    if (!plan_rests(plan)) {
        last_t_us_ = t_us;  // hold; the time spent moving is not smoothing time
        return;
    }
    float gain = 1.0f;
    if (started_ && t_us > last_t_us_) {
        const float dt_s = static_cast<float>(t_us - last_t_us_) * 1e-6f;
        gain = dt_s < kTauS ? dt_s / kTauS : 1.0f;
    } else if (started_) {
        gain = 0.0f;  // the same or an older sample
    }
    for (int j = 0; j < 2; ++j) {
        const float d = angle_rad[j] - plan.theta_rad[j];
        if (!(d == d)) continue;  // NaN: nothing learnt
        raw_rad_[j] += gain * (clamp_offset(d) - raw_rad_[j]);
    }
    started_ = true;
    last_t_us_ = t_us;
}

float StandingOffset::offset_rad(int joint) const {
    const float v = raw_rad_[joint == 0 ? 0 : 1];
    return std::fabs(v) < kDeadbandRad ? 0.0f : v;
}

}  // namespace uavarm::app
