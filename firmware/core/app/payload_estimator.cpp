#include "core/app/payload_estimator.hpp"

#include <cmath>

#include "core/arm/fastmath.hpp"
#include "core/arm/params.hpp"

namespace uavarm::app {

namespace {

constexpr float kPriorVarKg2 = PayloadEstimator::kPriorSigmaKg * PayloadEstimator::kPriorSigmaKg;
constexpr float kWalkKg2PerS = PayloadEstimator::kWalkKgPerSqrtS * PayloadEstimator::kWalkKgPerSqrtS;
constexpr float kFloorNm2 = PayloadEstimator::kTorqueFloorNm * PayloadEstimator::kTorqueFloorNm;
constexpr float kJump2 = PayloadEstimator::kJumpSigmas * PayloadEstimator::kJumpSigmas;
constexpr float kNoiseGain = 0.05f;  // EWMA of the innovation x residual: ~20 updates (1 s)

}  // namespace

void PayloadEstimator::reset(float prior_kg, uint64_t t_us) {
    mass_kg_ = prior_kg;
    var_kg2_ = kPriorVarKg2;
    last_t_us_ = t_us;
    jumps_ = 0;
    samples_ = 0;
}

float PayloadEstimator::sigma_kg() const { return std::sqrt(var_kg2_); }

bool PayloadEstimator::update(float theta2_rad, float joint2_torque_nm, float link_moment_kgm,
                              float l2_m, uint64_t t_us) {
    const float s = arm::sincos_f(theta2_rad).s;
    last_abs_sin_ = std::fabs(s);
    if (!(last_abs_sin_ >= kMinSin) || !(joint2_torque_nm == joint2_torque_nm)) return false;
    const float phi = arm::kGravity * l2_m * s;
    const float y = -joint2_torque_nm - arm::kGravity * s * link_moment_kgm;
    // The payload may have drifted since the last update (never beyond the prior's spread).
    const float dt_s = t_us > last_t_us_ ? static_cast<float>(t_us - last_t_us_) * 1e-6f : 0.0f;
    last_t_us_ = t_us;
    var_kg2_ += kWalkKg2PerS * dt_s;
    if (var_kg2_ > kPriorVarKg2) var_kg2_ = kPriorVarKg2;
    const float noise = noise_nm2_ > kFloorNm2 ? noise_nm2_ : kFloorNm2;
    const float innovation = y - phi * mass_kg_;
    const float spread = phi * phi * var_kg2_ + noise;  // the innovation's expected power
    if (innovation * innovation > kJump2 * spread) {
        // Not what this payload holds: an outlier, or (several in a row) another payload.
        if (++jumps_ < kJumpUpdates) return true;
        jumps_ = 0;
        mass_kg_ = y / phi;
        var_kg2_ = noise / (phi * phi);
        samples_ = 1;
        if (restarts_ < 0xFFFF) restarts_++;
        return true;
    }
    jumps_ = 0;
    const float gain = var_kg2_ * phi / spread;
    mass_kg_ += gain * innovation;
    var_kg2_ *= 1.0f - gain * phi;
    // The measurement noise: E[innovation x residual] is its power (the residual is the
    // innovation times noise / spread), which a wrong prior does not inflate.
    const float residual = y - phi * mass_kg_;
    noise_nm2_ += kNoiseGain * (innovation * residual - noise_nm2_);
    if (samples_ < 0xFFFF) samples_++;
    return true;
}

}  // namespace uavarm::app
