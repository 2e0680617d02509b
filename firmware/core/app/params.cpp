#include "core/app/params.hpp"

#include <cmath>
#include <cstring>

namespace uavarm::app {

using proto::kParamCount;
using proto::kParams;
using proto::NackCode;
using proto::ParamType;
namespace gen = proto::params;

namespace {

bool is_integer_type(ParamType t) { return t != ParamType::kF32; }

// Storage blob: [u16 count] then count x [u16 id][f32 value], little-endian.
constexpr size_t kBlobBytes = 2 + kParamCount * 6;

void put_u16(uint8_t* p, uint16_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}
uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }

// Every ordered pair of the schema (less_than) in order in v.
bool pairs_ordered(const float* v) {
    for (size_t k = 0; k < gen::kOrderedCount; ++k)
        if (!(v[gen::kOrdered[k].lower] < v[gen::kOrdered[k].upper])) return false;
    return true;
}

}  // namespace

void ParamTable::set_defaults() {
    for (size_t i = 0; i < kParamCount; ++i) values_[i] = gen::kDefaults[i];
    generation_++;
}

bool ParamTable::get(uint16_t id, float& value) const {
    const int i = proto::find_param_index(id);
    if (i < 0) return false;
    value = values_[i];
    return true;
}

const proto::ParamInfo& ParamTable::info(size_t index) { return kParams[index]; }

int ParamTable::index_of(uint16_t id) { return proto::find_param_index(id); }

NackCode ParamTable::check_value(size_t index, float value) {
    const proto::ParamInfo& info = kParams[index];
    if (!std::isfinite(value)) return NackCode::kNotFinite;
    if (value < info.min_value || value > info.max_value) return NackCode::kOverLimit;
    if (is_integer_type(info.type) && std::floor(value) != value) return NackCode::kBadValue;
    for (size_t k = 0; k < gen::kNonzeroCount; ++k)
        if (gen::kNonzero[k] == index && value == 0.0f) return NackCode::kBadValue;
    return kAccepted;
}

NackCode ParamTable::set(uint16_t id, float value) {
    const int i = proto::find_param_index(id);
    if (i < 0) return NackCode::kUnknownParam;
    const NackCode single = check_value(static_cast<size_t>(i), value);
    if (single != kAccepted) return single;
    // An ordered pair must stay ordered whichever end changes.
    const float old = values_[i];
    values_[i] = value;
    if (!pairs_ordered(values_)) {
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
        if (check_value(static_cast<size_t>(i), v) == kAccepted) {
            values_[i] = v;
            defaulted[i] = false;
        } else {
            values_[i] = gen::kDefaults[i];
            defaulted[i] = true;
        }
    }
    // 2. The ordered pairs against each other, as stored: one out of order runs on the
    // default pair (a default end against a stored one could still be out of order).
    for (size_t k = 0; k < gen::kOrderedCount; ++k) {
        const size_t ends[2] = {gen::kOrdered[k].lower, gen::kOrdered[k].upper};
        if (values_[ends[0]] < values_[ends[1]]) continue;
        for (const size_t e : ends) {
            // An end already at its default stays uncounted unless it was stored.
            if (values_[e] != gen::kDefaults[e]) defaulted[e] = true;
            values_[e] = gen::kDefaults[e];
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
    gen::load_arm(values_, p);
    return p;
}

arm::MotionLimits ParamTable::motion_limits() const {
    arm::MotionLimits m;
    gen::load_motion(values_, m);
    return m;  // jerk limits: the planner's defaults
}

UavParams ParamTable::uav() const {
    UavParams u;
    gen::load_uav(values_, u);
    return u;
}

AppParams ParamTable::app() const {
    AppParams a;
    gen::load_app(values_, a);
    return a;
}

}  // namespace uavarm::app
