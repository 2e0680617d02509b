#include "core/app/joint_estimator.hpp"

namespace uavarm::app {

JointEstimator::JointEstimator(float time_constant_s) : inv_tau_(1.0f / time_constant_s) {}

void JointEstimator::reset(float angle_rad, uint64_t t_us) {
    x_ = angle_rad;
    v_ = 0.0f;
    a_ = 0.0f;
    t_us_ = t_us;
    valid_ = true;
}

void JointEstimator::update(float angle_rad, uint64_t t_us) {
    if (!valid_) {
        reset(angle_rad, t_us);
        return;
    }
    if (t_us <= t_us_) return;
    if (t_us - t_us_ > kMaxGapUs) {  // a long gap: restart rather than extrapolate
        reset(angle_rad, t_us);
        return;
    }
    const float dt = static_cast<float>(t_us - t_us_) * 1e-6f;
    t_us_ = t_us;
    // theta = exp(-x) with x = dt / tau, as 1 / (1 + d) with d the cubic Taylor sum of
    // e^x - 1: within 1e-4 of exp(-x) where it matters (x < 0.5), positive and falling to 0
    // for long gaps, and no soft-float exp per sample. q = 1 - theta = d / (1 + d) exactly,
    // so nothing cancels when theta is close to 1 (dt of a few microseconds).
    const float x = dt * inv_tau_;
    const float d_over_x = 1.0f + x * (0.5f + x * (1.0f / 6.0f));
    const float d = x * d_over_x;
    const float inv_1pd = 1.0f / (1.0f + d);
    const float theta = inv_1pd;
    const float q = d * inv_1pd;
    // q / dt without dividing by dt: (d / x) / (tau (1 + d)).
    const float q_per_s = d_over_x * inv_tau_ * inv_1pd;
    const float alpha = q * (1.0f + theta + theta * theta);  // 1 - theta^3
    const float beta_per_s = 1.5f * q * (1.0f + theta) * q_per_s;  // beta / dt
    const float gamma2_per_s2 = q * q_per_s * q_per_s;             // 2 gamma / dt^2
    const float xp = x_ + v_ * dt + 0.5f * a_ * dt * dt;
    const float vp = v_ + a_ * dt;
    const float r = angle_rad - xp;
    x_ = xp + alpha * r;
    v_ = vp + beta_per_s * r;
    a_ = a_ + gamma2_per_s2 * r;
}

}  // namespace uavarm::app
