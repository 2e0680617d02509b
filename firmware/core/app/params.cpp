#include "core/app/params.hpp"

#include <cmath>
#include <cstring>

namespace uavarm::app {

using proto::kParamCount;
using proto::kParams;
using proto::NackCode;
using proto::ParamId;
using proto::ParamType;

namespace {

bool is_integer_type(ParamType t) { return t != ParamType::kF32; }

// Storage blob: [u16 count] then count x [u16 id][f32 value], little-endian.
constexpr size_t kBlobBytes = 2 + kParamCount * 6;

void put_u16(uint8_t* p, uint16_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}
uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }

}  // namespace

void ParamTable::set_defaults() {
    for (size_t i = 0; i < kParamCount; ++i) values_[i] = kParams[i].default_value;
    generation_++;
}

float ParamTable::by_id(ParamId id) const {
    const int i = proto::find_param_index(static_cast<uint16_t>(id));
    return i < 0 ? 0.0f : values_[i];
}

bool ParamTable::get(uint16_t id, float& value) const {
    const int i = proto::find_param_index(id);
    if (i < 0) return false;
    value = values_[i];
    return true;
}

NackCode ParamTable::check_value(const proto::ParamInfo& info, float value) {
    if (!std::isfinite(value)) return NackCode::kNotFinite;
    if (value < info.min_value || value > info.max_value) return NackCode::kOverLimit;
    if (is_integer_type(info.type) && std::floor(value) != value) return NackCode::kBadValue;
    const auto pid = static_cast<ParamId>(info.id);
    if ((pid == ParamId::kJ1Direction || pid == ParamId::kJ2Direction) && value == 0.0f)
        return NackCode::kBadValue;
    return kAccepted;
}

NackCode ParamTable::set(uint16_t id, float value) {
    const int i = proto::find_param_index(id);
    if (i < 0) return NackCode::kUnknownParam;
    const NackCode single = check_value(kParams[i], value);
    if (single != kAccepted) return single;
    // A joint's limits must stay ordered whichever end changes.
    const float old = values_[i];
    values_[i] = value;
    if (!(by_id(ParamId::kJ1MinRad) < by_id(ParamId::kJ1MaxRad)) ||
        !(by_id(ParamId::kJ2MinRad) < by_id(ParamId::kJ2MaxRad))) {
        values_[i] = old;
        return NackCode::kOverLimit;
    }
    if (old != value) generation_++;
    return kAccepted;
}

hal::StoreStatus ParamTable::save(hal::ParamStore& store) const {
    uint8_t blob[kBlobBytes];
    put_u16(blob, static_cast<uint16_t>(kParamCount));
    for (size_t i = 0; i < kParamCount; ++i) {
        uint8_t* p = blob + 2 + 6 * i;
        put_u16(p, kParams[i].id);
        std::memcpy(p + 2, &values_[i], 4);  // both targets are little-endian IEEE-754
    }
    return store.save(blob, sizeof(blob));
}

hal::StoreStatus ParamTable::load(hal::ParamStore& store) {
    uint8_t blob[kBlobBytes + 64];
    size_t len = 0;
    const hal::StoreStatus status = store.load(blob, sizeof(blob), len);
    set_defaults();
    defaulted_on_load_ = 0;
    first_defaulted_id_ = 0;
    if (status != hal::StoreStatus::kOk) return status;
    if (len < 2) return hal::StoreStatus::kCorrupt;
    const size_t count = get_u16(blob);
    if (2 + 6 * count > len) return hal::StoreStatus::kCorrupt;
    bool defaulted[kParamCount] = {};
    // 1. Every value on its own; a later entry for the same id replaces an earlier one.
    for (size_t k = 0; k < count && k < 2 * kParamCount; ++k) {
        const uint8_t* p = blob + 2 + 6 * k;
        float v = 0.0f;
        std::memcpy(&v, p + 2, 4);
        const int i = proto::find_param_index(get_u16(p));
        if (i < 0) continue;  // a parameter this firmware does not have
        if (check_value(kParams[i], v) == kAccepted) {
            values_[i] = v;
            defaulted[i] = false;
        } else {
            values_[i] = kParams[i].default_value;
            defaulted[i] = true;
        }
    }
    // 2. The ordered pairs against each other, as stored: one out of order runs on the
    // default pair (a default end against a stored one could still be out of order).
    const ParamId pairs[2][2] = {{ParamId::kJ1MinRad, ParamId::kJ1MaxRad},
                                 {ParamId::kJ2MinRad, ParamId::kJ2MaxRad}};
    for (const auto& pair : pairs) {
        const int lo = proto::find_param_index(static_cast<uint16_t>(pair[0]));
        const int hi = proto::find_param_index(static_cast<uint16_t>(pair[1]));
        if (lo < 0 || hi < 0 || values_[lo] < values_[hi]) continue;
        const int ends[2] = {lo, hi};
        for (const int e : ends) {
            // An end already at its default stays uncounted unless it was stored.
            if (values_[e] != kParams[e].default_value) defaulted[e] = true;
            values_[e] = kParams[e].default_value;
        }
    }
    for (size_t i = 0; i < kParamCount; ++i) {
        if (!defaulted[i]) continue;
        if (defaulted_on_load_ == 0) first_defaulted_id_ = kParams[i].id;
        defaulted_on_load_++;
    }
    generation_++;
    return hal::StoreStatus::kOk;
}

arm::ArmParams ParamTable::arm() const {
    arm::ArmParams p;
    p.l1_m = by_id(ParamId::kL1M);
    p.l2_m = by_id(ParamId::kL2M);
    p.m1_kg = by_id(ParamId::kM1Kg);
    p.m2_kg = by_id(ParamId::kM2Kg);
    p.m3_kg = by_id(ParamId::kM3Kg);
    p.payload_radius_m = by_id(ParamId::kPayloadRadiusM);
    p.link_radius_m = by_id(ParamId::kLinkRadiusM);
    p.base_w_m = by_id(ParamId::kBaseWidthM);
    p.base_d_m = by_id(ParamId::kBaseDepthM);
    p.base_h_m = by_id(ParamId::kBaseHeightM);
    p.joint1 = {by_id(ParamId::kJ1MinRad), by_id(ParamId::kJ1MaxRad)};
    p.joint2 = {by_id(ParamId::kJ2MinRad), by_id(ParamId::kJ2MaxRad)};
    return p;
}

arm::MotionLimits ParamTable::motion_limits() const {
    arm::MotionLimits m;
    m.max_vel_rad_s[0] = by_id(ParamId::kJ1MaxVelRadS);
    m.max_vel_rad_s[1] = by_id(ParamId::kJ2MaxVelRadS);
    m.max_acc_rad_s2[0] = by_id(ParamId::kJ1MaxAccelRadS2);
    m.max_acc_rad_s2[1] = by_id(ParamId::kJ2MaxAccelRadS2);
    return m;  // jerk limits: the planner's defaults
}

JointServoConfig ParamTable::joint(int j) const {
    JointServoConfig c;
    if (j == 0) {
        c.servo_id = static_cast<uint8_t>(by_id(ParamId::kJ1ServoId));
        c.gear_ratio = by_id(ParamId::kJ1GearRatio);
        c.center_rad = by_id(ParamId::kJ1CenterRad);
        c.direction = static_cast<int8_t>(by_id(ParamId::kJ1Direction));
        c.min_rad = by_id(ParamId::kJ1MinRad);
        c.max_rad = by_id(ParamId::kJ1MaxRad);
    } else {
        c.servo_id = static_cast<uint8_t>(by_id(ParamId::kJ2ServoId));
        c.gear_ratio = by_id(ParamId::kJ2GearRatio);
        c.center_rad = by_id(ParamId::kJ2CenterRad);
        c.direction = static_cast<int8_t>(by_id(ParamId::kJ2Direction));
        c.min_rad = by_id(ParamId::kJ2MinRad);
        c.max_rad = by_id(ParamId::kJ2MaxRad);
    }
    return c;
}

arm::Sym3 ParamTable::uav_inertia_b() const {
    arm::Sym3 j;
    j.xx = by_id(ParamId::kUavJxxKgm2);
    j.yy = by_id(ParamId::kUavJyyKgm2);
    j.zz = by_id(ParamId::kUavJzzKgm2);
    return j;
}

proto::WrenchModel ParamTable::wrench_model() const {
    return static_cast<proto::WrenchModel>(static_cast<uint8_t>(by_id(ParamId::kWrenchModel)));
}

proto::FaultPolicy ParamTable::fault_policy() const {
    return static_cast<proto::FaultPolicy>(static_cast<uint8_t>(by_id(ParamId::kFaultPolicy)));
}

proto::BootTorque ParamTable::boot_torque() const {
    return static_cast<proto::BootTorque>(static_cast<uint8_t>(by_id(ParamId::kBootTorque)));
}

uint32_t ParamTable::heartbeat_timeout_us() const {
    return static_cast<uint32_t>(by_id(ParamId::kHeartbeatTimeoutMs)) * 1000u;
}

}  // namespace uavarm::app
