// Arm geometry, masses, joint limits and servo mapping: the kinematics, the wrench and the
// planner read it, the servo manager takes each joint's servo fields. The fields and their
// defaults are the schema's [[param]] struct = "arm" (protocol/schema.toml); uavarm/config.py's
// ArmParams has the same fields with the same defaults.
//
// Frames (SI units): B is the UAV body frame, z up, origin at the UAV centre of mass.
// M has B's axes and its origin at (0, 0, -l1) in B. Joint 1 turns about z_M, joint 2
// swings the link in the vertical plane at azimuth theta1; theta2 = pi hangs straight down.
#pragma once

#include <cstdint>

#include "uavarm_params.hpp"

namespace uavarm::arm {

constexpr float kPi = 3.14159265358979f;
constexpr float kTwoPi = 6.28318530717959f;
constexpr float kGravity = 9.80665f;  // m/s^2, acts along -z_B (UAV level)

// One joint: its limits in joint radians, then how its servo drives it.
struct JointParams {
    float min_rad = 0.0f;
    float max_rad = 0.0f;
    float gear_ratio = 0.0f;  // servo shaft angle per joint angle
    float center_rad = 0.0f;  // joint angle at servo tick 512
    uint8_t servo_id = 0;     // Dynamixel ID
    int8_t direction = 0;     // +1 when servo ticks grow with the joint angle, -1 otherwise
};

struct ArmParams {
    float l1_m = 0.0f;     // B origin to M origin, along -z_B
    float l2_m = 0.0f;     // joint-2 axis to end-effector
    float m1_kg = 0.0f;    // base and first link (thesis), fixed to the UAV
    float m2_kg = 0.0f;    // second link: solid cylinder, centre of mass at l2/2
    float m3_kg = 0.0f;    // payload at the end-effector
    float payload_radius_m = 0.0f;  // 0: point mass; > 0: solid sphere
    float link_radius_m = 0.0f;
    float base_width_m = 0.0f;   // base box along x_M
    float base_depth_m = 0.0f;   // along y_M
    float base_height_m = 0.0f;  // along z_M; box centre h/2 below M's origin (thesis eq. 27)
    JointParams joint1{};
    JointParams joint2{};

    // The schema's defaults.
    constexpr ArmParams() { proto::params::load_arm(proto::params::kDefaults, *this); }
};

// True when every length and mass is finite and in range and min < max for both joints.
bool params_valid(const ArmParams& p);

}  // namespace uavarm::arm
