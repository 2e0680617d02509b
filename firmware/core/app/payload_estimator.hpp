// Online payload estimate from the joint-2 servo's holding torque.
//
// At rest joint 1 (vertical axis) holds no weight, and joint 2 holds the gravity torque of
// the link and the payload about its axis k2: with the link direction u = (c1 s2, s1 s2, c2),
// the moment of m g at c u about k2 is g c sin(theta2), so the servo applies
//     tau2 = -g sin(theta2) (m2 l2 / 2 + m3 r3)
// (theta2-positive, through the 8/3 stage: the Present Load fraction x 0.39 N m x 8/3). The
// unknown is the payload's first moment m3 r3; with the payload at the end-effector (r3 = l2)
//     y = -tau2 - g sin(theta2) m2 l2 / 2 = phi m3,   phi = g l2 sin(theta2).
// The mass and its radial offset are not separable from this: every static term scales with
// sin(theta2), so only the product m3 r3 is observed (the estimate is that moment / l2). The
// payload's own radius (a sphere's inertia) does not show at rest at all.
//
// A scalar Kalman filter on m3 (a random walk): the configured payload is the prior; each
// update is one still window's mean angle and holding torque. Its variance gives the
// confidence; the measurement noise is learnt from the innovations (with a floor), so a UAV
// that tilts and shakes the arm widens the estimate's sigma instead of fooling it. A jump of
// the holding torque (several innovations in a row beyond kJumpSigmas) is a payload that
// changed without notice: the filter restarts from the new windows.
//
// Observability: phi vanishes as the link hangs straight down (theta2 = pi); below kMinSin
// (10 degrees off the vertical) an update is refused and the estimate is held. Float math,
// ~1.5k instructions an update on the M3 (one sin, one division, one square root).
#pragma once

#include <cstdint>

namespace uavarm::app {

class PayloadEstimator {
public:
    static constexpr float kMinSin = 0.17f;           // |sin theta2| below: not observable
    static constexpr float kPriorSigmaKg = 0.3f;      // of the configured payload
    static constexpr float kWalkKgPerSqrtS = 0.01f;   // how fast the payload may drift
    static constexpr float kTorqueSigmaNm = 0.01f;    // first guess of a window's noise, joint side
    static constexpr float kTorqueFloorNm = 0.002f;   // the least (2 Present Load units at joint 2)
    static constexpr float kConfidentSigmaKg = 0.02f;
    static constexpr uint16_t kConfidentSamples = 5;
    static constexpr float kJumpSigmas = 4.0f;
    static constexpr int kJumpUpdates = 3;  // consecutive innovations beyond kJumpSigmas

    // Starts over at a prior (boot, m3_kg set, a PAYLOAD_EVENT taking effect).
    void reset(float prior_kg, uint64_t t_us);
    // One still window: mean theta2 and the mean torque joint 2's servo applies (theta2
    // positive, N m), with the link's first moment m2 l2 / 2 (kg m) and l2 (m). Returns false
    // (nothing learnt) when the window is not observable (|sin theta2| < kMinSin).
    bool update(float theta2_rad, float joint2_torque_nm, float link_moment_kgm, float l2_m,
                uint64_t t_us);

    float mass_kg() const { return mass_kg_; }
    float sigma_kg() const;
    bool confident() const {
        return samples_ >= kConfidentSamples && var_kg2_ <= kConfidentSigmaKg * kConfidentSigmaKg;
    }
    // Updates since the last (re)start, saturating; restarts on a jump since boot.
    uint16_t samples() const { return samples_; }
    uint16_t restarts() const { return restarts_; }
    float last_abs_sin() const { return last_abs_sin_; }

private:
    float mass_kg_ = 0.0f;
    float var_kg2_ = kPriorSigmaKg * kPriorSigmaKg;
    float noise_nm2_ = kTorqueSigmaNm * kTorqueSigmaNm;  // innovation power, learnt
    float last_abs_sin_ = 0.0f;
    uint64_t last_t_us_ = 0;
    int jumps_ = 0;
    uint16_t samples_ = 0;
    uint16_t restarts_ = 0;
};

}  // namespace uavarm::app
