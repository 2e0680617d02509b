// The firmware's parameter table: values of the schema's [[param]] list (generated
// proto::kParams), validated on every change, persisted through the ParamStore seam, and
// turned into the structs the modules use.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/arm/params.hpp"
#include "core/arm/trajectory.hpp"
#include "hal/param_store.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

// The schema's NackCode has no zero: 0 means "accepted" (an ACK), as in proto::CommandOutcome.
constexpr proto::NackCode kAccepted = static_cast<proto::NackCode>(0);

// How a joint's angle maps to its servo (see uavarm/config.py JointParams).
struct JointServoConfig {
    uint8_t servo_id = 1;
    float gear_ratio = 1.0f;  // servo shaft angle per joint angle
    float center_rad = 0.0f;  // joint angle at servo tick 512
    int8_t direction = 1;
    float min_rad = 0.0f;
    float max_rad = 0.0f;
};

class ParamTable {
public:
    ParamTable() { set_defaults(); }

    void set_defaults();
    // Validates and sets one parameter (range, integer types, enums, non-zero direction,
    // and min < max for each joint). kAccepted on success, else why not.
    proto::NackCode set(uint16_t id, float value);
    // Value of a parameter; false for an unknown id.
    bool get(uint16_t id, float& value) const;
    float value_at(size_t index) const { return values_[index]; }

    hal::StoreStatus save(hal::ParamStore& store) const;
    // Loads a stored record as a whole: every value is checked on its own (range, finite,
    // whole numbers, direction), then the pairs that must stay ordered (each joint's min <
    // max) against each other, so a pair moved beyond its default partner loads as saved.
    // A refused value, and both ends of a pair out of order, run on their defaults and are
    // counted in defaulted_on_load(); entries the record does not have take their defaults
    // uncounted (never stored), unknown ids are ignored. The status says whether the store
    // was empty, corrupt or good.
    hal::StoreStatus load(hal::ParamStore& store);
    // Parameters the last load() put back to their defaults because the stored value was
    // refused, and the id of the first of them in table order (0 when none).
    uint32_t defaulted_on_load() const { return defaulted_on_load_; }
    uint16_t first_defaulted_id() const { return first_defaulted_id_; }

    arm::ArmParams arm() const;
    arm::MotionLimits motion_limits() const;
    JointServoConfig joint(int j) const;
    float uav_mass_kg() const { return by_id(proto::ParamId::kUavMassKg); }
    arm::Sym3 uav_inertia_b() const;
    proto::WrenchModel wrench_model() const;
    proto::FaultPolicy fault_policy() const;
    proto::BootTorque boot_torque() const;
    uint32_t heartbeat_timeout_us() const;
    // Telemetry rates in Hz (0 = off).
    uint32_t joint_state_hz() const { return whole(proto::ParamId::kJointStateHz); }
    uint32_t wrench_hz() const { return whole(proto::ParamId::kWrenchHz); }
    uint32_t preview_hz() const { return whole(proto::ParamId::kPreviewHz); }
    uint32_t status_hz() const { return whole(proto::ParamId::kStatusHz); }
    // Samples per preview window (not clamped to the preview's capacity) and the time
    // between two samples.
    uint32_t preview_samples() const { return whole(proto::ParamId::kPreviewSamples); }
    uint32_t preview_dt_us() const { return whole(proto::ParamId::kPreviewDtMs) * 1000u; }
    // LOG lines allowed per second (0 = LOG off).
    uint32_t log_max_per_s() const { return whole(proto::ParamId::kLogMaxPerS); }

    // Bumps whenever a value changes, so modules reconfigure only when needed.
    uint32_t generation() const { return generation_; }

private:
    // The checks of one value on its own: kAccepted, or why not.
    static proto::NackCode check_value(const proto::ParamInfo& info, float value);
    float by_id(proto::ParamId id) const;
    // An integer-typed parameter as stored (the table validates it as a whole number).
    uint32_t whole(proto::ParamId id) const { return static_cast<uint32_t>(by_id(id)); }
    float values_[proto::kParamCount] = {};
    uint32_t generation_ = 0;
    uint32_t defaulted_on_load_ = 0;
    uint16_t first_defaulted_id_ = 0;
};

}  // namespace uavarm::app
