// The online payload estimator (app/payload_estimator.hpp): one still window of joint 2's
// holding torque per update, a scalar Kalman filter on the payload mass.
#include <cmath>

#include "core/app/payload_estimator.hpp"
#include "core/arm/params.hpp"
#include "testing.hpp"

namespace app = uavarm::app;
namespace arm = uavarm::arm;

namespace {

constexpr float kL2 = 0.25f;
constexpr float kLinkMoment = 0.5f * 0.06f * kL2;  // m2 l2 / 2
constexpr uint64_t kWindowUs = 50000;              // the estimator's 20 Hz

// The torque the joint-2 servo applies to hold the link and a payload of m3 at theta2.
float holding_torque_nm(float theta2_rad, float m3_kg) {
    return -arm::kGravity * std::sin(theta2_rad) * (kLinkMoment + m3_kg * kL2);
}

// A deterministic +-amplitude disturbance (a shaking UAV, the load register's steps).
float wobble(int k, float amplitude) {
    return amplitude * std::sin(1.7f * static_cast<float>(k) + 0.3f);
}

}  // namespace

TEST_CASE("payload estimator: from a prior 0.15 kg off to the true payload in one window") {
    app::PayloadEstimator e;
    const float theta2 = arm::kPi - 0.61f;  // 35 deg off the vertical
    e.reset(0.2f, 0);
    CHECK_EQ(e.mass_kg(), 0.2f);
    CHECK_NEAR(e.sigma_kg(), app::PayloadEstimator::kPriorSigmaKg, 1e-6f);
    CHECK(!e.confident());
    uint64_t t = 0;
    int first_within_10g = -1;
    int first_confident = -1;
    for (int k = 0; k < 20; ++k) {
        t += kWindowUs;
        CHECK(e.update(theta2, holding_torque_nm(theta2, 0.35f) + wobble(k, 0.002f), kLinkMoment,
                       kL2, t));
        if (first_within_10g < 0 && std::fabs(e.mass_kg() - 0.35f) < 0.01f) first_within_10g = k;
        if (first_confident < 0 && e.confident()) first_confident = k;
    }
    // The convergence time the documentation states: the first window after the still arm
    // has settled (0.3 s) is within 10 g; confident after kConfidentSamples windows (0.25 s).
    CHECK_EQ(first_within_10g, 0);
    CHECK_EQ(first_confident, app::PayloadEstimator::kConfidentSamples - 1);
    CHECK_NEAR(e.mass_kg(), 0.35f, 0.003f);
    CHECK(e.sigma_kg() < 0.01f);
    CHECK_EQ(e.samples(), 20);
    CHECK_EQ(e.restarts(), 0);
    CHECK_NEAR(e.last_abs_sin(), std::sin(0.61f), 1e-4f);
}

TEST_CASE("payload estimator: hanging straight down is not observable; the estimate is held") {
    app::PayloadEstimator e;
    e.reset(0.3f, 0);
    const float near_vertical = arm::kPi - 0.1f;  // sin 0.0998 < kMinSin
    CHECK(!e.update(near_vertical, holding_torque_nm(near_vertical, 0.0f), kLinkMoment, kL2,
                    kWindowUs));
    CHECK_EQ(e.mass_kg(), 0.3f);
    CHECK_EQ(e.samples(), 0);
    CHECK(!e.update(arm::kPi, 0.0f, kLinkMoment, kL2, 2 * kWindowUs));
    CHECK(!e.update(arm::kPi - 0.6f, NAN, kLinkMoment, kL2, 3 * kWindowUs));
    CHECK_EQ(e.mass_kg(), 0.3f);
    // Swinging to the other side (theta2 > pi) is observable as well: the sign follows sin.
    const float other_side = arm::kPi + 0.7f;
    CHECK(e.update(other_side, holding_torque_nm(other_side, 0.1f), kLinkMoment, kL2,
                   4 * kWindowUs));
    CHECK_NEAR(e.mass_kg(), 0.1f, 0.002f);
}

TEST_CASE("payload estimator: an unannounced change restarts it after three windows") {
    app::PayloadEstimator e;
    const float theta2 = arm::kPi - 0.7f;
    e.reset(0.2f, 0);
    uint64_t t = 0;
    for (int k = 0; k < 10; ++k) {
        t += kWindowUs;
        e.update(theta2, holding_torque_nm(theta2, 0.2f) + wobble(k, 0.001f), kLinkMoment, kL2, t);
    }
    REQUIRE(e.confident());
    // The gripper took 0.25 kg more without a PAYLOAD_EVENT: two windows are outliers ...
    for (int k = 0; k < 2; ++k) {
        t += kWindowUs;
        e.update(theta2, holding_torque_nm(theta2, 0.45f), kLinkMoment, kL2, t);
        CHECK_NEAR(e.mass_kg(), 0.2f, 0.003f);
    }
    // ... the third starts over from the new windows.
    t += kWindowUs;
    e.update(theta2, holding_torque_nm(theta2, 0.45f), kLinkMoment, kL2, t);
    CHECK_EQ(e.restarts(), 1);
    CHECK_NEAR(e.mass_kg(), 0.45f, 0.002f);
    CHECK_EQ(e.samples(), 1);
    // A single outlier (a bump) is ignored and does not restart it.
    for (int k = 0; k < 8; ++k) {
        t += kWindowUs;
        e.update(theta2, holding_torque_nm(theta2, 0.45f), kLinkMoment, kL2, t);
    }
    t += kWindowUs;
    e.update(theta2, holding_torque_nm(theta2, 0.9f), kLinkMoment, kL2, t);
    CHECK_NEAR(e.mass_kg(), 0.45f, 0.002f);
    CHECK_EQ(e.restarts(), 1);
}

TEST_CASE("payload estimator: a shaken arm widens the estimate's sigma instead of fooling it") {
    const float theta2 = arm::kPi - 0.6f;
    app::PayloadEstimator calm;
    app::PayloadEstimator shaken;
    calm.reset(0.3f, 0);
    shaken.reset(0.3f, 0);
    uint64_t t = 0;
    for (int k = 0; k < 60; ++k) {
        t += kWindowUs;
        const float torque = holding_torque_nm(theta2, 0.3f);
        calm.update(theta2, torque + wobble(k, 0.001f), kLinkMoment, kL2, t);
        shaken.update(theta2, torque + wobble(k, 0.03f), kLinkMoment, kL2, t);
    }
    CHECK(shaken.sigma_kg() > 2.0f * calm.sigma_kg());
    CHECK_NEAR(shaken.mass_kg(), 0.3f, 0.02f);
    CHECK_EQ(shaken.restarts(), 0);
    // Reset (a PAYLOAD_EVENT took effect): the new prior, the prior's sigma, no samples.
    shaken.reset(0.5f, t);
    CHECK_EQ(shaken.mass_kg(), 0.5f);
    CHECK_EQ(shaken.samples(), 0);
    CHECK(!shaken.confident());
}
