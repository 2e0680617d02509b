// The parameter table: single values checked on SET_PARAM, stored records loaded as a whole
// (values first, then the pairs that must stay ordered), and every stored value the firmware
// refuses replaced by its default and reported (PARAMS_DEFAULTED), never dropped silently.
#include <cmath>
#include <cstring>

#include "app/app_rig.hpp"
#include "core/app/params.hpp"
#include "testing.hpp"

using uavarm::app::kAccepted;
using uavarm::app::ParamTable;
using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
using uavarm::testapp::RamParamStore;
namespace proto = uavarm::proto;
using proto::ParamId;

namespace {

uint16_t pid(ParamId id) { return static_cast<uint16_t>(id); }

float default_of(ParamId id) {
    return proto::kParams[proto::find_param_index(pid(id))].default_value;
}

// A stored record as ParamTable::save writes it: [u16 count] then [u16 id][f32 value] each.
struct Record {
    uint8_t blob[2 + 6 * 64] = {};
    size_t n = 0;
    void add(uint16_t id, float value) {
        uint8_t* p = blob + 2 + 6 * n;
        p[0] = static_cast<uint8_t>(id);
        p[1] = static_cast<uint8_t>(id >> 8);
        std::memcpy(p + 2, &value, 4);
        ++n;
        blob[0] = static_cast<uint8_t>(n);
        blob[1] = static_cast<uint8_t>(n >> 8);
    }
    void store_in(RamParamStore& store) const { store.save(blob, 2 + 6 * n); }
};

}  // namespace

TEST_CASE("params: a joint's limits saved beyond the default partner load back as saved") {
    // j2 moved up as a whole: the new minimum 4.5 is above the default maximum 4.12, so it
    // can only be set after the maximum, and a load must not check it against the default.
    ParamTable t;
    REQUIRE(t.set(pid(ParamId::kJ2MaxRad), 5.0f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kJ2MinRad), 4.5f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kJ1MinRad), -3.0f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kJ1MaxRad), -2.8f) == kAccepted);  // below the default minimum
    RamParamStore store;
    REQUIRE(t.save(store) == uavarm::hal::StoreStatus::kOk);
    ParamTable u;
    CHECK(u.load(store) == uavarm::hal::StoreStatus::kOk);
    CHECK_EQ(u.arm().joint2.min_rad, 4.5f);
    CHECK_EQ(u.arm().joint2.max_rad, 5.0f);
    CHECK_EQ(u.arm().joint1.min_rad, -3.0f);
    CHECK_EQ(u.arm().joint1.max_rad, -2.8f);
    CHECK_EQ(u.defaulted_on_load(), 0u);
}

TEST_CASE("params: refused values in a valid record become defaults and are counted") {
    Record r;
    r.add(pid(ParamId::kM3Kg), std::nanf(""));          // not finite
    r.add(pid(ParamId::kL1M), 9.0f);                     // above its maximum 0.5
    r.add(pid(ParamId::kJ1ServoId), 1.5f);               // not a whole number
    r.add(pid(ParamId::kJ2Direction), 0.0f);             // a direction of 0
    r.add(pid(ParamId::kM2Kg), 0.07f);                   // fine
    r.add(0x7777, 1.0f);                                 // unknown id: ignored, not counted
    RamParamStore store;
    r.store_in(store);
    ParamTable t;
    CHECK(t.load(store) == uavarm::hal::StoreStatus::kOk);
    CHECK_EQ(t.defaulted_on_load(), 4u);
    CHECK_EQ(t.first_defaulted_id(), pid(ParamId::kL1M));  // the first in table order
    CHECK_EQ(t.arm().m3_kg, default_of(ParamId::kM3Kg));
    CHECK_EQ(t.arm().l1_m, default_of(ParamId::kL1M));
    CHECK_EQ(t.arm().joint1.servo_id, default_of(ParamId::kJ1ServoId));
    CHECK_EQ(t.arm().joint2.direction, default_of(ParamId::kJ2Direction));
    CHECK_EQ(t.arm().m2_kg, 0.07f);
}

TEST_CASE("params: a stored pair out of order falls back to its default pair, both counted") {
    Record r;
    r.add(pid(ParamId::kJ1MinRad), 1.0f);
    r.add(pid(ParamId::kJ1MaxRad), 0.5f);  // each within range, but min >= max
    r.add(pid(ParamId::kJ2MaxRad), 2.0f);  // below the default j2 minimum, no stored minimum
    RamParamStore store;
    r.store_in(store);
    ParamTable t;
    CHECK(t.load(store) == uavarm::hal::StoreStatus::kOk);
    CHECK_EQ(t.arm().joint1.min_rad, default_of(ParamId::kJ1MinRad));
    CHECK_EQ(t.arm().joint1.max_rad, default_of(ParamId::kJ1MaxRad));
    CHECK_EQ(t.arm().joint2.min_rad, default_of(ParamId::kJ2MinRad));
    CHECK_EQ(t.arm().joint2.max_rad, default_of(ParamId::kJ2MaxRad));
    CHECK_EQ(t.defaulted_on_load(), 3u);  // j1 min and max, j2 max (its min was not stored)
    CHECK_EQ(t.first_defaulted_id(), pid(ParamId::kJ1MinRad));
    // A clean load afterwards clears the count.
    ParamTable clean;
    RamParamStore good;
    REQUIRE(clean.save(good) == uavarm::hal::StoreStatus::kOk);
    CHECK(t.load(good) == uavarm::hal::StoreStatus::kOk);
    CHECK_EQ(t.defaulted_on_load(), 0u);
}

TEST_CASE("params: entries a record does not have take their defaults without a report") {
    // A record saved by a firmware with fewer parameters: what it lacks was never stored.
    Record r;
    r.add(pid(ParamId::kM3Kg), 0.2f);
    RamParamStore store;
    r.store_in(store);
    ParamTable t;
    CHECK(t.load(store) == uavarm::hal::StoreStatus::kOk);
    CHECK_EQ(t.arm().m3_kg, 0.2f);
    CHECK_EQ(t.defaulted_on_load(), 0u);
}

TEST_CASE("app: stored values refused at boot raise PARAMS_DEFAULTED, shown in STATUS") {
    AppRig& rig = fresh_rig(false);
    Record r;
    r.add(pid(ParamId::kM3Kg), std::nanf(""));
    r.add(pid(ParamId::kJ2MinRad), 3.0f);  // around the servos' pi: no limit fault
    r.store_in(rig.board.store);
    rig.begin();
    CHECK((rig.app.faults_latched() & proto::FaultBit::kParamsDefaulted) != 0);
    CHECK_NEAR(rig.app.params().arm().m3_kg, default_of(ParamId::kM3Kg), 1e-6);
    CHECK_EQ(rig.app.params().arm().joint2.min_rad, 3.0f);
    rig.run_for(400000);
    CHECK(rig.view.statuses > 0);
    CHECK((rig.view.last_status.fault_bits & proto::FaultBit::kParamsDefaulted) != 0);
    CHECK((rig.view.last_status.fault_latched & proto::FaultBit::kParamsDefaulted) != 0);
    // Not severe: the arm still boots to IDLE and takes commands.
    CHECK(rig.app.mode() != proto::Mode::kFault);
}

TEST_CASE("app: a clean stored record boots without PARAMS_DEFAULTED; LOAD of a bad one raises it") {
    AppRig& rig = fresh_rig(false);
    Record good;
    good.add(pid(ParamId::kM3Kg), 0.3f);
    good.store_in(rig.board.store);
    rig.begin();
    CHECK((rig.app.faults_latched() & proto::FaultBit::kParamsDefaulted) == 0);
    CHECK_NEAR(rig.app.params().arm().m3_kg, 0.3f, 1e-6);
    rig.run_for(100000);
    rig.open_session();
    rig.torque_off();  // LOAD is refused with torque on
    Record bad;
    bad.add(pid(ParamId::kM3Kg), 99.0f);
    bad.store_in(rig.board.store);
    proto::ParamsStore load;
    load.action = proto::ParamStoreAction::kLoad;
    const uint16_t s = rig.send(load);
    rig.run_for(5000);
    CHECK(rig.view.last_ack.ack_seq == s);  // loaded, with a default in place of the bad value
    CHECK((rig.app.faults_latched() & proto::FaultBit::kParamsDefaulted) != 0);
    CHECK_NEAR(rig.app.params().arm().m3_kg, default_of(ParamId::kM3Kg), 1e-6);
}

TEST_CASE("params: the structs start from the schema's defaults, loaded by the generated mapping") {
    namespace gen = proto::params;
    const uavarm::arm::ArmParams arm;
    CHECK_EQ(arm.l1_m, default_of(ParamId::kL1M));
    CHECK_EQ(arm.payload_radius_m, default_of(ParamId::kPayloadRadiusM));
    CHECK_EQ(arm.base_height_m, default_of(ParamId::kBaseHeightM));
    CHECK_EQ(arm.joint2.gear_ratio, default_of(ParamId::kJ2GearRatio));
    CHECK_EQ(arm.joint2.servo_id, 2);
    CHECK_EQ(arm.joint1.min_rad, gen::kDefaults[gen::kJ1MinRadIndex]);
    const uavarm::arm::MotionLimits motion;
    CHECK_EQ(motion.max_vel_rad_s[1], default_of(ParamId::kJ2MaxVelRadS));
    CHECK_EQ(uavarm::app::UavParams().inertia_kgm2.zz, default_of(ParamId::kUavJzzKgm2));
    const uavarm::app::AppParams app;
    CHECK_EQ(app.heartbeat_timeout_ms, 250);
    CHECK(app.boot_torque == proto::BootTorque::kHold);
    for (size_t i = 0; i < proto::kParamCount; ++i)
        CHECK_EQ(gen::kDefaults[i], proto::kParams[i].default_value);
    // A value set lands in its destination, typed.
    ParamTable t;
    REQUIRE(t.set(pid(ParamId::kM3Kg), 0.3f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kUavJyyKgm2), 0.07f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kJ2MaxAccelRadS2), 5.0f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kJ1Direction), -1.0f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kFaultPolicy), 1.0f) == kAccepted);
    REQUIRE(t.set(pid(ParamId::kPreviewSamples), 40.0f) == kAccepted);
    CHECK_EQ(t.arm().m3_kg, 0.3f);
    CHECK_EQ(t.uav().inertia_kgm2.yy, 0.07f);
    CHECK_EQ(t.motion_limits().max_acc_rad_s2[1], 5.0f);
    CHECK_EQ(t.arm().joint1.direction, -1);
    CHECK(t.app().fault_policy == proto::FaultPolicy::kTorqueOff);
    CHECK_EQ(t.app().preview_samples, 40);
    // The schema's checks: nonzero, less_than.
    CHECK(t.set(pid(ParamId::kJ2Direction), 0.0f) == proto::NackCode::kBadValue);
    CHECK(t.set(pid(ParamId::kJ1MinRad), 2.7f) == proto::NackCode::kOverLimit);  // >= max
    CHECK(t.set(pid(ParamId::kJ1MaxRad), -2.7f) == proto::NackCode::kOverLimit);  // <= min
}

TEST_CASE("app: SET_PARAM follows each parameter's policy (torque_off_only: WRONG_MODE)") {
    AppRig& rig = fresh_rig();
    rig.run_for(100000);
    rig.open_session();
    rig.torque_on();
    for (size_t i = 0; i < proto::kParamCount; ++i) {
        proto::SetParam sp;
        sp.param_id = proto::kParams[i].id;
        sp.value = proto::kParams[i].default_value;  // its own value: harmless if accepted
        const uint16_t s = rig.send(sp);
        rig.run_for(3000);
        if (proto::kParams[i].policy == proto::ParamPolicy::kTorqueOffOnly) {
            CHECK(rig.view.last_nack.nack_seq == s);
            CHECK(rig.view.last_nack.code == proto::NackCode::kWrongMode);
            CHECK_EQ(rig.view.last_nack.detail, sp.param_id);
        } else {
            CHECK(rig.view.last_ack.ack_seq == s);
        }
    }
}
