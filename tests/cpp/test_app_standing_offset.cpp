// Standing offsets: the servos' sag under load is learnt while the plan rests, held while it
// moves, and the preview is the wrench of the arm as it really hangs (plan + sag).
#include <cmath>

#include "app/app_rig.hpp"
#include "core/app/standing_offset.hpp"
#include "core/arm/dynamics.hpp"
#include "core/arm/fastmath.hpp"
#include "core/arm/preview.hpp"
#include "core/dxl/joint.hpp"
#include "testing.hpp"

using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace app = uavarm::app;
namespace arm = uavarm::arm;
namespace proto = uavarm::proto;

namespace {

arm::JointState at_rest(float t1, float t2) {
    arm::JointState s;
    s.theta_rad[0] = t1;
    s.theta_rad[1] = t2;
    return s;
}

}  // namespace

TEST_CASE("standing offset: learnt at rest, held while moving, deadband, clamp, NaN") {
    app::StandingOffset so;
    const arm::JointState plan = at_rest(0.3f, 2.4f);
    const float hung[2] = {0.3f + 0.001f, 2.4f + 0.05f};  // joint 1 within a tick, joint 2 sags
    uint64_t t = 1000000;
    for (int k = 0; k < 400; ++k, t += 2500) so.update(plan, hung, t);  // 1 s at 400 Hz
    CHECK_EQ(so.joint1_offset_rad(), 0.0f);  // quantization, not sag
    // Joint 2 as a compliance: the sag per unit sin(theta2).
    CHECK_NEAR(so.joint2_sag_rad(), 0.05f / std::sin(2.4f), 2e-4f);
    // Moving: the tracking lag is not learnt, the sag is held.
    const float learnt = so.joint2_sag_rad();
    arm::JointState moving = plan;
    moving.dtheta_rad_s[0] = 1.0f;
    const float lagging[2] = {0.1f, 2.4f + 0.09f};
    for (int k = 0; k < 400; ++k, t += 2500) so.update(moving, lagging, t);
    CHECK_EQ(so.joint2_sag_rad(), learnt);
    // Back at rest: the first sample moves it by dt / tau only.
    so.update(plan, lagging, t);
    CHECK(std::fabs(so.joint2_sag_rad() - learnt) < 0.011f * 0.04f / std::sin(2.4f) + 1e-6f);
    // Hanging straight down the link's weight loads the servo too little to learn from.
    const arm::JointState down = at_rest(0.3f, arm::kPi);
    const float off[2] = {0.3f, arm::kPi + 0.03f};
    const float before = so.joint2_sag_rad();
    for (int k = 0; k < 400; ++k, t += 2500) so.update(down, off, t);
    CHECK_EQ(so.joint2_sag_rad(), before);
    // A servo far off its goal is a tracking fault, not a sag; NaN teaches nothing.
    const float far[2] = {0.3f + 1.0f, 2.4f};
    for (int k = 0; k < 2000; ++k, t += 2500) so.update(plan, far, t);
    CHECK_NEAR(so.joint1_offset_rad(), app::StandingOffset::kMaxRad, 1e-4f);
    const float bad[2] = {NAN, NAN};
    for (int k = 0; k < 2000; ++k, t += 2500) so.update(plan, bad, t);
    CHECK_NEAR(so.joint1_offset_rad(), app::StandingOffset::kMaxRad, 1e-4f);
    so.reset();
    CHECK_EQ(so.joint1_offset_rad(), 0.0f);
    CHECK_EQ(so.joint2_sag_rad(), 0.0f);
}

TEST_CASE("preview: samples at the sagged angles; a small change keeps the window") {
    arm::Trajectory tr;
    arm::ArmParams p;
    CHECK(tr.configure(p, arm::MotionLimits{}));
    tr.reset(arm::JointAngles{0.0f, arm::kPi - 0.7f}, 0);
    // Joint 2 crosses the hanging pose: its sag changes sign on the way.
    CHECK(tr.move_to(arm::JointAngles{1.2f, arm::kPi + 0.5f}, 0).status == arm::PlanStatus::kOk);
    arm::WrenchPreview pv;
    CHECK(pv.configure(10000, 20));
    pv.set_joint_offset(0.0f, 0.07f);
    CHECK_EQ(pv.update(tr, 300000), 20);
    bool exact = pv.complete();
    bool differs = false;
    for (int k = 0; k < pv.size(); ++k) {
        arm::JointState s = tr.sample(pv.t0_us() + 10000u * static_cast<uint64_t>(k));
        const arm::ArmWrench plain = arm::arm_wrench(tr.model(), s);
        s.theta_rad[1] += 0.07f * arm::sincos_f(s.theta_rad[1]).s;
        const arm::ArmWrench w = arm::arm_wrench(tr.model(), s);
        exact = exact && pv.at(k).torque_b_nm.z == w.torque_b_nm.z &&
                pv.at(k).force_b_n.x == w.force_b_n.x;
        differs = differs || std::fabs(plain.torque_b_nm.z - w.torque_b_nm.z) > 1e-4f;
    }
    CHECK(exact);
    CHECK(differs);  // the sag changes the yaw torque of a joint-1 move
    pv.set_joint_offset(0.0f, 0.07f + 0.5f * arm::WrenchPreview::kOffsetStepRad);
    CHECK_EQ(pv.update(tr, 300000), 0);  // kept
    pv.set_joint_offset(0.0f, 0.07f + 2.0f * arm::WrenchPreview::kOffsetStepRad);
    CHECK_EQ(pv.update(tr, 300000), 20);  // started over
}

TEST_CASE("app: a sagging joint-2 servo, and the preview of a joint-1 sweep") {
    AppRig& rig = fresh_rig();
    rig.board.servo2.sag_ticks = 25.0f;
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    proto::SetJointTarget out;
    out.joint_angle_rad[0] = 0.0f;
    out.joint_angle_rad[1] = arm::kPi - 0.7f;
    rig.send(out);
    rig.run_for(3000000);  // there, and resting for more than a second
    CHECK(rig.app.mode() == proto::Mode::kHold);
    const arm::JointState plan = rig.app.trajectory().sample(rig.board.fake_clock.t_us);
    const float measured = rig.view.last_joint_state.measured_angle_rad[1];
    const float sag = measured - plan.theta_rad[1];
    const float tick2 = uavarm::dxl::kTickRad / rig.app.params().arm().joint2.gear_ratio;
    CHECK(std::fabs(sag) > 24.0f * tick2);
    // Within the preview's update step (it keeps its window for smaller changes).
    const float per_sin = sag / std::sin(plan.theta_rad[1]);
    CHECK_NEAR(rig.app.preview().joint2_sag_rad(), per_sin,
               arm::WrenchPreview::kOffsetStepRad + 0.2f * tick2);
    CHECK_EQ(rig.app.preview().joint1_offset_rad(), 0.0f);
    // Sweep joint 1: the sag is held, and the previews are the wrench at plan + sag.
    const float held = rig.app.preview().joint2_sag_rad();
    proto::SetJointTarget sweep = out;
    sweep.joint_angle_rad[0] = 1.2f;
    rig.send(sweep);
    rig.run_for(400000);
    CHECK(rig.app.mode() == proto::Mode::kMoving);
    CHECK_EQ(rig.app.preview().joint2_sag_rad(), held);
    const proto::WrenchPreview& p = rig.view.last_preview;
    const arm::Trajectory& tr = rig.app.trajectory();
    bool same = p.count > 0;
    for (int k = 0; k < p.count; ++k) {
        const uint64_t t = p.t0_us + static_cast<uint64_t>(p.dt_us) * (p.start_index + k);
        arm::JointState s = tr.sample(t);
        s.theta_rad[1] += held * arm::sincos_f(s.theta_rad[1]).s;
        const arm::ArmWrench w = arm::arm_wrench(tr.model(), s);
        same = same && p.torque_b_nm[3 * k + 2] == w.torque_b_nm.z &&
               p.force_b_n[3 * k] == w.force_b_n.x;
    }
    CHECK(same);
}
