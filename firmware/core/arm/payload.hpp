// The payload over time: the one the arm carries now and the changes scheduled for later (a
// pick-up or release the host commands ahead, PAYLOAD_EVENT), each with its own wrench model,
// so that the wrench at any time and every preview sample use the payload in force then.
//
// Why a schedule rather than a parameter write: a gripper is commanded by the host, so the
// instant the payload changes is known in advance. The preview planned before the pick-up
// then already has the new mass after it, and the measured wrench switches at the same
// instant: nothing jumps against the preview. A parameter write takes effect when it
// arrives, resets the plan and is refused while the arm moves.
//
// The slots hold everything an ArmModel folds in (built by configure() and when a change is
// scheduled: ~3k instructions each on the M3), so a lookup is a comparison of times.
// revision() changes whenever the expected future changes (a change scheduled, the pending
// ones dropped, a payload set now, the arm reconfigured), not when a scheduled change takes
// effect: a preview computed for a revision stays exact across its changes.
#pragma once

#include <cstdint>

#include "core/arm/dynamics.hpp"

namespace uavarm::arm {

class PayloadSchedule {
public:
    static constexpr int kMaxPending = 4;

    struct Slot {
        uint64_t t_us = 0;  // when it takes (took) effect
        float mass_kg = 0.0f;
        float radius_m = 0.0f;
        uint8_t tag = 0;  // the caller's (the event kind)
        ArmModel model;
    };

    // The arm the payload hangs from: every field of arm but m3_kg and payload_radius_m,
    // which stay each slot's own. Rebuilds the models in use; bumps revision().
    void configure(const ArmParams& arm);
    // The payload at every time (boot): no history, nothing pending; bumps revision().
    void reset(float mass_kg, float radius_m);
    // The payload from now_us on (a parameter set, an adopted estimate); pending changes stay.
    void set_now(float mass_kg, float radius_m, uint64_t now_us, uint8_t tag = 0);
    // A change at t_us, after the pending ones at or before t_us; false when kMaxPending are
    // pending (nothing changed).
    bool schedule(uint64_t t_us, float mass_kg, float radius_m, uint8_t tag);
    // Drops every pending change; returns how many there were.
    int cancel_pending();
    // The pending changes due at now_us take effect (each at its own time); returns how many.
    int advance(uint64_t now_us);

    // The model, payload and arm in force at t_us: exact for any time from the change before
    // the latest one that took effect on (a lookup just behind now still finds the payload
    // that was in use then).
    const Slot& at(uint64_t t_us) const;
    const ArmModel& model_at(uint64_t t_us) const { return at(t_us).model; }
    ArmParams params_at(uint64_t t_us) const;

    const Slot& in_use() const { return s_[kCur]; }
    int pending() const { return n_; }
    // In time order, 0 <= i < pending().
    const Slot& pending_at(int i) const { return s_[kFirstPending + i]; }
    uint32_t revision() const { return revision_; }

private:
    // One array (its constructor is a loop, not six blocks of stores): the payload in use
    // before the current one (from the current one's t_us back), the current one, then the
    // pending changes in time order.
    static constexpr int kPrev = 0;
    static constexpr int kCur = 1;
    static constexpr int kFirstPending = 2;

    void build(Slot& s) const;

    ArmParams base_{};
    Slot s_[kFirstPending + kMaxPending];
    int n_ = 0;
    uint32_t revision_ = 0;
};

}  // namespace uavarm::arm
