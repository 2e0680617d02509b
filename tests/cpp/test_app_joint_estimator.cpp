// The joint estimator (rate and acceleration from sampled angles) on irregular sample spacing:
// the servo reads come at 400 Hz nominally, but a per-servo read, a retried transaction or a
// late loop pass moves them, from a few microseconds apart to tens of milliseconds.
#include <cmath>
#include <cstdint>

#include "core/app/joint_estimator.hpp"
#include "testing.hpp"

using uavarm::app::JointEstimator;

namespace {

constexpr float kTickRad = 0.0051185f;  // one XL-320 tick (0.2933 deg) at joint 1
constexpr float kLimitMarginRad = 0.035f;  // what the app's limit check tolerates (2 deg)

// What the servo reports: the true angle rounded to whole ticks.
float quantised(float angle_rad) {
    return std::floor(angle_rad / kTickRad + 0.5f) * kTickRad;
}

// A small deterministic pseudo-random sequence (no libc rand on the M3 build).
struct Lcg {
    uint32_t s = 12345u;
    uint32_t next() {
        s = s * 1664525u + 1013904223u;
        return s >> 8;
    }
    // In [lo, hi).
    uint32_t between(uint32_t lo, uint32_t hi) { return lo + next() % (hi - lo); }
};

}  // namespace

TEST_CASE("joint estimator: a sample 0.02 ms after the last, then one 60 ms later, stays bounded") {
    // The review's case: a joint turning at 1 rad/s, read every 2.5 ms, then one read only
    // 20 us after the previous (a re-read) that is a tick off, then a gap of 60 ms.
    JointEstimator e;
    const float rate = 1.0f;
    uint64_t t = 1000000;
    for (int k = 0; k < 200; ++k, t += 2500)
        e.update(quantised(rate * static_cast<float>(t) * 1e-6f), t);
    t -= 2500;
    const float at_t = rate * static_cast<float>(t) * 1e-6f;
    e.update(quantised(at_t) + kTickRad, t + 20);  // 20 us later, one tick of noise
    CHECK(std::fabs(e.angle_rad() - at_t) < kLimitMarginRad);
    CHECK(std::fabs(e.rate_rad_s() - rate) < 0.5f);
    t += 20 + 60000;
    const float truth = rate * static_cast<float>(t) * 1e-6f;
    e.update(quantised(truth), t);
    // Fixed gains turned the 1-tick, 20 us step into ~16 rad/s and ~4e4 rad/s^2, and the
    // 60 ms prediction ran ~10 rad away: a false limit fault.
    CHECK(std::fabs(e.angle_rad() - truth) < kLimitMarginRad);
    CHECK(std::fabs(e.rate_rad_s() - rate) < 0.5f);
    CHECK(std::fabs(e.accel_rad_s2()) < 20.0f);
    // Back to the normal spacing: it settles on the rate again.
    for (int k = 0; k < 100; ++k) {
        t += 2500;
        e.update(quantised(rate * static_cast<float>(t) * 1e-6f), t);
    }
    CHECK_NEAR(e.rate_rad_s(), rate, 0.1f);
    CHECK_NEAR(e.angle_rad(), rate * static_cast<float>(t) * 1e-6f, 2.0f * kTickRad);
}

TEST_CASE("joint estimator: random spacing from 10 us to 60 ms tracks a swing within the margin") {
    JointEstimator e;
    Lcg rng;
    uint64_t t = 0;
    float worst_angle = 0.0f;
    float worst_rate = 0.0f;
    for (int k = 0; k < 3000; ++k) {
        // Mostly the 2.5 ms cycle, sometimes a near-duplicate, sometimes a long gap.
        const uint32_t kind = rng.between(0, 10);
        const uint32_t dt = kind == 0 ? rng.between(10, 200)
                                      : kind == 1 ? rng.between(20000, 60000)
                                                  : rng.between(2000, 3000);
        t += dt;
        const float s = static_cast<float>(t) * 1e-6f;
        const float angle = 0.8f * std::sin(1.5f * s);  // 1.2 rad/s peak
        const float rate = 1.2f * std::cos(1.5f * s);
        e.update(quantised(angle), t);
        if (k < 100) continue;  // settling
        const float ea = std::fabs(e.angle_rad() - angle);
        const float er = std::fabs(e.rate_rad_s() - rate);
        if (ea > worst_angle) worst_angle = ea;
        if (er > worst_rate) worst_rate = er;
    }
    CHECK(worst_angle < kLimitMarginRad);
    CHECK(worst_rate < 1.0f);
}

TEST_CASE("joint estimator: at the nominal 2.5 ms spacing it is the theta 0.85 filter") {
    // Gains from a time constant reproduce the fixed-gain filter the firmware was tuned with
    // at its 400 Hz bus cycle: the same response to a step.
    JointEstimator e;
    e.update(0.0f, 1000);
    e.update(0.1f, 3500);
    // theta = 0.85: alpha = 1 - theta^3 = 0.385875, beta = 1.5 (1 - theta^2)(1 - theta)
    // = 0.0624375, so x = 0.0385875 and v = 0.0624375 * 0.1 / 0.0025 = 2.4975 rad/s.
    CHECK_NEAR(e.angle_rad(), 0.0385875f, 2e-4f);
    CHECK_NEAR(e.rate_rad_s(), 2.4975f, 0.02f);
}

TEST_CASE("joint estimator: samples microseconds apart carry little rate information") {
    JointEstimator e;
    uint64_t t = 1000;
    for (int k = 0; k < 100; ++k, t += 2500) e.update(0.0f, t);
    // A burst of re-reads, 5 us apart, alternating one tick: no spurious rate.
    for (int k = 0; k < 50; ++k, t += 5) e.update((k & 1) ? kTickRad : 0.0f, t);
    CHECK(std::fabs(e.rate_rad_s()) < 0.3f);
    CHECK(std::fabs(e.angle_rad()) < kTickRad);
    // Same time twice: ignored.
    const float before = e.angle_rad();
    e.update(1.0f, t - 5);
    CHECK_EQ(e.angle_rad(), before);
}
