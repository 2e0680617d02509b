// Joint-space trajectory generator with a waypoint queue and a wrench preview.
//
// Profile: minimum-jerk quintics, each segment ending at rest, both joints sharing one duration
// (they start and arrive together). Why quintics rather than trapezoids: position, velocity
// AND acceleration are continuous, also across a replan (a new segment starts from the planned
// position, velocity and acceleration), so the arm's wrench on the UAV (which follows the joint
// acceleration) never jumps; a trapezoid steps the acceleration and so the wrench.
// Duration: the shortest that keeps |velocity|, |acceleration| and |jerk| of each joint within
// its limit (peaks computed exactly, see quintic.hpp; within 2 %), or longer when asked. From
// rest this is closed-form: T = max(1.875 |d| / v_max, sqrt(5.7735 |d| / a_max),
// cbrt(60 |d| / j_max)); from a moving state a short bounded search (secant steps on the
// ratio of peak to limit: at most 1 + 32 + 8 evaluations, typically 3-8). When no single
// segment from a moving state meets the limits (a fast reversal), a deferred move brakes to
// rest first and then goes (two segments).
//
// Use (single-threaded, from the scheduler): configure() and reset() once at boot with the
// measured pose, update(now) each tick, sample(t) for setpoints, WrenchPreview (preview.hpp)
// for WRENCH_PREVIEW. Times are microseconds of hal::Clock. No heap; every loop is bounded.
// Cost on the Cortex-M3 (instructions): sample ~1.9k; one duration evaluation ~22-27k, so
// move_to from rest ~27k (one evaluation) and from a moving state 90-200k (3-8): the
// firmware's tick uses move_to_deferred / stop_deferred and plan_step(), which spread the
// evaluations over ticks (the new segment starts a fixed lead after the command).
#pragma once

#include <cstdint>

#include "core/arm/dynamics.hpp"
#include "core/arm/kinematics.hpp"
#include "core/arm/quintic.hpp"

namespace uavarm::arm {

struct MotionLimits {
    // Speed and acceleration per joint: the schema's [[param]] struct = "motion" (defaults
    // conservative for loaded XL-320s: no-load 114 rpm = 11.9 rad/s at the servo shaft; joint 2
    // turns 3/8 of its servo through the belt stage).
    float max_vel_rad_s[2] = {};
    float max_acc_rad_s2[2] = {};
    // Bounds the rate of change of the acceleration and so of the wrench (a replan from a
    // decelerating state would otherwise flip the acceleration within milliseconds). The
    // planner's own, not parameters.
    float max_jerk_rad_s3[2] = {80.0f, 50.0f};

    // The schema's defaults for the parameters.
    constexpr MotionLimits() { proto::params::load_motion(proto::params::kDefaults, *this); }
};

enum class PlanStatus : uint8_t {
    kOk = 0,
    kNotFinite = 1,     // a target or duration is NaN/inf
    kOutsideLimits = 2, // target outside the joint limits (or no IK branch within them)
    kUnreachable = 3,   // Cartesian target not on the work envelope (see PlanResult::ik)
    kQueueFull = 4,
    kInfeasible = 5,    // no duration satisfies the limits from the current state
    kBadConfig = 6,     // limits or parameters invalid: nothing planned
};

const char* plan_status_name(PlanStatus s);

struct PlanResult {
    PlanStatus status = PlanStatus::kBadConfig;
    IkStatus ik = IkStatus::kOk;  // for Cartesian targets
    float duration_s = 0.0f;      // of the planned segment
    JointAngles target;           // the joint target actually planned
};

class Trajectory {
public:
    static constexpr int kMaxSegments = 8;

    // Parameters and limits; false (old ones kept) when invalid. Call reset() afterwards.
    bool configure(const ArmParams& params, const MotionLimits& limits);
    // Hold still at `pose` from now on; drops every segment.
    void reset(JointAngles pose, uint64_t now_us);

    // Replan now from the planned state at now_us (continuous position, velocity, acceleration)
    // to `target`; drops the queue. min_duration_s = 0: as fast as the limits allow.
    PlanResult move_to(JointAngles target, uint64_t now_us, float min_duration_s = 0.0f);
    // Queue `target` after the last segment (from rest there).
    PlanResult append(JointAngles target, uint64_t now_us, float min_duration_s = 0.0f);
    // Cartesian target in M through IK on the requested branch (kNearest: closest to the
    // pose the move starts from). Refuses unreachable and out-of-limit targets. lead_us > 0
    // (not with append_to_queue): through move_to_deferred with that lead.
    PlanResult move_to_point(Vec3 point_m, IkBranch branch, uint64_t now_us,
                             float min_duration_s = 0.0f, bool append_to_queue = false,
                             uint32_t lead_us = 0);
    // Decelerate to rest within the limits from the planned state at now_us; drops the queue.
    // When the running segment itself comes to rest no later, it is kept (it never overshoots
    // its target). Always stops; status kInfeasible only if the limits could not be met exactly.
    PlanResult stop(uint64_t now_us);

    // Bounded-work forms of move_to() and stop() for the firmware's tick. The target is checked
    // at once (the same statuses); the duration search then runs over later calls of
    // plan_step() (one evaluation from rest, where the first guess is the optimum; 3-8 from a
    // moving state), and the new segment starts at now_us + lead_us from the state the current
    // plan has then, so the current plan runs on until that instant and position, velocity and
    // acceleration stay continuous. A stop of a plan at rest is done at once. A new request
    // replaces a pending one; move_to, append, stop, reset and configure drop it. duration_s of
    // a deferred result is 0 (not known yet).
    PlanResult move_to_deferred(JointAngles target, uint64_t now_us, float min_duration_s,
                                uint32_t lead_us);
    PlanResult stop_deferred(uint64_t now_us, uint32_t lead_us);
    // Runs up to max_evals duration evaluations of a pending plan (~25k instructions each on the
    // M3). The first call at or after its start time finishes the search (more evaluations only
    // when it needed more than the calls before gave it) and puts the plan in place. When no
    // single segment from the moving state meets the limits (a fast reversal), the move brakes
    // to rest first and then goes to the target (two segments). Returns true while a plan is
    // still pending.
    bool plan_step(uint64_t now_us, int max_evals);
    bool planning() const { return pending_.active; }
    // Both joints still: no rate and no acceleration (a sample of a resting plan).
    static bool at_rest(const JointState& s);
    // Outcome of the last deferred plan put in place: kInfeasible when a stop could not meet
    // the limits exactly (it stopped as well as it could).
    PlanStatus last_deferred_status() const { return last_deferred_; }
    // Duration evaluations since configure() (each ~25k instructions on the M3): for tests
    // and budgets.
    uint32_t evaluations() const { return evaluations_; }

    // Moves the plan's time base: everything still to happen after from_us (the running
    // segment, the queue, a pending plan) happens delay_us later, so that sample(from_us +
    // delay_us + x) afterwards is sample(from_us + x) before. For a stall of the caller's
    // loop: the plan goes on from where it was instead of jumping to where the clock says it
    // should be. Bumps revision() (the planned future moved).
    void delay(uint64_t from_us, uint64_t delay_us);

    // Retires finished segments; call every tick.
    void update(uint64_t now_us);

    // Planned joint state at any time (past the end: holding the final pose).
    JointState sample(uint64_t t_us) const;
    // Fills out[0..n) with the exact wrench at t0 + k * step (planned trajectory). Returns n,
    // or 0 when n < 0 or out is null. Computes every sample: for the periodic WRENCH_PREVIEW
    // use WrenchPreview (preview.hpp), which recomputes only the samples that are new.
    int preview(uint64_t t0_us, uint32_t step_us, int n, ArmWrench* out) const;

    bool busy(uint64_t t_us) const;          // a segment is still running or queued at t
    int queued() const { return count_; }    // segments in the queue, the running one included
    uint64_t end_time_us() const;            // when the last segment arrives
    JointAngles final_pose() const;          // where the arm will rest
    // Changes whenever the planned future changes (new plan, stop, reset, configure), not when
    // finished segments retire: a cached preview stays valid while it is unchanged.
    uint32_t revision() const { return revision_; }
    const ArmParams& params() const { return params_; }
    // The wrench model of params() (built by configure(): no division per wrench).
    const ArmModel& model() const { return model_; }
    const MotionLimits& limits() const { return limits_; }

private:
    struct Segment {
        uint64_t t0_us = 0;
        uint64_t t1_us = 0;
        float duration_s = 0.0f;
        float inv_duration = 0.0f;  // 1 / duration_s
        Quintic q[2];
        // Velocity and acceleration polynomials in s with 1/T and 1/T^2 folded in (set when
        // the segment is finished): sample() then needs no constant factors.
        float vel[2][5] = {};
        float acc[2][4] = {};
    };

    // The duration search of plan(), resumable so that the firmware can spread it over ticks.
    struct Search {
        enum Phase : uint8_t { kFirst, kGrow, kTighten, kDone };
        JointState start;
        float goal[2] = {0.0f, 0.0f};
        bool stop = false;
        Phase phase = kFirst;
        int steps = 0;  // evaluations in the current phase
        float t_first = 0.0f;
        float lo = 0.0f;  // infeasible duration and its g = 1 / ratio
        float g_lo = 0.0f;
        float prev = 0.0f;  // the infeasible duration before lo (0: none)
        float g_prev = 0.0f;
        float hi = 0.0f;  // feasible duration, once found
        float g_hi = 0.0f;
        float best_ratio = 0.0f;
        int same_side = 0;
        int rises = 0;  // growing steps in a row whose ratio rose
        bool last_feasible = true;
        bool ok = false;
        Segment best;  // feasible (ok) or least violating
    };
    struct Pending {
        bool active = false;
        bool stop = false;
        bool brake_first = false;  // no single segment fits: brake, then go from rest
        uint64_t start_us = 0;
        JointAngles target;
        float min_duration_s = 0.0f;
        Search search;
    };

    const Segment& seg(int i) const { return segs_[(head_ + i) % kMaxSegments]; }
    void search_begin(Search& s, const JointState& start, JointAngles target, bool stop,
                      float min_duration_s) const;
    // At most max_evals evaluations (returns how many); s.phase == kDone once finished.
    int search_run(Search& s, int max_evals) const;
    // Worst ratio of peak to limit over both joints (<= 1 + slack: feasible); fills sg.
    float evaluate(const Search& s, float dur, Segment& sg) const;
    Segment finish(const Search& s, uint64_t t0_us) const;
    void install_stop(Segment sg, uint64_t t_us);
    JointAngles segment_target(const Segment& s) const;
    PlanStatus check_target(JointAngles target) const;
    // A move's arguments: a finite duration >= 0 (kNotFinite), then check_target.
    PlanStatus check_request(JointAngles target, float min_duration_s) const;
    // Shortest feasible duration >= min_duration_s; stop=true: each joint's end point follows
    // from its start state (clamped into its limits). Returns false when infeasible (out then
    // holds the least-violating duration found).
    bool plan(const JointState& start, JointAngles target, bool stop, float min_duration_s,
              uint64_t t0_us, Segment& out) const;
    void push(const Segment& s);

    ArmParams params_{};
    ArmModel model_ = arm_model(ArmParams{});
    MotionLimits limits_{};
    Segment segs_[kMaxSegments];
    int head_ = 0;
    int count_ = 0;
    JointAngles rest_pose_{};  // pose when no segment remains
    uint32_t revision_ = 0;
    float inv_vel_[2] = {1.0f / 3.0f, 1.0f / 1.5f};  // 1 / limits_ (set by configure)
    float inv_acc_[2] = {1.0f / 6.0f, 1.0f / 4.0f};
    float inv_jerk_[2] = {1.0f / 80.0f, 1.0f / 50.0f};
    Pending pending_;
    PlanStatus last_deferred_ = PlanStatus::kOk;
    mutable uint32_t evaluations_ = 0;
};

}  // namespace uavarm::arm
