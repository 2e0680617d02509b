#include "core/arm/payload.hpp"

namespace uavarm::arm {

void PayloadSchedule::build(Slot& s) const {
    ArmParams p = base_;
    p.m3_kg = s.mass_kg;
    p.payload_radius_m = s.radius_m;
    s.model = arm_model(p);
}

void PayloadSchedule::configure(const ArmParams& arm) {
    base_ = arm;
    for (int i = 0; i < kFirstPending + n_; ++i) build(s_[i]);
    revision_++;
}

void PayloadSchedule::reset(float mass_kg, float radius_m) {
    Slot& cur = s_[kCur];
    cur = Slot{};
    cur.mass_kg = mass_kg;
    cur.radius_m = radius_m;
    build(cur);
    s_[kPrev] = cur;
    n_ = 0;
    revision_++;
}

void PayloadSchedule::set_now(float mass_kg, float radius_m, uint64_t now_us, uint8_t tag) {
    s_[kPrev] = s_[kCur];
    Slot& cur = s_[kCur];
    cur.t_us = now_us;
    cur.mass_kg = mass_kg;
    cur.radius_m = radius_m;
    cur.tag = tag;
    build(cur);
    revision_++;
}

bool PayloadSchedule::schedule(uint64_t t_us, float mass_kg, float radius_m, uint8_t tag) {
    if (n_ >= kMaxPending) return false;
    int at = kFirstPending + n_;
    while (at > kFirstPending && s_[at - 1].t_us > t_us) {  // at most kMaxPending moves
        s_[at] = s_[at - 1];
        --at;
    }
    Slot& s = s_[at];
    s.t_us = t_us;
    s.mass_kg = mass_kg;
    s.radius_m = radius_m;
    s.tag = tag;
    build(s);
    n_++;
    revision_++;
    return true;
}

int PayloadSchedule::cancel_pending() {
    const int dropped = n_;
    n_ = 0;
    if (dropped > 0) revision_++;
    return dropped;
}

int PayloadSchedule::advance(uint64_t now_us) {
    int taken = 0;
    while (taken < n_ && s_[kFirstPending + taken].t_us <= now_us) {  // at most kMaxPending
        s_[kPrev] = s_[kCur];
        s_[kCur] = s_[kFirstPending + taken];
        ++taken;
    }
    for (int i = taken; i < n_; ++i) s_[kFirstPending + i - taken] = s_[kFirstPending + i];
    n_ -= taken;
    return taken;
}

const PayloadSchedule::Slot& PayloadSchedule::at(uint64_t t_us) const {
    if (t_us < s_[kCur].t_us) return s_[kPrev];
    int k = kCur;
    for (int i = kFirstPending; i < kFirstPending + n_ && s_[i].t_us <= t_us; ++i) k = i;
    return s_[k];
}

ArmParams PayloadSchedule::params_at(uint64_t t_us) const {
    const Slot& s = at(t_us);
    ArmParams p = base_;
    p.m3_kg = s.mass_kg;
    p.payload_radius_m = s.radius_m;
    return p;
}

}  // namespace uavarm::arm
