// WRENCH_PREVIEW source: the exact wrench of the planned trajectory on a fixed time grid
// (t = k * step, k integer), from the first grid point at or after `now` for n samples.
//
// Why a cache: successive previews overlap almost entirely (at 50 Hz with 10 ms steps only two
// of 31 samples are new), and a sample costs about 8k instructions in soft float. While the
// trajectory's revision is unchanged, update() computes only the samples that entered the
// window. After a replan the whole window is new (~250k instructions, 5 ms at 72 MHz): update()
// takes at most max_new wrenches per call, so the caller spreads that over several ticks and
// sends the preview once complete() says every sample belongs to the current plan.
//
// The samples are the wrench of the arm as it will hang: the plan plus the servos' standing
// offsets (set_joint_offset; see app/standing_offset.hpp): joint 1 a constant, joint 2 a sag
// times sin(theta2). A change of either by more than kOffsetStepRad starts the window over, as
// a replan does.
//
// With a PayloadSchedule (payload.hpp) every sample is the wrench with the payload in force at
// its time, so a pick-up or release scheduled ahead is in the window before it happens; a new
// revision of the schedule starts the window over, as a replan does. Without one, the
// trajectory's own model (its parameters' payload) is used.
#pragma once

#include <cstdint>

#include "core/arm/dynamics.hpp"
#include "core/arm/payload.hpp"
#include "core/arm/trajectory.hpp"

namespace uavarm::arm {

// Force and torque only (24 bytes a sample: the window lives in the M3's 20 KB of RAM).
struct WrenchSample {
    Vec3 force_b_n;
    Vec3 torque_b_nm;  // about B's origin
};

class WrenchPreview {
public:
    static constexpr int kMaxSamples = 48;  // 480 ms at 10 ms steps

    // Grid step and window length (1..kMaxSamples); false (nothing changed) when invalid.
    // Default: 31 samples at 10 ms = 300 ms ahead.
    bool configure(uint32_t step_us, int samples);

    static constexpr float kOffsetStepRad = 0.002f;  // below: the samples are kept
    // Standing offsets added to the planned angles of every sample: theta1 + theta1_rad,
    // theta2 + theta2_sag_rad * sin(theta2).
    void set_joint_offset(float theta1_rad, float theta2_sag_rad);
    float joint1_offset_rad() const { return offset_rad_[0]; }
    float joint2_sag_rad() const { return offset_rad_[1]; }

    // Slides the window to now_us and computes up to max_new of its missing samples, earliest
    // first (samples at rest past the plan's end are copies and do not count, unless the
    // payload changes between them). Returns how many wrenches it computed (0 when nothing
    // was missing). payload: the schedule the samples take their payload from (nullptr: the
    // trajectory's model).
    int update(const Trajectory& trajectory, uint64_t now_us, int max_new = kMaxSamples,
               const PayloadSchedule* payload = nullptr);
    // The payload schedule revision the window is computed for (0 without a schedule).
    uint32_t payload_revision() const { return payload_revision_; }

    // Every sample of the window is computed for the plan seen by the last update().
    bool complete() const { return valid_ && filled_ == n_; }
    int missing() const { return valid_ ? n_ - filled_ : n_; }
    uint64_t t0_us() const { return t0_us_; }   // time of sample 0
    uint32_t step_us() const { return step_us_; }
    // Window length when complete(), else 0.
    int size() const { return complete() ? n_ : 0; }
    // Sample k of the window (0 <= k < size()), at t0_us() + k * step_us().
    const WrenchSample& at(int k) const { return buf_[(head_ + k) % kMaxSamples]; }

private:
    WrenchSample buf_[kMaxSamples];
    uint32_t step_us_ = 10000;
    int n_ = 31;
    int head_ = 0;    // slot of sample 0
    int filled_ = 0;  // samples 0..filled_-1 are computed
    uint64_t t0_us_ = 0;
    uint32_t revision_ = 0;
    uint32_t payload_revision_ = 0;
    const PayloadSchedule* payload_ = nullptr;
    float offset_rad_[2] = {0.0f, 0.0f};
    bool valid_ = false;
};

}  // namespace uavarm::arm
