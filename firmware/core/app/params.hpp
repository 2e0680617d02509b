// The firmware's parameter table: values of the schema's [[param]] list (generated
// proto::kParams), validated on every change, persisted through the ParamStore seam, and
// loaded into the structs the modules use (generated proto::params::load_*).
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/arm/dynamics.hpp"
#include "core/arm/params.hpp"
#include "core/arm/trajectory.hpp"
#include "hal/param_store.hpp"
#include "uavarm_params.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

// The schema's NackCode has no zero: 0 means "accepted" (an ACK), as in proto::CommandOutcome.
constexpr proto::NackCode kAccepted = static_cast<proto::NackCode>(0);

// The firmware's model of the UAV: the schema's [[param]] struct = "uav".
struct UavParams {
    float mass_kg = 0.0f;     // without the arm, for the combined centre of mass and inertia
    arm::Sym3 inertia_kgm2{};  // about its centre of mass, B axes (diagonal)

    // The schema's defaults.
    constexpr UavParams() { proto::params::load_uav(proto::params::kDefaults, *this); }
};

// Rates, timeouts and policies: the schema's [[param]] struct = "app".
struct AppParams {
    proto::WrenchModel wrench_model = proto::WrenchModel::kExact;
    uint16_t joint_state_hz = 0;  // telemetry rates, 0 = off
    uint16_t wrench_hz = 0;
    uint16_t preview_hz = 0;      // whole previews per second
    uint16_t preview_samples = 0; // per preview (not clamped to the preview's capacity)
    uint16_t preview_dt_ms = 0;   // between two preview samples
    uint16_t status_hz = 0;
    uint16_t log_max_per_s = 0;   // LOG lines allowed per second (0 = LOG off)
    uint16_t payload_hz = 0;      // PAYLOAD telemetry rate, 0 = off
    uint16_t heartbeat_timeout_ms = 0;
    proto::FaultPolicy fault_policy = proto::FaultPolicy::kHold;
    proto::BootTorque boot_torque = proto::BootTorque::kHold;
    proto::PayloadSource payload_source = proto::PayloadSource::kConfigured;

    // The schema's defaults.
    constexpr AppParams() { proto::params::load_app(proto::params::kDefaults, *this); }
};

// The parameter table: one f32 per [[param]] of the schema, in kParams order. What each
// value means, where it goes (arm(), motion_limits(), uav(), app()), its limits and its
// checks are generated from the schema (uavarm_params.hpp); nothing here names a parameter.
class ParamTable {
public:
    ParamTable() { set_defaults(); }

    void set_defaults();
    // Validates and sets one parameter (range, integer types, enums, the schema's nonzero and
    // less_than). kAccepted on success, else why not.
    proto::NackCode set(uint16_t id, float value);
    // Value of a parameter; false for an unknown id.
    bool get(uint16_t id, float& value) const;
    float value_at(size_t index) const { return values_[index]; }
    // The schema's entry of a parameter (id, policy, limits): the one copy of proto::kParams
    // is params.cpp's (a translation unit that indexes the constexpr table gets its own, 1 KB).
    static const proto::ParamInfo& info(size_t index);
    // proto::find_param_index, out of line for the same reason.
    static int index_of(uint16_t id);

    hal::StoreStatus save(hal::ParamStore& store) const;
    // Loads a stored record as a whole: every value is checked on its own (range, finite,
    // whole numbers, nonzero), then the pairs that must stay ordered (less_than) against
    // each other, so a pair moved beyond its default partner loads as saved. A refused
    // value, and both ends of a pair out of order, run on their defaults and are counted in
    // defaulted_on_load(); entries the record does not have take their defaults uncounted
    // (never stored), unknown ids are ignored. The status says whether the store was empty,
    // corrupt or good.
    hal::StoreStatus load(hal::ParamStore& store);
    // Parameters the last load() put back to their defaults because the stored value was
    // refused, and the id of the first of them in table order (0 when none).
    uint32_t defaulted_on_load() const { return defaulted_on_load_; }
    uint16_t first_defaulted_id() const { return first_defaulted_id_; }

    // The values in their destinations (generated loaders).
    arm::ArmParams arm() const;
    arm::MotionLimits motion_limits() const;
    UavParams uav() const;
    AppParams app() const;

    // Bumps whenever a value changes, so modules reconfigure only when needed.
    uint32_t generation() const { return generation_; }

private:
    // The checks of one value on its own: kAccepted, or why not.
    static proto::NackCode check_value(size_t index, float value);
    float values_[proto::kParamCount] = {};
    uint32_t generation_ = 0;
    uint32_t defaulted_on_load_ = 0;
    uint16_t first_defaulted_id_ = 0;
};

}  // namespace uavarm::app
