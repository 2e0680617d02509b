#include "core/arm/preview.hpp"

#include <cmath>

#include "core/arm/fastmath.hpp"

namespace uavarm::arm {

void WrenchPreview::set_joint_offset(float theta1_rad, float theta2_sag_rad) {
    if (!(theta1_rad == theta1_rad) || !(theta2_sag_rad == theta2_sag_rad)) return;  // NaN: keep
    if (std::fabs(theta1_rad - offset_rad_[0]) <= kOffsetStepRad &&
        std::fabs(theta2_sag_rad - offset_rad_[1]) <= kOffsetStepRad)
        return;
    offset_rad_[0] = theta1_rad;
    offset_rad_[1] = theta2_sag_rad;
    valid_ = false;  // every sample is for other angles now
}

bool WrenchPreview::configure(uint32_t step_us, int samples) {
    if (step_us == 0 || samples < 1 || samples > kMaxSamples) return false;
    step_us_ = step_us;
    n_ = samples;
    valid_ = false;
    return true;
}

int WrenchPreview::update(const Trajectory& trajectory, uint64_t now_us, int max_new,
                          const PayloadSchedule* payload) {
    const uint64_t step = step_us_;
    const uint32_t payload_revision = payload != nullptr ? payload->revision() : 0u;
    // Keep the window while the plan and the payload schedule are the same and now is in
    // (t0 - step, t0 + n step]: slide it by whole steps (a few additions, not a 64-bit
    // division every tick).
    bool restart = !valid_ || revision_ != trajectory.revision() || payload != payload_ ||
                   payload_revision != payload_revision_ || now_us + step <= t0_us_;
    if (!restart && now_us > t0_us_) {
        int shift = 0;
        uint64_t t0 = t0_us_;
        while (t0 < now_us && shift < n_) {
            t0 += step;
            ++shift;
        }
        if (t0 < now_us) {
            restart = true;  // moved past the whole window
        } else {
            t0_us_ = t0;
            head_ = (head_ + shift) % kMaxSamples;
            filled_ = filled_ > shift ? filled_ - shift : 0;
        }
    }
    if (restart) {
        t0_us_ = (now_us + step - 1) / step * step;  // first grid point >= now
        head_ = 0;
        filled_ = 0;
        revision_ = trajectory.revision();
        payload_ = payload;
        payload_revision_ = payload_revision;
        valid_ = true;
    }
    const uint64_t end = trajectory.end_time_us();
    int computed = 0;
    while (filled_ < n_) {  // at most n_ passes
        const int k = filled_;
        WrenchSample& slot = buf_[(head_ + k) % kMaxSamples];
        const uint64_t t = t0_us_ + step * static_cast<uint64_t>(k);
        const ArmModel& model = payload != nullptr ? payload->model_at(t) : trajectory.model();
        if (k > 0 && t - step >= end && (payload == nullptr || &payload->model_at(t - step) == &model)) {
            // Past the plan's end the arm rests: the previous sample is the same static wrench
            // (unless the payload changed in between).
            slot = at(k - 1);
        } else {
            if (computed >= max_new) break;
            JointState s = trajectory.sample(t);
            s.theta_rad[0] += offset_rad_[0];
            s.theta_rad[1] += offset_rad_[1] * sincos_f(s.theta_rad[1]).s;
            const ArmWrench w = arm_wrench(model, s);
            slot.force_b_n = w.force_b_n;
            slot.torque_b_nm = w.torque_b_nm;
            ++computed;
        }
        ++filled_;
    }
    return computed;
}

}  // namespace uavarm::arm
