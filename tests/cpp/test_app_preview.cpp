// WRENCH_PREVIEW in the application: sent at its rate, only whole windows, computed a few
// samples per run, and soon after a replan (also of a moving arm).
#include <cmath>

#include "app/app_rig.hpp"
#include "core/arm/dynamics.hpp"
#include "testing.hpp"

using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;
namespace arm = uavarm::arm;

namespace {

// Runs 1 ms at a time until a preview of trajectory_id arrives (or max_us passes); returns
// how long that took.
uint64_t wait_for_preview(AppRig& rig, uint16_t trajectory_id, uint64_t max_us) {
    const uint64_t start = rig.board.fake_clock.t_us;
    while (rig.board.fake_clock.t_us - start < max_us) {
        rig.run_for(1000);
        if (rig.view.last_preview.trajectory_id == trajectory_id) break;
    }
    return rig.board.fake_clock.t_us - start;
}

// The received chunk equals the firmware's own exact wrench of the plan, bit for bit.
bool chunk_is_exact(AppRig& rig) {
    const proto::WrenchPreview& p = rig.view.last_preview;
    const arm::Trajectory& tr = rig.app.trajectory();
    bool same = p.count > 0;
    for (int k = 0; k < p.count; ++k) {
        const uint64_t t = p.t0_us + static_cast<uint64_t>(p.dt_us) * (p.start_index + k);
        const arm::ArmWrench w = arm::arm_wrench(tr.model(), tr.sample(t));
        same = same && p.force_b_n[3 * k] == w.force_b_n.x && p.force_b_n[3 * k + 1] == w.force_b_n.y &&
               p.force_b_n[3 * k + 2] == w.force_b_n.z && p.torque_b_nm[3 * k] == w.torque_b_nm.x &&
               p.torque_b_nm[3 * k + 1] == w.torque_b_nm.y &&
               p.torque_b_nm[3 * k + 2] == w.torque_b_nm.z;
    }
    return same;
}

}  // namespace

TEST_CASE("app preview: 50 Hz of whole 32-sample windows, soon after every replan") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    // Holding: one preview (two chunks) every 20 ms.
    const uint16_t id0 = rig.view.last_preview.preview_id;
    const int frames0 = rig.view.previews;
    rig.run_for(1000000);
    const int sent = static_cast<uint16_t>(rig.view.last_preview.preview_id - id0);
    CHECK(sent >= 49 && sent <= 51);
    CHECK(rig.view.previews - frames0 == 2 * sent);
    CHECK_EQ(rig.view.last_preview.total_samples, 32);  // the default: 320 ms ahead
    CHECK_EQ(rig.view.last_preview.dt_us, 10000u);

    // A move from rest: planned in the background, it takes over 10 ms after the command
    // (kReplanLeadUs); the first preview of the new plan follows at most 11 preview runs of 2 ms
    // later (plus the 1 ms steps of this loop); its samples are the plan's exact wrench.
    const uint16_t traj0 = rig.view.last_joint_state.trajectory_id;
    proto::SetJointTarget t;
    t.joint_angle_rad[0] = 0.9f;
    t.joint_angle_rad[1] = arm::kPi + 0.5f;
    rig.send(t);
    const uint64_t late_from_rest = wait_for_preview(rig, static_cast<uint16_t>(traj0 + 1), 100000);
    CHECK(late_from_rest <= 36000);
    CHECK(chunk_is_exact(rig));
    CHECK(rig.app.mode() == proto::Mode::kMoving);

    // Retarget the moving arm (a reversal): the same bound.
    rig.run_for(300000);
    CHECK(rig.app.mode() == proto::Mode::kMoving);
    CHECK(std::fabs(rig.app.trajectory().sample(rig.board.fake_clock.t_us).dtheta_rad_s[0]) > 0.5f);
    proto::SetJointTarget again;
    again.joint_angle_rad[0] = -0.4f;
    again.joint_angle_rad[1] = arm::kPi - 0.3f;
    rig.send(again);
    const uint64_t late_moving = wait_for_preview(rig, static_cast<uint16_t>(traj0 + 2), 100000);
    CHECK(late_moving <= 36000);
    CHECK(chunk_is_exact(rig));
    // ... and back to 50 Hz while it moves.
    const uint16_t id1 = rig.view.last_preview.preview_id;
    rig.run_for(200000);
    const int moving_sent = static_cast<uint16_t>(rig.view.last_preview.preview_id - id1);
    CHECK(moving_sent >= 9 && moving_sent <= 11);
    CHECK(chunk_is_exact(rig));
    // It gets there.
    rig.run_for(4000000);
    CHECK(rig.app.mode() == proto::Mode::kHold);
    const arm::JointAngles end = rig.app.trajectory().final_pose();
    CHECK_NEAR(end.theta1_rad, -0.4f, 1e-5f);
    CHECK_NEAR(end.theta2_rad, arm::kPi - 0.3f, 1e-5f);
}

TEST_CASE("app preview: rate 0 sends none") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    proto::SetParam off;
    off.param_id = static_cast<uint16_t>(proto::ParamId::kPreviewHz);
    off.value = 0.0f;
    rig.send(off);
    rig.run_for(20000);
    const int frames = rig.view.previews;
    rig.run_for(500000);
    CHECK_EQ(rig.view.previews, frames);
    proto::SetParam on = off;
    on.value = 25.0f;
    rig.send(on);
    rig.run_for(20000);
    const uint16_t id0 = rig.view.last_preview.preview_id;
    rig.run_for(1000000);
    const int sent = static_cast<uint16_t>(rig.view.last_preview.preview_id - id0);
    CHECK(sent >= 24 && sent <= 26);
}
