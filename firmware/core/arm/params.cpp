#include "core/arm/params.hpp"

#include <cmath>

namespace uavarm::arm {

namespace {
bool positive(float v) { return std::isfinite(v) && v > 0.0f; }
bool non_negative(float v) { return std::isfinite(v) && v >= 0.0f; }
bool limits_ok(const JointParams& j) {
    return std::isfinite(j.min_rad) && std::isfinite(j.max_rad) && j.min_rad < j.max_rad;
}
}  // namespace

bool params_valid(const ArmParams& p) {
    return non_negative(p.l1_m) && positive(p.l2_m) && positive(p.m1_kg) && positive(p.m2_kg) &&
           non_negative(p.m3_kg) && non_negative(p.payload_radius_m) &&
           non_negative(p.link_radius_m) && non_negative(p.base_width_m) &&
           non_negative(p.base_depth_m) && non_negative(p.base_height_m) && limits_ok(p.joint1) &&
           limits_ok(p.joint2);
}

}  // namespace uavarm::arm
