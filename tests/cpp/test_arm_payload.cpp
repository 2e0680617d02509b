// The payload schedule (arm/payload.hpp) and the wrench preview across a scheduled change:
// every sample, and the wrench at any time, uses the payload in force then.
#include <cmath>

#include "core/arm/dynamics.hpp"
#include "core/arm/payload.hpp"
#include "core/arm/preview.hpp"
#include "core/arm/trajectory.hpp"
#include "testing.hpp"

namespace arm = uavarm::arm;

namespace {

constexpr uint64_t kT0 = 1000000;

arm::ArmParams empty_arm() {
    arm::ArmParams p;
    p.m3_kg = 0.0f;
    p.payload_radius_m = 0.0f;
    return p;
}

arm::ArmParams with_payload(float kg, float radius_m) {
    arm::ArmParams p = empty_arm();
    p.m3_kg = kg;
    p.payload_radius_m = radius_m;
    return p;
}

bool same_wrench(const arm::WrenchSample& a, const arm::ArmWrench& b) {
    return a.force_b_n.x == b.force_b_n.x && a.force_b_n.y == b.force_b_n.y &&
           a.force_b_n.z == b.force_b_n.z && a.torque_b_nm.x == b.torque_b_nm.x &&
           a.torque_b_nm.y == b.torque_b_nm.y && a.torque_b_nm.z == b.torque_b_nm.z;
}

}  // namespace

TEST_CASE("payload schedule: a change at its time, the one before still found behind it") {
    arm::PayloadSchedule s;
    s.configure(empty_arm());
    s.reset(0.0f, 0.0f);
    const uint32_t rev0 = s.revision();
    CHECK(s.schedule(kT0 + 500000, 0.4f, 0.03f, 1));
    CHECK(s.revision() != rev0);
    const uint32_t rev1 = s.revision();
    CHECK_EQ(s.pending(), 1);
    // Ahead of time: every lookup before the change is the empty arm, from it on the payload.
    CHECK_EQ(s.at(kT0 + 499999).mass_kg, 0.0f);
    CHECK_EQ(s.at(kT0 + 500000).mass_kg, 0.4f);
    CHECK_EQ(s.at(kT0 + 500000).radius_m, 0.03f);
    CHECK_EQ(s.model_at(kT0 + 600000).mass_kg, arm::arm_model(with_payload(0.4f, 0.03f)).mass_kg);
    CHECK_EQ(s.params_at(kT0 + 600000).m3_kg, 0.4f);
    CHECK_EQ(s.params_at(kT0).m3_kg, 0.0f);
    // Not due yet; then due: it takes effect, the revision stays (the future did not change).
    CHECK_EQ(s.advance(kT0 + 499999), 0);
    CHECK_EQ(s.advance(kT0 + 500010), 1);
    CHECK_EQ(s.pending(), 0);
    CHECK_EQ(s.revision(), rev1);
    CHECK_EQ(s.in_use().mass_kg, 0.4f);
    CHECK_EQ(s.in_use().t_us, kT0 + 500000);
    CHECK_EQ(s.in_use().tag, 1);
    // A servo read a little older than the change still finds the empty arm.
    CHECK_EQ(s.at(kT0 + 499000).mass_kg, 0.0f);
    // A change now (a parameter set, an estimate): from now on, and a new revision.
    s.set_now(0.25f, 0.0f, kT0 + 800000);
    CHECK(s.revision() != rev1);
    CHECK_EQ(s.at(kT0 + 799999).mass_kg, 0.4f);
    CHECK_EQ(s.at(kT0 + 800000).mass_kg, 0.25f);
}

TEST_CASE("payload schedule: changes kept in time order, at most kMaxPending, cancel drops them") {
    arm::PayloadSchedule s;
    s.configure(empty_arm());
    s.reset(0.1f, 0.0f);
    CHECK(s.schedule(kT0 + 3000, 0.3f, 0.0f, 3));
    CHECK(s.schedule(kT0 + 1000, 0.2f, 0.0f, 1));
    CHECK(s.schedule(kT0 + 4000, 0.0f, 0.0f, 2));
    CHECK(s.schedule(kT0 + 2000, 0.5f, 0.0f, 3));
    CHECK(!s.schedule(kT0 + 5000, 0.4f, 0.0f, 3));  // full: refused, nothing changed
    CHECK_EQ(s.pending(), arm::PayloadSchedule::kMaxPending);
    for (int i = 1; i < s.pending(); ++i) CHECK(s.pending_at(i - 1).t_us < s.pending_at(i).t_us);
    CHECK_EQ(s.at(kT0 + 1500).mass_kg, 0.2f);
    CHECK_EQ(s.at(kT0 + 2500).mass_kg, 0.5f);
    CHECK_EQ(s.at(kT0 + 3500).mass_kg, 0.3f);
    CHECK_EQ(s.at(kT0 + 9000).mass_kg, 0.0f);
    // Two due at once: each took effect at its own time; the one before the latest is behind.
    CHECK_EQ(s.advance(kT0 + 2500), 2);
    CHECK_EQ(s.in_use().mass_kg, 0.5f);
    CHECK_EQ(s.at(kT0 + 1999).mass_kg, 0.2f);
    const uint32_t rev = s.revision();
    CHECK_EQ(s.cancel_pending(), 2);
    CHECK(s.revision() != rev);
    CHECK_EQ(s.at(kT0 + 9000).mass_kg, 0.5f);
    CHECK_EQ(s.cancel_pending(), 0);
}

TEST_CASE("payload schedule: reconfiguring the arm keeps each slot's payload") {
    arm::PayloadSchedule s;
    s.configure(empty_arm());
    s.reset(0.2f, 0.0f);
    CHECK(s.schedule(kT0, 0.45f, 0.0f, 1));
    arm::ArmParams longer = empty_arm();
    longer.l2_m = 0.3f;
    longer.m3_kg = 0.9f;  // ignored: the slots keep theirs
    s.configure(longer);
    const arm::ArmModel expect = arm::arm_model([&] {
        arm::ArmParams p = longer;
        p.m3_kg = 0.45f;
        return p;
    }());
    CHECK_EQ(s.model_at(kT0).k_kgm, expect.k_kgm);
    CHECK_EQ(s.params_at(kT0 - 1).m3_kg, 0.2f);
    CHECK_EQ(s.params_at(kT0 - 1).l2_m, 0.3f);
}

TEST_CASE("preview across a pick-up: the samples switch at its time, exactly the wrench then") {
    // The arm reached out and resting; a 0.4 kg pick-up 105 ms into the window.
    arm::Trajectory tr;
    REQUIRE(tr.configure(empty_arm(), arm::MotionLimits{}));
    tr.reset(arm::JointAngles{0.785f, arm::kPi - 0.61f}, kT0);
    arm::PayloadSchedule s;
    s.configure(empty_arm());
    s.reset(0.0f, 0.0f);
    arm::WrenchPreview pv;
    REQUIRE(pv.configure(10000, 32));
    const uint64_t now = kT0 + 200000;
    CHECK_EQ(pv.update(tr, now, arm::WrenchPreview::kMaxSamples, &s), 1);  // at rest: one computed
    REQUIRE(pv.complete());
    CHECK_EQ(pv.payload_revision(), s.revision());
    const uint64_t pick_us = pv.t0_us() + 105000;
    REQUIRE(s.schedule(pick_us, 0.4f, 0.0f, 1));
    // The new revision starts the window over; at rest only the samples on either side of the
    // change are computed.
    CHECK_EQ(pv.update(tr, now, arm::WrenchPreview::kMaxSamples, &s), 2);
    REQUIRE(pv.complete());
    CHECK_EQ(pv.payload_revision(), s.revision());
    const arm::ArmModel empty = arm::arm_model(empty_arm());
    const arm::ArmModel loaded = arm::arm_model(with_payload(0.4f, 0.0f));
    int before = 0;
    int after = 0;
    for (int k = 0; k < pv.size(); ++k) {
        const uint64_t t = pv.t0_us() + 10000u * static_cast<uint64_t>(k);
        const arm::ArmWrench w = arm::arm_wrench(t < pick_us ? empty : loaded, tr.sample(t));
        CHECK(same_wrench(pv.at(k), w));
        // The sample equals what the wrench at that time is computed with (fill_wrench's model).
        CHECK(same_wrench(pv.at(k), arm::arm_wrench(s.model_at(t), tr.sample(t))));
        (t < pick_us ? before : after)++;
    }
    CHECK_EQ(before, 11);
    CHECK_EQ(after, 21);
    // The step is the payload's weight and its moment: 0.4 kg g down, about x and y.
    const float dfz = pv.at(20).force_b_n.z - pv.at(0).force_b_n.z;
    CHECK_NEAR(dfz, -0.4f * arm::kGravity, 1e-4f);
    CHECK(std::fabs(pv.at(20).torque_b_nm.x - pv.at(0).torque_b_nm.x) > 0.3f);
    CHECK(std::fabs(pv.at(20).torque_b_nm.y - pv.at(0).torque_b_nm.y) > 0.3f);
    // The change takes effect: the window is kept (the future it was computed for happened).
    const uint64_t later = pick_us + 5000;
    CHECK_EQ(s.advance(later), 1);
    CHECK_EQ(pv.update(tr, later, arm::WrenchPreview::kMaxSamples, &s), 0);  // slid: copies
    CHECK_EQ(pv.payload_revision(), s.revision());
    for (int k = 0; k < pv.size(); ++k) {
        const uint64_t t = pv.t0_us() + 10000u * static_cast<uint64_t>(k);
        CHECK(same_wrench(pv.at(k), arm::arm_wrench(loaded, tr.sample(t))));
    }
}

TEST_CASE("preview without a schedule: the trajectory's own payload, as before") {
    arm::Trajectory tr;
    REQUIRE(tr.configure(with_payload(0.3f, 0.0f), arm::MotionLimits{}));
    tr.reset(arm::JointAngles{0.0f, arm::kPi - 0.5f}, kT0);
    arm::WrenchPreview pv;
    REQUIRE(pv.configure(10000, 8));
    pv.update(tr, kT0 + 50000);
    REQUIRE(pv.complete());
    CHECK_EQ(pv.payload_revision(), 0u);
    CHECK(same_wrench(pv.at(3), arm::arm_wrench(tr.model(), tr.sample(pv.t0_us() + 30000))));
}
