// Joint radians <-> XL-320 ticks for one joint: gear ratio (servo shaft angle per joint
// angle; joint 2 has the 8/3 belt stage), the joint angle at tick 512, and the direction
// (+1 when ticks grow with the joint angle).
#pragma once
#include <cstdint>

#include "core/arm/params.hpp"

namespace uavarm::dxl {

// A joint as the servo manager drives it: the arm's joint parameters (servo id, limits, gear
// ratio, centre, direction; the schema's joint1/joint2, as uavarm/config.py JointParams).
using JointConfig = arm::JointParams;

// One tick: 300 degrees over 1023 steps.
constexpr float kTickRad = 5.23598776f / 1023.0f;
// Present Speed unit: about 0.111 rpm.
constexpr float kSpeedUnitRadS = 0.111f * 6.28318531f / 60.0f;
// Stall torque at 7.4 V; Present Load is a fraction of it (1023 = 100 %).
constexpr float kStallTorqueNm = 0.39f;

enum class ConvertResult : uint8_t { kOk = 0, kNotFinite, kOutOfLimits };

// Goal tick for a joint angle; refuses NaN/inf and angles outside [min_rad, max_rad].
ConvertResult joint_to_tick(const JointConfig& j, float joint_rad, uint16_t& tick);
float tick_to_joint_rad(const JointConfig& j, uint16_t tick);
// The same for a fractional tick (a mean of several readings).
float mean_tick_to_joint_rad(const JointConfig& j, float tick);
// A Present Load in register units (signed, may be a mean) as the torque the servo applies to
// the joint (N m), through the joint's gear stage.
float load_units_to_joint_torque_nm(const JointConfig& j, float units);
// Present Speed register (bit 10 = clockwise) to joint rate.
float speed_raw_to_joint_rad_s(const JointConfig& j, uint16_t raw);
// Present Load register to a signed fraction of stall, CCW (growing ticks) positive.
float load_raw_to_fraction(uint16_t raw);
// The same in the register's units (0.1 % of stall, 1023 = 100 %), signed.
int16_t load_raw_to_units(uint16_t raw);
// Present Load to an estimate of the torque the servo applies to the joint (N m).
float load_raw_to_joint_torque_nm(const JointConfig& j, uint16_t raw);

}  // namespace uavarm::dxl
