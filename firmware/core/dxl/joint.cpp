#include "core/dxl/joint.hpp"

#include <cmath>

#include "core/dxl/protocol.hpp"

namespace uavarm::dxl {

ConvertResult joint_to_tick(const JointConfig& j, float joint_rad, uint16_t& tick) {
    if (!std::isfinite(joint_rad)) return ConvertResult::kNotFinite;
    if (joint_rad < j.min_rad || joint_rad > j.max_rad) return ConvertResult::kOutOfLimits;
    const float shaft_rad = static_cast<float>(j.direction) * (joint_rad - j.center_rad) *
                            j.gear_ratio;
    const float t = static_cast<float>(xl320::kTickCenter) + shaft_rad / kTickRad;
    // Limits that span the full travel round to half a tick past either end: clamp that,
    // refuse anything further (a limit set wider than the servo can go).
    constexpr float kEdge = 0.501f;  // half a tick plus float rounding
    if (t < -kEdge || t > static_cast<float>(xl320::kTickMax) + kEdge)
        return ConvertResult::kOutOfLimits;
    const long r = std::lround(t);
    tick = static_cast<uint16_t>(r < 0 ? 0 : (r > xl320::kTickMax ? xl320::kTickMax : r));
    return ConvertResult::kOk;
}

float tick_to_joint_rad(const JointConfig& j, uint16_t tick) {
    return mean_tick_to_joint_rad(j, static_cast<float>(tick));
}

float mean_tick_to_joint_rad(const JointConfig& j, float tick) {
    const float shaft_rad = (tick - static_cast<float>(xl320::kTickCenter)) * kTickRad;
    return j.center_rad + static_cast<float>(j.direction) * shaft_rad / j.gear_ratio;
}

namespace {

float signed_magnitude(uint16_t raw) {
    const float m = static_cast<float>(raw & xl320::kMagnitudeMask);
    return (raw & xl320::kDirectionBit) ? -m : m;
}

}  // namespace

float speed_raw_to_joint_rad_s(const JointConfig& j, uint16_t raw) {
    const float shaft = signed_magnitude(raw) * kSpeedUnitRadS;
    return static_cast<float>(j.direction) * shaft / j.gear_ratio;
}

float load_raw_to_fraction(uint16_t raw) { return signed_magnitude(raw) / 1023.0f; }

int16_t load_raw_to_units(uint16_t raw) {
    const int16_t m = static_cast<int16_t>(raw & xl320::kMagnitudeMask);
    return (raw & xl320::kDirectionBit) ? static_cast<int16_t>(-m) : m;
}

float load_units_to_joint_torque_nm(const JointConfig& j, float units) {
    return static_cast<float>(j.direction) * units * (kStallTorqueNm / 1023.0f) * j.gear_ratio;
}

float load_raw_to_joint_torque_nm(const JointConfig& j, uint16_t raw) {
    // The stage multiplies the shaft torque by the gear ratio at the joint.
    return static_cast<float>(j.direction) * load_raw_to_fraction(raw) * kStallTorqueNm *
           j.gear_ratio;
}

}  // namespace uavarm::dxl
