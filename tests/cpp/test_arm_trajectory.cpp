// Trajectory generator: quintic math, limits, synchronisation, replanning, stop, queue,
// Cartesian targets, preview.
#include <cmath>

#include "core/arm/fastmath.hpp"
#include "core/arm/preview.hpp"
#include "core/arm/trajectory.hpp"
#include "testing.hpp"

using namespace uavarm::arm;

namespace {

constexpr uint64_t kT0 = 5000000;  // 5 s after boot

// The limits these planner tests are written for (the firmware's come from the parameters).
MotionLimits planner_limits() {
    MotionLimits m;
    m.max_vel_rad_s[0] = 3.0f;
    m.max_vel_rad_s[1] = 1.5f;
    m.max_acc_rad_s2[0] = 6.0f;
    m.max_acc_rad_s2[1] = 4.0f;
    return m;
}

Trajectory make() {
    Trajectory tr;
    tr.configure(ArmParams{}, planner_limits());
    tr.reset({0.0f, kPi}, kT0);
    return tr;
}

// Samples every 1 ms over [from, to]: limits and continuity of position/velocity/acceleration.
struct Sweep {
    float max_vel_ratio = 0.0f;
    float max_acc_ratio = 0.0f;
    float max_step_pos = 0.0f;
    float max_step_vel = 0.0f;
    float max_step_acc = 0.0f;
};
Sweep sweep(const Trajectory& tr, uint64_t from, uint64_t to) {
    Sweep w;
    JointState prev = tr.sample(from);
    for (uint64_t t = from; t <= to; t += 1000) {
        const JointState s = tr.sample(t);
        for (int j = 0; j < 2; ++j) {
            const float rv = std::fabs(s.dtheta_rad_s[j]) / tr.limits().max_vel_rad_s[j];
            const float ra = std::fabs(s.ddtheta_rad_s2[j]) / tr.limits().max_acc_rad_s2[j];
            w.max_vel_ratio = rv > w.max_vel_ratio ? rv : w.max_vel_ratio;
            w.max_acc_ratio = ra > w.max_acc_ratio ? ra : w.max_acc_ratio;
            const float dp = std::fabs(s.theta_rad[j] - prev.theta_rad[j]);
            const float dv = std::fabs(s.dtheta_rad_s[j] - prev.dtheta_rad_s[j]);
            const float da = std::fabs(s.ddtheta_rad_s2[j] - prev.ddtheta_rad_s2[j]);
            w.max_step_pos = dp > w.max_step_pos ? dp : w.max_step_pos;
            w.max_step_vel = dv > w.max_step_vel ? dv : w.max_step_vel;
            w.max_step_acc = da > w.max_step_acc ? da : w.max_step_acc;
        }
        prev = s;
    }
    return w;
}

void check_smooth_and_limited(const Sweep& w) {
    CHECK(w.max_vel_ratio <= 1.001f);
    CHECK(w.max_acc_ratio <= 1.001f);
    // 1 ms steps: v_max 3 rad/s -> 3 mrad; accel change per ms bounded by the jerk.
    CHECK(w.max_step_pos <= 0.0031f);
    CHECK(w.max_step_vel <= 0.0061f);
    // (the jerk limit: 80 rad/s^3 on joint 1 -> 0.08 rad/s^2 per ms)
    CHECK(w.max_step_acc <= 0.0801f);
}

}  // namespace

TEST_CASE("arm trajectory: fast sincos matches the library") {
    float worst = 0.0f;
    for (int i = -20000; i <= 20000; ++i) {
        const float a = 0.05f * static_cast<float>(i) + 0.0123f;
        const SinCos sc = sincos_f(a);
        const double ad = static_cast<double>(a);
        const float es = std::fabs(sc.s - static_cast<float>(std::sin(ad)));
        const float ec = std::fabs(sc.c - static_cast<float>(std::cos(ad)));
        worst = es > worst ? es : worst;
        worst = ec > worst ? ec : worst;
    }
    CHECK(worst < 3e-7f);
    const SinCos z = sincos_f(0.0f);
    CHECK_EQ(z.s, 0.0f);
    CHECK_EQ(z.c, 1.0f);
}

TEST_CASE("arm trajectory: quintic boundary conditions and exact peaks") {
    const Quintic r = quintic_to_rest(0.5f, 0.0f, 0.0f, 1.5f, 2.0f);
    const QuinticPeaks pk = quintic_peaks(r);
    CHECK_NEAR(pk.vel, 1.875f, 1e-5f);    // 30 s^2 (1 - s)^2 at s = 1/2
    CHECK_NEAR(pk.acc, 5.7735027f, 1e-4f); // 10 sqrt(3) / 3
    const Quintic g = quintic_to_rest(0.2f, 0.7f, -1.1f, -0.4f, 1.3f);
    const QuinticPoint a = quintic_eval(g, 0.0f, 1.0f / 1.3f);
    const QuinticPoint b = quintic_eval(g, 1.0f, 1.0f / 1.3f);
    CHECK_NEAR(a.pos, 0.2f, 1e-6f);
    CHECK_NEAR(a.vel, 0.7f, 1e-6f);
    CHECK_NEAR(a.acc, -1.1f, 1e-5f);
    CHECK_NEAR(b.pos, -0.4f, 1e-6f);
    CHECK_NEAR(b.vel, 0.0f, 1e-5f);
    CHECK_NEAR(b.acc, 0.0f, 1e-4f);
    // Peaks against dense sampling for a few start states.
    const float starts[4][3] = {{0.0f, 2.0f, 3.0f}, {0.0f, -1.5f, 4.0f}, {1.0f, 0.3f, -5.0f},
                                {0.0f, 2.5f, 0.0f}};
    for (const auto& st : starts) {
        const Quintic q = quintic_to_rest(st[0], st[1], st[2], 0.6f, 0.9f);
        const QuinticPeaks p = quintic_peaks(q);
        float sv = 0.0f;
        float sa = 0.0f;
        for (int i = 0; i <= 20000; ++i) {
            const QuinticPoint e = quintic_eval(q, static_cast<float>(i) / 20000.0f, 1.0f);
            sv = std::fabs(e.vel) > sv ? std::fabs(e.vel) : sv;
            sa = std::fabs(e.acc) > sa ? std::fabs(e.acc) : sa;
        }
        CHECK(p.vel >= sv - 1e-5f);
        CHECK(p.vel <= sv + 1e-4f * (1.0f + sv));
        CHECK(p.acc >= sa - 1e-4f);
        CHECK(p.acc <= sa + 1e-3f * (1.0f + sa));
    }
}

TEST_CASE("arm trajectory: move from rest is time-optimal, synchronised, within limits") {
    Trajectory tr = make();
    const JointAngles target{1.2f, kPi - 0.6f};
    const PlanResult r = tr.move_to(target, kT0);
    REQUIRE(r.status == PlanStatus::kOk);
    // Joint 1: 1.2 rad at 3 rad/s, 6 rad/s^2 -> max(0.75, 1.0733) s; joint 2: 0.6 rad at
    // 1.5 rad/s, 4 rad/s^2 -> max(0.75, 0.9306): joint 1's acceleration sets the time.
    CHECK_NEAR(r.duration_s, std::sqrt(5.7735027f * 1.2f / 6.0f), 1e-4f);
    const uint64_t end = tr.end_time_us();
    CHECK(tr.busy(kT0 + 100000));
    const JointState done = tr.sample(end);
    CHECK_NEAR(done.theta_rad[0], 1.2f, 1e-5f);
    CHECK_NEAR(done.theta_rad[1], kPi - 0.6f, 1e-5f);
    CHECK_NEAR(done.dtheta_rad_s[0], 0.0f, 1e-6f);
    // Both joints still moving just before the end, both at rest at the end: together.
    const JointState before = tr.sample(end - 50000);
    CHECK(std::fabs(before.dtheta_rad_s[0]) > 1e-3f);
    CHECK(std::fabs(before.dtheta_rad_s[1]) > 1e-3f);
    const Sweep w = sweep(tr, kT0, end + 5000);
    check_smooth_and_limited(w);
    CHECK(w.max_acc_ratio > 0.99f);  // the binding limit is reached
    tr.update(end + 1);
    CHECK_EQ(tr.queued(), 0);
    CHECK(!tr.busy(end + 1));
    CHECK_NEAR(tr.sample(end + 1000000).theta_rad[0], 1.2f, 1e-6f);
}

TEST_CASE("arm trajectory: a short move is set by the jerk limit") {
    Trajectory tr = make();
    const PlanResult r = tr.move_to({0.05f, kPi}, kT0);
    REQUIRE(r.status == PlanStatus::kOk);
    CHECK_NEAR(r.duration_s, std::cbrt(60.0f * 0.05f / 80.0f), 1e-4f);  // not sqrt(5.77 d / a)
    check_smooth_and_limited(sweep(tr, kT0, tr.end_time_us() + 2000));
}

TEST_CASE("arm trajectory: requested duration stretches the move") {
    Trajectory tr = make();
    const PlanResult r = tr.move_to({0.3f, kPi + 0.2f}, kT0, 2.5f);
    REQUIRE(r.status == PlanStatus::kOk);
    CHECK_NEAR(r.duration_s, 2.5f, 1e-6f);
    CHECK_EQ(tr.end_time_us(), kT0 + 2500000);
    // The velocity follows 30 s^2 (1-s)^2 d / T: at mid-move 1.875 d / T.
    CHECK_NEAR(tr.sample(kT0 + 1250000).dtheta_rad_s[0], 1.875f * 0.3f / 2.5f, 1e-5f);
}

TEST_CASE("arm trajectory: replanning mid-move keeps position, velocity, acceleration") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({1.5f, kPi - 0.7f}, kT0).status == PlanStatus::kOk);
    const uint64_t t_re = kT0 + 400000;
    const JointState before = tr.sample(t_re);
    CHECK(std::fabs(before.dtheta_rad_s[0]) > 0.5f);
    const PlanResult r = tr.move_to({-1.0f, kPi + 0.5f}, t_re);  // reverse both joints
    REQUIRE(r.status == PlanStatus::kOk);
    const JointState after = tr.sample(t_re);
    for (int j = 0; j < 2; ++j) {
        CHECK_NEAR(after.theta_rad[j], before.theta_rad[j], 1e-6f);
        CHECK_NEAR(after.dtheta_rad_s[j], before.dtheta_rad_s[j], 1e-5f);
        CHECK_NEAR(after.ddtheta_rad_s2[j], before.ddtheta_rad_s2[j], 1e-4f);
    }
    const Sweep w = sweep(tr, kT0, tr.end_time_us() + 2000);
    check_smooth_and_limited(w);
    const JointState end = tr.sample(tr.end_time_us());
    CHECK_NEAR(end.theta_rad[0], -1.0f, 1e-5f);
    CHECK_NEAR(end.theta_rad[1], kPi + 0.5f, 1e-5f);
}

TEST_CASE("arm trajectory: stop decelerates within the limits and holds") {
    for (int k = 1; k <= 9; ++k) {
        Trajectory tr = make();
        REQUIRE(tr.move_to({2.0f, kPi + 0.9f}, kT0).status == PlanStatus::kOk);
        const uint64_t t_stop = kT0 + static_cast<uint64_t>(k) * (tr.end_time_us() - kT0) / 10;
        const JointState at = tr.sample(t_stop);
        const PlanResult r = tr.stop(t_stop);
        CHECK(r.status == PlanStatus::kOk);
        const Sweep w = sweep(tr, kT0, tr.end_time_us() + 3000);
        check_smooth_and_limited(w);
        const JointState rest = tr.sample(tr.end_time_us());
        CHECK_NEAR(rest.dtheta_rad_s[0], 0.0f, 1e-5f);
        CHECK_NEAR(rest.dtheta_rad_s[1], 0.0f, 1e-5f);
        // It stops short of the old goal, moving on in the direction it was going.
        CHECK(rest.theta_rad[0] >= at.theta_rad[0] - 1e-6f);
        CHECK(rest.theta_rad[0] <= 2.0f + 1e-5f);
        CHECK(within_limits(ArmParams{}, tr.final_pose()));
    }
    // Stop while resting: stays put.
    Trajectory tr = make();
    const PlanResult r = tr.stop(kT0);
    CHECK(r.status == PlanStatus::kOk);
    CHECK_NEAR(tr.sample(kT0 + 100000).theta_rad[0], 0.0f, 1e-7f);
    CHECK_NEAR(tr.sample(kT0 + 100000).theta_rad[1], kPi, 1e-6f);
}

TEST_CASE("arm trajectory: waypoint queue runs in order and refuses overflow") {
    Trajectory tr = make();
    const JointAngles wp[3] = {{0.5f, kPi - 0.3f}, {-0.5f, kPi + 0.3f}, {0.0f, kPi}};
    uint64_t ends[3];
    for (int i = 0; i < 3; ++i) {
        REQUIRE(tr.append(wp[i], kT0).status == PlanStatus::kOk);
        ends[i] = tr.end_time_us();
    }
    CHECK_EQ(tr.queued(), 3);
    for (int i = 0; i < 3; ++i) {
        const JointState s = tr.sample(ends[i]);
        CHECK_NEAR(s.theta_rad[0], wp[i].theta1_rad, 1e-5f);
        CHECK_NEAR(s.theta_rad[1], wp[i].theta2_rad, 1e-5f);
        CHECK_NEAR(s.dtheta_rad_s[0], 0.0f, 1e-5f);
    }
    check_smooth_and_limited(sweep(tr, kT0, ends[2] + 2000));
    tr.update(ends[0] + 10);
    CHECK_EQ(tr.queued(), 2);
    for (int i = 2; i < Trajectory::kMaxSegments; ++i)
        CHECK(tr.append({0.1f * static_cast<float>(i), kPi}, ends[0] + 10).status == PlanStatus::kOk);
    CHECK(tr.append({0.0f, kPi}, ends[0] + 10).status == PlanStatus::kQueueFull);
    // A replace (move_to) drops the queue.
    CHECK(tr.move_to({0.2f, kPi}, ends[0] + 20).status == PlanStatus::kOk);
    CHECK_EQ(tr.queued(), 1);
}

TEST_CASE("arm trajectory: Cartesian targets through IK, refusing bad ones") {
    Trajectory tr = make();
    const ArmParams p;
    const Vec3 goal = forward_kinematics_m(p, {1.0f, kPi - 0.5f});
    const PlanResult r = tr.move_to_point(goal, IkBranch::kNearest, kT0);
    REQUIRE(r.status == PlanStatus::kOk);
    const JointState end = tr.sample(tr.end_time_us());
    const Vec3 reached = forward_kinematics_m(p, {end.theta_rad[0], end.theta_rad[1]});
    const Vec3 d = reached - goal;
    CHECK(std::sqrt(dot(d, d)) < 1e-5f);  // far below the 1 mm requirement
    // The mirrored branch of the same point: t1 - pi, t2 mirrored.
    const PlanResult m = tr.move_to_point(goal, IkBranch::kMirrored, kT0);
    REQUIRE(m.status == PlanStatus::kOk);
    CHECK_NEAR(m.target.theta1_rad, 1.0f - kPi, 1e-5f);
    CHECK_NEAR(m.target.theta2_rad, kPi + 0.5f, 1e-5f);
    const JointAngles before = tr.final_pose();
    const PlanResult off = tr.move_to_point({0.0f, 0.0f, -0.1f}, IkBranch::kNearest, kT0);
    CHECK(off.status == PlanStatus::kUnreachable);
    CHECK(off.ik == IkStatus::kOffSphere);
    const PlanResult up = tr.move_to_point({0.0f, 0.0f, 0.25f}, IkBranch::kNearest, kT0);
    CHECK(up.status == PlanStatus::kUnreachable);
    CHECK(up.ik == IkStatus::kUpperHemisphere);
    // t2 = 1.9 rad (108.9 deg) is beyond joint 2's 123.75 deg end, and so is its mirror.
    const Vec3 wide = forward_kinematics_m(p, {0.3f, 1.9f});
    const PlanResult lim = tr.move_to_point(wide, IkBranch::kNearest, kT0);
    CHECK(lim.status == PlanStatus::kOutsideLimits);
    CHECK(tr.move_to_point({NAN, 0.0f, -0.25f}, IkBranch::kPrimary, kT0).status ==
          PlanStatus::kNotFinite);
    // Refusals leave the plan untouched.
    CHECK_NEAR(tr.final_pose().theta1_rad, before.theta1_rad, 0.0f);
    CHECK_NEAR(tr.final_pose().theta2_rad, before.theta2_rad, 0.0f);
}

TEST_CASE("arm trajectory: bad joint targets and configuration are refused") {
    Trajectory tr = make();
    CHECK(tr.move_to({NAN, kPi}, kT0).status == PlanStatus::kNotFinite);
    CHECK(tr.move_to({0.0f, INFINITY}, kT0).status == PlanStatus::kNotFinite);
    CHECK(tr.move_to({2.8f, kPi}, kT0).status == PlanStatus::kOutsideLimits);
    CHECK(tr.move_to({0.0f, 1.9f}, kT0).status == PlanStatus::kOutsideLimits);
    CHECK(tr.move_to({0.0f, kPi}, kT0, -1.0f).status == PlanStatus::kNotFinite);
    CHECK(tr.append({0.0f, 5.0f}, kT0).status == PlanStatus::kOutsideLimits);
    CHECK_EQ(tr.queued(), 0);
    MotionLimits bad;
    bad.max_acc_rad_s2[1] = 0.0f;
    CHECK(!tr.configure(ArmParams{}, bad));
    bad = MotionLimits{};
    bad.max_vel_rad_s[0] = NAN;
    CHECK(!tr.configure(ArmParams{}, bad));
    ArmParams badp;
    badp.l2_m = -0.1f;
    CHECK(!tr.configure(badp, MotionLimits{}));
    CHECK(plan_status_name(PlanStatus::kQueueFull)[0] == 'q');
}

TEST_CASE("arm trajectory: sampled rates are the derivatives of the sampled positions") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({-1.3f, kPi + 0.8f}, kT0).status == PlanStatus::kOk);
    for (uint64_t t = kT0 + 50000; t < tr.end_time_us() - 50000; t += 97000) {
        const JointState a = tr.sample(t - 500), b = tr.sample(t + 500), c = tr.sample(t);
        for (int j = 0; j < 2; ++j) {
            CHECK_NEAR((b.theta_rad[j] - a.theta_rad[j]) / 1e-3f, c.dtheta_rad_s[j], 2e-3f);
            CHECK_NEAR((b.dtheta_rad_s[j] - a.dtheta_rad_s[j]) / 1e-3f, c.ddtheta_rad_s2[j], 2e-2f);
        }
    }
}

TEST_CASE("arm trajectory: preview gives the exact wrench of the planned future") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({1.0f, kPi - 0.8f}, kT0).status == PlanStatus::kOk);
    ArmWrench pv[31];
    const uint64_t t0 = kT0 + 200000;
    CHECK_EQ(tr.preview(t0, 10000, 31, pv), 31);  // 300 ms ahead at 10 ms steps
    for (int k = 0; k < 31; ++k) {
        const ArmWrench w = arm_wrench(ArmParams{}, tr.sample(t0 + 10000u * static_cast<uint64_t>(k)));
        CHECK_NEAR(pv[k].force_b_n.x, w.force_b_n.x, 1e-6f);
        CHECK_NEAR(pv[k].torque_b_nm.y, w.torque_b_nm.y, 1e-6f);
        CHECK_NEAR(pv[k].com_b_m.z, w.com_b_m.z, 1e-7f);
    }
    // The move really shows in the preview: the horizontal force varies.
    CHECK(std::fabs(pv[0].force_b_n.x - pv[30].force_b_n.x) > 0.05f);
    // Past the end: the static wrench of the final pose, repeated.
    ArmWrench late[4];
    tr.preview(tr.end_time_us() - 5000, 10000, 4, late);
    const ArmWrench rest = arm_wrench(ArmParams{}, tr.sample(tr.end_time_us() + 1));
    CHECK_NEAR(late[3].force_b_n.x, rest.force_b_n.x, 1e-6f);
    CHECK_NEAR(late[3].torque_b_nm.y, rest.torque_b_nm.y, 1e-6f);
    CHECK_EQ(tr.preview(t0, 10000, -1, pv), 0);
    CHECK_EQ(tr.preview(t0, 10000, 3, nullptr), 0);
}

TEST_CASE("arm preview cache: slides on the grid, recomputes only new samples") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({1.0f, kPi - 0.8f}, kT0).status == PlanStatus::kOk);
    WrenchPreview pv;  // 31 x 10 ms
    CHECK(!pv.configure(0, 31));
    CHECK(!pv.configure(10000, WrenchPreview::kMaxSamples + 1));
    CHECK_EQ(pv.size(), 0);
    const uint64_t now = kT0 + 123456;
    CHECK_EQ(pv.update(tr, now), 31);
    CHECK_EQ(pv.size(), 31);
    CHECK_EQ(pv.t0_us(), kT0 + 130000);  // first 10 ms grid point at or after now
    auto check_window = [&]() {
        for (int k = 0; k < pv.size(); ++k) {
            const uint64_t t = pv.t0_us() + 10000u * static_cast<uint64_t>(k);
            const ArmWrench w = arm_wrench(ArmParams{}, tr.sample(t));
            CHECK_NEAR(pv.at(k).force_b_n.x, w.force_b_n.x, 1e-6f);
            CHECK_NEAR(pv.at(k).force_b_n.y, w.force_b_n.y, 1e-6f);
            CHECK_NEAR(pv.at(k).force_b_n.z, w.force_b_n.z, 1e-5f);
            CHECK_NEAR(pv.at(k).torque_b_nm.x, w.torque_b_nm.x, 1e-6f);
            CHECK_NEAR(pv.at(k).torque_b_nm.y, w.torque_b_nm.y, 1e-6f);
            CHECK_NEAR(pv.at(k).torque_b_nm.z, w.torque_b_nm.z, 1e-6f);
        }
    };
    check_window();
    CHECK_EQ(pv.update(tr, now), 0);            // nothing new
    CHECK_EQ(pv.update(tr, now + 20000), 2);    // 50 Hz: two new samples
    check_window();
    tr.update(now + 20000);                     // retiring nothing changes the plan
    CHECK_EQ(pv.update(tr, now + 40000), 2);
    check_window();
    // A replan invalidates the window.
    REQUIRE(tr.move_to({-0.5f, kPi + 0.4f}, now + 45000).status == PlanStatus::kOk);
    CHECK(pv.update(tr, now + 60000) > 2);
    check_window();
    // A jump beyond the window recomputes it all; at rest the static wrench is copied.
    const uint64_t late = tr.end_time_us() + 1000000;
    CHECK_EQ(pv.update(tr, late), 1);
    check_window();
    CHECK(pv.configure(20000, 16));
    CHECK_EQ(pv.update(tr, late), 1);
    CHECK_EQ(pv.size(), 16);
}

TEST_CASE("arm preview cache: bounded work per update still gives exactly the uncached samples") {
    Trajectory tr = make();
    WrenchPreview pv;
    REQUIRE(pv.configure(10000, 31));
    const uint64_t tick = 2000;  // the preview task's period
    const int per_run = 3;
    int runs_since_replan = 0;
    bool waiting = false;        // no whole window since the last replan
    int worst_wait = 0;          // runs from a replan to the first whole window
    int checked = 0;
    int replans = 0;
    ArmWrench ref[31];
    for (uint64_t now = kT0; now < kT0 + 2500000; now += tick) {
        // Replans: from rest, mid-move (twice), a stop mid-move, and one before the window
        // could even complete.
        const uint64_t dt = now - kT0;
        if (dt == 10000) REQUIRE(tr.move_to({1.0f, kPi - 0.6f}, now).status == PlanStatus::kOk);
        if (dt == 300000) REQUIRE(tr.move_to({-0.7f, kPi + 0.5f}, now).status == PlanStatus::kOk);
        if (dt == 310000) REQUIRE(tr.move_to({-0.2f, kPi + 0.2f}, now).status == PlanStatus::kOk);
        if (dt == 900000) REQUIRE(tr.move_to({0.9f, kPi}, now).status == PlanStatus::kOk);
        if (dt == 1100000) tr.stop(now);
        if (dt == 10000 || dt == 300000 || dt == 310000 || dt == 900000 || dt == 1100000) {
            ++replans;
            runs_since_replan = 0;
            waiting = true;
        }
        tr.update(now);
        ++runs_since_replan;
        const int n = pv.update(tr, now, per_run);
        CHECK(n <= per_run);
        CHECK(pv.t0_us() >= now);
        CHECK(pv.t0_us() < now + 10000);
        CHECK(pv.t0_us() % 10000 == 0);
        if (!pv.complete()) {
            CHECK_EQ(pv.size(), 0);
            continue;
        }
        if (waiting && runs_since_replan > worst_wait) worst_wait = runs_since_replan;
        waiting = false;
        REQUIRE(pv.size() == 31);
        // Bit for bit what the uncached computation gives for the same window.
        REQUIRE(tr.preview(pv.t0_us(), 10000, 31, ref) == 31);
        bool same = true;
        for (int k = 0; k < 31; ++k) {
            const WrenchSample& s = pv.at(k);
            same = same && s.force_b_n.x == ref[k].force_b_n.x && s.force_b_n.y == ref[k].force_b_n.y &&
                   s.force_b_n.z == ref[k].force_b_n.z && s.torque_b_nm.x == ref[k].torque_b_nm.x &&
                   s.torque_b_nm.y == ref[k].torque_b_nm.y && s.torque_b_nm.z == ref[k].torque_b_nm.z;
        }
        CHECK(same);
        ++checked;
    }
    CHECK_EQ(replans, 5);
    // 31 samples at 3 a run: whole again after at most 11 runs (22 ms) following a replan.
    CHECK(worst_wait <= 11);
    CHECK(worst_wait >= 10);  // the budget really was applied
    CHECK(checked > 1000);
}

TEST_CASE("arm preview cache: a budget of zero only slides; rest samples cost nothing") {
    Trajectory tr = make();
    WrenchPreview pv;
    REQUIRE(pv.configure(10000, 31));
    REQUIRE(tr.move_to({0.5f, kPi + 0.3f}, kT0).status == PlanStatus::kOk);
    CHECK_EQ(pv.update(tr, kT0, 0), 0);
    CHECK(!pv.complete());
    CHECK_EQ(pv.missing(), 31);
    CHECK_EQ(pv.update(tr, kT0 + 2000, 5), 5);
    CHECK_EQ(pv.missing(), 26);
    CHECK_EQ(pv.t0_us(), kT0 + 10000);
    // Sliding by one step drops one computed sample and leaves one more to compute.
    CHECK_EQ(pv.update(tr, kT0 + 12000, 0), 0);
    CHECK_EQ(pv.t0_us(), kT0 + 20000);
    CHECK_EQ(pv.missing(), 27);
    // Long after the end: one wrench, the other 30 samples are copies of the static one.
    const uint64_t late = tr.end_time_us() + 5000000;
    CHECK_EQ(pv.update(tr, late, 1), 1);
    CHECK(pv.complete());
}

namespace {

// Worst ratio of peak to limit of a to-rest quintic pair from `start` lasting T (the
// planner's feasibility test, written out here to judge its answers).
float worst_ratio(const JointState& start, JointAngles goal, float T) {
    const MotionLimits lim = planner_limits();
    const float g[2] = {goal.theta1_rad, goal.theta2_rad};
    float worst = 0.0f;
    for (int j = 0; j < 2; ++j) {
        const QuinticPeaks pk = quintic_peaks(quintic_to_rest(
            start.theta_rad[j], start.dtheta_rad_s[j], start.ddtheta_rad_s2[j], g[j], T));
        const float r[3] = {pk.vel / (T * lim.max_vel_rad_s[j]),
                            pk.acc / (T * T * lim.max_acc_rad_s2[j]),
                            pk.jerk / (T * T * T * lim.max_jerk_rad_s3[j])};
        for (float v : r) worst = v > worst ? v : worst;
    }
    return worst;
}

}  // namespace

TEST_CASE("arm trajectory: a replan of a moving arm is the shortest feasible within 2 %") {
    const JointAngles targets[3] = {{0.3f, kPi + 0.15f}, {-0.9f, kPi - 0.4f}, {1.4f, kPi + 0.6f}};
    int searched = 0;
    for (int k = 1; k <= 8; ++k) {
        for (const JointAngles& goal : targets) {
            Trajectory tr = make();
            REQUIRE(tr.move_to({0.8f, kPi + 0.45f}, kT0, 1.0f).status == PlanStatus::kOk);
            const uint64_t t_re = kT0 + 100000u * static_cast<uint64_t>(k);
            const JointState start = tr.sample(t_re);
            const uint32_t evals0 = tr.evaluations();
            const PlanResult r = tr.move_to(goal, t_re);
            const uint32_t evals = tr.evaluations() - evals0;
            if (r.status != PlanStatus::kOk) {
                // No single segment fits this reversal: then truly none near the least violating.
                CHECK(r.status == PlanStatus::kInfeasible);
                continue;
            }
            CHECK(worst_ratio(start, goal, r.duration_s) <= 1.0f + 2e-4f);
            CHECK(evals <= 9);
            if (evals > 1) {  // searched (not the first guess): nothing feasible 2 % shorter
                CHECK(worst_ratio(start, goal, r.duration_s / 1.021f) > 1.0f);
                ++searched;
            }
            check_smooth_and_limited(sweep(tr, kT0, tr.end_time_us() + 2000));
        }
    }
    CHECK(searched >= 10);
}

TEST_CASE("arm trajectory: deferred replan runs a bounded search, then takes over continuously") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({1.5f, kPi - 0.7f}, kT0).status == PlanStatus::kOk);
    const uint64_t t_cmd = kT0 + 400000;
    const uint32_t lead = 10000;
    Trajectory old_plan = tr;  // what the arm would have done
    const PlanResult r = tr.move_to_deferred({-1.0f, kPi + 0.5f}, t_cmd, 0.0f, lead);
    REQUIRE(r.status == PlanStatus::kOk);
    CHECK(tr.planning());
    // Until the start time the old plan runs on, one evaluation per 1 ms tick.
    for (uint64_t t = t_cmd; t < t_cmd + lead; t += 1000) {
        const uint32_t e0 = tr.evaluations();
        CHECK(tr.plan_step(t, 1));
        CHECK(tr.evaluations() - e0 <= 1);
        CHECK(tr.sample(t).theta_rad[0] == old_plan.sample(t).theta_rad[0]);
    }
    CHECK(!tr.plan_step(t_cmd + lead, 1));  // in place at the start time
    CHECK(!tr.planning());
    CHECK(tr.last_deferred_status() == PlanStatus::kOk);
    // Continuous through the take-over and within the limits to the end.
    const JointState before = old_plan.sample(t_cmd + lead);
    const JointState after = tr.sample(t_cmd + lead);
    for (int j = 0; j < 2; ++j) {
        CHECK_NEAR(after.theta_rad[j], before.theta_rad[j], 1e-6f);
        CHECK_NEAR(after.dtheta_rad_s[j], before.dtheta_rad_s[j], 1e-5f);
        CHECK_NEAR(after.ddtheta_rad_s2[j], before.ddtheta_rad_s2[j], 1e-4f);
    }
    check_smooth_and_limited(sweep(tr, t_cmd + lead, tr.end_time_us() + 2000));
    CHECK_NEAR(tr.final_pose().theta1_rad, -1.0f, 1e-5f);
    CHECK_NEAR(tr.final_pose().theta2_rad, kPi + 0.5f, 1e-5f);
    // From rest: one evaluation (the first guess is the optimum), in place at the start time.
    Trajectory rest = make();
    const uint32_t e0 = rest.evaluations();
    REQUIRE(rest.move_to_deferred({0.4f, kPi}, kT0, 0.0f, lead).status == PlanStatus::kOk);
    CHECK(rest.planning());
    CHECK(rest.plan_step(kT0 + 1000, 1));
    CHECK(rest.plan_step(kT0 + 2000, 1));
    CHECK_EQ(rest.evaluations() - e0, 1u);
    CHECK(!rest.busy(kT0 + 5000));
    CHECK(!rest.plan_step(kT0 + lead, 1));
    CHECK_EQ(rest.evaluations() - e0, 1u);
    CHECK(rest.busy(kT0 + lead + 1000));
    CHECK_NEAR(rest.sample(kT0 + lead).dtheta_rad_s[0], 0.0f, 1e-7f);
    CHECK(rest.sample(kT0 + lead + 50000).dtheta_rad_s[0] > 0.01f);
    // A stop at rest needs no search: done at once.
    CHECK(rest.stop_deferred(rest.end_time_us() + 1, lead).status == PlanStatus::kOk);
    CHECK(!rest.planning());
    // Bad targets are refused at once, like move_to.
    CHECK(tr.move_to_deferred({0.0f, 1.0f}, t_cmd, 0.0f, lead).status == PlanStatus::kOutsideLimits);
    CHECK(tr.move_to_deferred({std::nanf(""), kPi}, t_cmd, 0.0f, lead).status ==
          PlanStatus::kNotFinite);
}

TEST_CASE("arm trajectory: a deferred reversal no single segment fits brakes, then goes") {
    // The firmware's default limits (2 and 1 rad/s, 8 and 4 rad/s^2): joint 2 near its speed
    // limit cannot reverse within one quintic without overshooting it.
    MotionLimits lim;
    lim.max_vel_rad_s[0] = 2.0f;
    lim.max_vel_rad_s[1] = 1.0f;
    lim.max_acc_rad_s2[0] = 8.0f;
    lim.max_acc_rad_s2[1] = 4.0f;
    int braked = 0;
    for (int k = 20; k <= 48; k += 4) {
        Trajectory tr;
        REQUIRE(tr.configure(ArmParams{}, lim));
        tr.reset({0.0f, kPi}, kT0);
        REQUIRE(tr.move_to({0.9f, kPi + 0.5f}, kT0).status == PlanStatus::kOk);
        const uint64_t t_cmd = kT0 + 10000u * static_cast<uint64_t>(k);
        const JointAngles goal{-0.4f, kPi - 0.3f};
        Trajectory probe = tr;
        const bool single = probe.move_to(goal, t_cmd + 10000).status == PlanStatus::kOk;
        REQUIRE(tr.move_to_deferred(goal, t_cmd, 0.0f, 10000).status == PlanStatus::kOk);
        const uint32_t e0 = tr.evaluations();
        for (uint64_t t = t_cmd; tr.planning(); t += 1000) tr.plan_step(t, 1);
        CHECK(tr.evaluations() - e0 <= 16);  // even with the brake: about the lead's worth
        CHECK(tr.last_deferred_status() == PlanStatus::kOk);
        CHECK_EQ(tr.queued(), single ? 1 : 2);  // the brake, then the move from rest
        if (!single) ++braked;
        // Continuous and within the limits throughout (scaled to these limits).
        const Sweep w = sweep(tr, kT0, tr.end_time_us() + 2000);
        CHECK(w.max_step_pos <= 0.0021f);
        CHECK(w.max_step_vel <= 0.0081f);
        CHECK(w.max_step_acc <= 0.0801f);
        for (uint64_t t = kT0; t < tr.end_time_us(); t += 1000) {
            const JointState q = tr.sample(t);
            for (int j = 0; j < 2; ++j) {
                CHECK(std::fabs(q.dtheta_rad_s[j]) <= lim.max_vel_rad_s[j] * 1.001f);
                CHECK(std::fabs(q.ddtheta_rad_s2[j]) <= lim.max_acc_rad_s2[j] * 1.001f);
            }
        }
        CHECK_NEAR(tr.final_pose().theta1_rad, -0.4f, 1e-5f);
        CHECK_NEAR(tr.final_pose().theta2_rad, kPi - 0.3f, 1e-5f);
    }
    CHECK(braked >= 3);
}

TEST_CASE("arm trajectory: deferred stop and replacing a pending plan") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({2.0f, kPi + 0.9f}, kT0).status == PlanStatus::kOk);
    const uint64_t t_cmd = kT0 + 500000;
    REQUIRE(tr.move_to_deferred({0.5f, kPi}, t_cmd, 0.0f, 10000).status == PlanStatus::kOk);
    tr.plan_step(t_cmd + 1000, 1);
    // A stop replaces the pending move; it brakes from the state 10 ms on.
    REQUIRE(tr.stop_deferred(t_cmd + 2000, 10000).status == PlanStatus::kOk);
    for (uint64_t t = t_cmd + 2000; tr.planning(); t += 1000) tr.plan_step(t, 1);
    const Sweep w = sweep(tr, kT0, tr.end_time_us() + 3000);
    check_smooth_and_limited(w);
    const JointState rest = tr.sample(tr.end_time_us());
    CHECK_NEAR(rest.dtheta_rad_s[0], 0.0f, 1e-5f);
    CHECK(rest.theta_rad[0] > tr.sample(t_cmd).theta_rad[0]);  // it went on braking, not back
    // reset drops a pending plan.
    REQUIRE(tr.move_to({1.0f, kPi}, tr.end_time_us() + 1).status == PlanStatus::kOk);
    REQUIRE(tr.move_to_deferred({0.0f, kPi}, tr.end_time_us() - 300000, 0.0f, 10000).status ==
            PlanStatus::kOk);
    CHECK(tr.planning());
    tr.reset({0.2f, kPi}, tr.end_time_us());
    CHECK(!tr.planning());
    CHECK(!tr.plan_step(tr.end_time_us() + 50000, 1));
}

TEST_CASE("trajectory: delay moves the rest of the plan, the queue and a pending plan later") {
    Trajectory tr = make();
    REQUIRE(tr.move_to({1.0f, kPi}, kT0).status == PlanStatus::kOk);
    REQUIRE(tr.append({-0.5f, kPi + 0.3f}, kT0).status == PlanStatus::kOk);
    const uint64_t mid = kT0 + 400000;
    const JointState at_mid = tr.sample(mid);
    const JointState later = tr.sample(mid + 250000);
    const uint64_t end = tr.end_time_us();
    const uint32_t rev = tr.revision();
    tr.delay(mid, 300000);
    CHECK(tr.revision() != rev);
    CHECK_EQ(tr.end_time_us(), end + 300000);
    for (int j = 0; j < 2; ++j) {
        CHECK_NEAR(tr.sample(mid + 300000).theta_rad[j], at_mid.theta_rad[j], 1e-6);
        CHECK_NEAR(tr.sample(mid + 300000).dtheta_rad_s[j], at_mid.dtheta_rad_s[j], 1e-5);
        CHECK_NEAR(tr.sample(mid + 550000).theta_rad[j], later.theta_rad[j], 1e-6);
    }
    // A pending (deferred) plan starts its lead later too, from the same planned state.
    const uint64_t now = mid + 300000;
    REQUIRE(tr.stop_deferred(now, 10000).status == PlanStatus::kOk);
    REQUIRE(tr.planning());
    tr.delay(now + 2000, 50000);
    for (int k = 0; k < 40 && tr.planning(); ++k) tr.plan_step(now + 52000 + 1000 * k, 4);
    CHECK(!tr.planning());
    const Sweep w = sweep(tr, now + 52000, tr.end_time_us() + 10000);
    CHECK(w.max_step_pos < 0.01f);  // continuous through the delayed stop
    CHECK(w.max_vel_ratio <= 1.02f);
    CHECK(!tr.busy(tr.end_time_us()));
}
