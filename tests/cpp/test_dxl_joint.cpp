// Joint radians <-> XL-320 ticks with gear ratio, centre and direction; limits refused.
#include <cmath>
#include <limits>

#include "core/dxl/joint.hpp"
#include "core/dxl/servo_manager.hpp"
#include "testing.hpp"

using namespace uavarm::dxl;

TEST_CASE("dxl joint: joint 1 centre, ends and one tick") {
    const JointConfig j = default_servo_config().joint[0];
    uint16_t t = 0;
    REQUIRE(joint_to_tick(j, 0.0f, t) == ConvertResult::kOk);
    CHECK_EQ(t, 512);
    REQUIRE(joint_to_tick(j, kTickRad, t) == ConvertResult::kOk);
    CHECK_EQ(t, 513);
    REQUIRE(joint_to_tick(j, j.max_rad, t) == ConvertResult::kOk);
    CHECK_EQ(t, 1023);
    REQUIRE(joint_to_tick(j, j.min_rad, t) == ConvertResult::kOk);
    CHECK(t <= 1);
    CHECK_NEAR(tick_to_joint_rad(j, 512), 0.0f, 1e-6f);
    CHECK_NEAR(tick_to_joint_rad(j, 1023), 2.6154f, 1e-3f);
}

TEST_CASE("dxl joint: joint 2's 8/3 stage about pi") {
    const JointConfig j = default_servo_config().joint[1];
    uint16_t t = 0;
    REQUIRE(joint_to_tick(j, 3.14159265f, t) == ConvertResult::kOk);
    CHECK_EQ(t, 512);
    // 10 degrees of joint = 26.67 degrees of servo = 90.9 ticks.
    REQUIRE(joint_to_tick(j, 3.14159265f + 0.17453293f, t) == ConvertResult::kOk);
    CHECK_EQ(t, 603);
    CHECK_NEAR(tick_to_joint_rad(j, 603), 3.14159265f + 0.17453293f, 0.5f * kTickRad / 2.6667f);
    REQUIRE(joint_to_tick(j, j.max_rad, t) == ConvertResult::kOk);
    CHECK_EQ(t, 1023);
    REQUIRE(joint_to_tick(j, j.min_rad, t) == ConvertResult::kOk);
    CHECK(t <= 1);
}

TEST_CASE("dxl joint: round trip over the whole range for both joints") {
    const ServoManagerConfig c = default_servo_config();
    for (int k = 0; k < 2; ++k) {
        const JointConfig& j = c.joint[k];
        float worst = 0.0f;
        for (uint16_t tick = 1; tick < 1023; ++tick) {
            const float rad = tick_to_joint_rad(j, tick);
            uint16_t back = 0;
            REQUIRE(joint_to_tick(j, rad, back) == ConvertResult::kOk);
            CHECK_EQ(back, tick);
            const float err = std::fabs(tick_to_joint_rad(j, back) - rad);
            if (err > worst) worst = err;
        }
        CHECK(worst < 1e-5f);
    }
}

TEST_CASE("dxl joint: direction -1 mirrors about the centre") {
    JointConfig j = default_servo_config().joint[0];  // gear 1, +-150 deg
    j.direction = -1;
    j.center_rad = 0.5f;
    uint16_t t = 0;
    REQUIRE(joint_to_tick(j, 0.5f + 10.0f * kTickRad, t) == ConvertResult::kOk);
    CHECK_EQ(t, 502);
    CHECK_NEAR(tick_to_joint_rad(j, 502), 0.5f + 10.0f * kTickRad, 1e-5f);
    CHECK(speed_raw_to_joint_rad_s(j, 100) < 0.0f);
}

TEST_CASE("dxl joint: refuses NaN, inf and angles outside the limits") {
    const JointConfig j = default_servo_config().joint[1];
    uint16_t t = 77;
    CHECK(joint_to_tick(j, std::numeric_limits<float>::quiet_NaN(), t) ==
          ConvertResult::kNotFinite);
    CHECK(joint_to_tick(j, std::numeric_limits<float>::infinity(), t) ==
          ConvertResult::kNotFinite);
    CHECK(joint_to_tick(j, j.max_rad + 1e-3f, t) == ConvertResult::kOutOfLimits);
    CHECK(joint_to_tick(j, j.min_rad - 1e-3f, t) == ConvertResult::kOutOfLimits);
    CHECK(joint_to_tick(j, 0.0f, t) == ConvertResult::kOutOfLimits);
    CHECK_EQ(t, 77);  // untouched
    // A limit wider than the servo's travel is refused rather than clamped.
    JointConfig wide = j;
    wide.max_rad = j.max_rad + 0.3f;
    CHECK(joint_to_tick(wide, j.max_rad + 0.2f, t) == ConvertResult::kOutOfLimits);
}

TEST_CASE("dxl joint: speed and load registers with the direction bit") {
    const JointConfig j1 = default_servo_config().joint[0];
    const JointConfig j2 = default_servo_config().joint[1];
    // 1023 units = about 114 rpm at the shaft.
    CHECK_NEAR(speed_raw_to_joint_rad_s(j1, 1023), 11.89f, 0.02f);
    CHECK_NEAR(speed_raw_to_joint_rad_s(j1, 1024 + 1023), -11.89f, 0.02f);
    CHECK_NEAR(speed_raw_to_joint_rad_s(j2, 1023), 11.89f * 3.0f / 8.0f, 0.02f);
    CHECK_EQ(speed_raw_to_joint_rad_s(j1, 1024), 0.0f);
    CHECK_NEAR(load_raw_to_fraction(512), 0.5f, 1e-3f);
    CHECK_NEAR(load_raw_to_fraction(1024 + 512), -0.5f, 1e-3f);
    // Joint torque estimate: the stage multiplies the shaft torque.
    CHECK_NEAR(load_raw_to_joint_torque_nm(j2, 1023), 0.39f * 8.0f / 3.0f, 1e-3f);
}
