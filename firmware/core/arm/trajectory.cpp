#include "core/arm/trajectory.hpp"

#include <cmath>

namespace uavarm::arm {

namespace {

constexpr float kMinDurationS = 1.0e-3f;
constexpr float kSlack = 1.0e-4f;  // relative: float rounding of the peaks
constexpr int kGrowSteps = 32;    // each x1.05 .. x4
constexpr int kRefineSteps = 8;   // refinement cap; it stops once within 2 % of the shortest

bool finite(float v) { return std::isfinite(v); }

uint64_t to_us(float seconds) { return static_cast<uint64_t>(seconds * 1.0e6f + 0.5f); }

JointState rest_state(JointAngles pose) {
    JointState s;
    s.theta_rad[0] = pose.theta1_rad;
    s.theta_rad[1] = pose.theta2_rad;
    return s;
}

}  // namespace

const char* plan_status_name(PlanStatus s) {
    switch (s) {
        case PlanStatus::kOk: return "ok";
        case PlanStatus::kNotFinite: return "not_finite";
        case PlanStatus::kOutsideLimits: return "outside_limits";
        case PlanStatus::kUnreachable: return "unreachable";
        case PlanStatus::kQueueFull: return "queue_full";
        case PlanStatus::kInfeasible: return "infeasible";
        case PlanStatus::kBadConfig: return "bad_config";
    }
    return "unknown";
}

bool Trajectory::configure(const ArmParams& params, const MotionLimits& limits) {
    if (!params_valid(params)) return false;
    for (int j = 0; j < 2; ++j) {
        if (!(finite(limits.max_vel_rad_s[j]) && limits.max_vel_rad_s[j] > 0.0f)) return false;
        if (!(finite(limits.max_acc_rad_s2[j]) && limits.max_acc_rad_s2[j] > 0.0f)) return false;
        if (!(finite(limits.max_jerk_rad_s3[j]) && limits.max_jerk_rad_s3[j] > 0.0f)) return false;
    }
    params_ = params;
    model_ = arm_model(params);
    limits_ = limits;
    for (int j = 0; j < 2; ++j) {
        inv_vel_[j] = 1.0f / limits.max_vel_rad_s[j];
        inv_acc_[j] = 1.0f / limits.max_acc_rad_s2[j];
        inv_jerk_[j] = 1.0f / limits.max_jerk_rad_s3[j];
    }
    pending_.active = false;
    ++revision_;
    return true;
}

void Trajectory::reset(JointAngles pose, uint64_t now_us) {
    (void)now_us;
    pending_.active = false;
    head_ = 0;
    count_ = 0;
    rest_pose_ = pose;
    ++revision_;
}

JointAngles Trajectory::segment_target(const Segment& s) const {
    JointAngles out;
    float* dst[2] = {&out.theta1_rad, &out.theta2_rad};
    for (int j = 0; j < 2; ++j) *dst[j] = quintic_eval(s.q[j], 1.0f, s.inv_duration).pos;
    return out;
}

PlanStatus Trajectory::check_request(JointAngles target, float min_duration_s) const {
    if (!finite(min_duration_s) || min_duration_s < 0.0f) return PlanStatus::kNotFinite;
    return check_target(target);
}

PlanStatus Trajectory::check_target(JointAngles target) const {
    if (!finite(target.theta1_rad) || !finite(target.theta2_rad)) return PlanStatus::kNotFinite;
    if (!within_limits(params_, target)) return PlanStatus::kOutsideLimits;
    return PlanStatus::kOk;
}

void Trajectory::search_begin(Search& s, const JointState& start, JointAngles target, bool stop,
                              float min_duration_s) const {
    s = Search{};
    s.start = start;
    s.goal[0] = target.theta1_rad;
    s.goal[1] = target.theta2_rad;
    s.stop = stop;
    // Starting guess: the rest-to-rest optimum for the distance, or the time to brake.
    float t = min_duration_s > kMinDurationS ? min_duration_s : kMinDurationS;
    for (int j = 0; j < 2; ++j) {
        const float vmax = limits_.max_vel_rad_s[j];
        const float amax = limits_.max_acc_rad_s2[j];
        const float d = stop ? 0.0f : std::fabs(s.goal[j] - start.theta_rad[j]);
        const float t_vel = 1.875f * d / vmax;
        const float t_acc = std::sqrt(5.7735027f * d / amax);
        const float t_jerk = std::cbrt(60.0f * d / limits_.max_jerk_rad_s3[j]);
        const float t_brake = 1.5f * std::fabs(start.dtheta_rad_s[j]) / amax;
        if (t_vel > t) t = t_vel;
        if (t_acc > t) t = t_acc;
        if (t_jerk > t) t = t_jerk;
        if (t_brake > t) t = t_brake;
    }
    s.t_first = t;
}

float Trajectory::evaluate(const Search& s, float dur, Segment& sg) const {
    const JointParams* lims[2] = {&params_.joint1, &params_.joint2};
    ++evaluations_;
    float worst = 0.0f;
    sg.duration_s = dur;
    const float inv_t = 1.0f / dur;
    const float inv_t2 = inv_t * inv_t;
    const float inv_t3 = inv_t2 * inv_t;
    for (int j = 0; j < 2; ++j) {
        const float p0 = s.start.theta_rad[j];
        const float v0 = s.start.dtheta_rad_s[j];
        const float a0 = s.start.ddtheta_rad_s2[j];
        float pf = s.goal[j];
        if (s.stop) {
            // End point that makes the profile a quartic (b5 = 0): a monotone braking.
            pf = p0 + v0 * dur * 0.5f + a0 * dur * dur * (1.0f / 12.0f);
            if (pf < lims[j]->min_rad) pf = lims[j]->min_rad;
            if (pf > lims[j]->max_rad) pf = lims[j]->max_rad;
        }
        sg.q[j] = quintic_to_rest(p0, v0, a0, pf, dur);
        const QuinticPeaks pk = quintic_peaks(sg.q[j]);
        const float rv = pk.vel * inv_t * inv_vel_[j];
        const float ra = pk.acc * inv_t2 * inv_acc_[j];
        const float rj = pk.jerk * inv_t3 * inv_jerk_[j];
        if (rv > worst) worst = rv;
        if (ra > worst) worst = ra;
        if (rj > worst) worst = rj;
    }
    return worst;
}

int Trajectory::search_run(Search& s, int max_evals) const {
    // g = 1 / ratio grows with the duration (peaks scale as 1/T for the velocity to 1/T^3 for
    // the jerk, flatter from a moving start) and crosses 1 at the shortest feasible duration.
    // Growing: secant steps on g through the last two infeasible durations, aimed kAim past the
    // crossing (the first step by sqrt(ratio)). Tightening the bracket (lo, hi] until hi is
    // within 2 % of lo: the secant estimate, aimed just above the crossing; once that is within
    // 2 % below hi, the probe hi / 1.0199 closes the bracket when infeasible. Two probes on the
    // same side in a row fall back to the midpoint (no stagnation). Typically 3-6 evaluations
    // from a moving start where growing by sqrt(ratio) and bisecting took 6-9.
    constexpr float kAim = 1.005f;
    Segment sg;
    int evals = 0;
    for (; evals < max_evals && s.phase != Search::kDone; ++evals) {
        if (s.phase == Search::kFirst) {
            s.best_ratio = evaluate(s, s.t_first, s.best);
            s.ok = s.best_ratio <= 1.0f + kSlack;
            s.lo = s.t_first;
            s.g_lo = 1.0f / s.best_ratio;
            s.phase = s.ok ? Search::kDone : Search::kGrow;
            continue;
        }
        if (s.phase == Search::kGrow) {
            if (s.steps >= kGrowSteps) {
                s.phase = Search::kDone;  // infeasible: best holds the least violating
                break;  // (no evaluation)
            }
            ++s.steps;
            float grow = std::sqrt(1.0f / s.g_lo) * 1.02f;
            if (s.prev > 0.0f && s.g_lo > s.g_prev)
                grow = (s.lo + (1.0f - s.g_lo) * (s.lo - s.prev) / (s.g_lo - s.g_prev)) * kAim / s.lo;
            grow = grow < 1.05f ? 1.05f : (grow > 4.0f ? 4.0f : grow);  // keeps odd starts moving
            const float cand = s.lo * grow;
            const float r = evaluate(s, cand, sg);
            if (r < s.best_ratio) {
                s.best_ratio = r;
                s.best = sg;
            }
            if (r <= 1.0f + kSlack) {
                s.ok = true;
                s.best = sg;
                s.hi = cand;
                s.g_hi = 1.0f / r;
                s.phase = Search::kTighten;
                s.steps = 0;
            } else {
                // A ratio that rises twice in a row with the duration has passed its minimum
                // (a fast reversal: from there a longer quintic only overshoots more): no
                // duration of this family is feasible, and the least violating one is behind.
                s.rises = r > 1.0f / s.g_lo ? s.rises + 1 : 0;
                if (s.rises >= 2) s.phase = Search::kDone;
                s.prev = s.lo;
                s.g_prev = s.g_lo;
                s.lo = cand;
                s.g_lo = 1.0f / r;
            }
            continue;
        }
        // kTighten
        if (s.steps >= kRefineSteps || s.hi <= 1.02f * s.lo) {
            s.phase = Search::kDone;
            break;  // (no evaluation)
        }
        const float est = s.lo + (1.0f - s.g_lo) * (s.hi - s.lo) / (s.g_hi - s.g_lo);
        float cand = est * kAim >= s.hi * (1.0f / 1.02f) ? s.hi * (1.0f / 1.0199f) : est * kAim;
        if (s.same_side >= 2) cand = 0.5f * (s.lo + s.hi);
        const float edge = 0.02f * (s.hi - s.lo);
        if (cand < s.lo + edge) cand = s.lo + edge;
        if (cand > s.hi - edge) cand = s.hi - edge;
        const float r = evaluate(s, cand, sg);
        const bool feasible = r <= 1.0f + kSlack;
        s.same_side = (s.steps > 0 && feasible == s.last_feasible) ? s.same_side + 1 : 1;
        s.last_feasible = feasible;
        ++s.steps;
        if (feasible) {
            s.hi = cand;
            s.g_hi = 1.0f / r;
            s.best = sg;
        } else {
            s.lo = cand;
            s.g_lo = 1.0f / r;
        }
    }
    // The closing checks above run without an evaluation: finish them even at the budget.
    if (s.phase == Search::kTighten && (s.steps >= kRefineSteps || s.hi <= 1.02f * s.lo))
        s.phase = Search::kDone;
    if (s.phase == Search::kGrow && s.steps >= kGrowSteps) s.phase = Search::kDone;
    return evals;
}

Trajectory::Segment Trajectory::finish(const Search& s, uint64_t t0_us) const {
    Segment out = s.best;
    out.inv_duration = 1.0f / out.duration_s;
    out.t0_us = t0_us;
    out.t1_us = t0_us + to_us(out.duration_s);
    const float k1 = out.inv_duration;
    const float k2 = k1 * k1;
    for (int j = 0; j < 2; ++j) {
        const float* b = out.q[j].b;
        out.vel[j][0] = b[0] * k1;
        out.vel[j][1] = 2.0f * b[1] * k1;
        out.vel[j][2] = 3.0f * b[2] * k1;
        out.vel[j][3] = 4.0f * b[3] * k1;
        out.vel[j][4] = 5.0f * b[4] * k1;
        out.acc[j][0] = 2.0f * b[1] * k2;
        out.acc[j][1] = 6.0f * b[2] * k2;
        out.acc[j][2] = 12.0f * b[3] * k2;
        out.acc[j][3] = 20.0f * b[4] * k2;
    }
    return out;
}

bool Trajectory::plan(const JointState& start, JointAngles target, bool stop,
                      float min_duration_s, uint64_t t0_us, Segment& out) const {
    Search s;
    search_begin(s, start, target, stop, min_duration_s);
    // Bounded by the phases: at most 1 + kGrowSteps + kRefineSteps evaluations.
    (void)search_run(s, 1 + kGrowSteps + kRefineSteps);
    out = finish(s, t0_us);
    return s.ok;
}

void Trajectory::push(const Segment& s) {
    segs_[(head_ + count_) % kMaxSegments] = s;
    ++count_;
    ++revision_;
}

PlanResult Trajectory::move_to(JointAngles target, uint64_t now_us, float min_duration_s) {
    PlanResult r;
    r.target = target;
    r.status = check_request(target, min_duration_s);
    if (r.status != PlanStatus::kOk) return r;
    Segment sg;
    if (!plan(sample(now_us), target, false, min_duration_s, now_us, sg)) {
        r.status = PlanStatus::kInfeasible;  // nothing changed
        return r;
    }
    pending_.active = false;
    head_ = 0;
    count_ = 0;
    push(sg);
    r.duration_s = sg.duration_s;
    return r;
}

PlanResult Trajectory::append(JointAngles target, uint64_t now_us, float min_duration_s) {
    PlanResult r;
    r.target = target;
    r.status = check_request(target, min_duration_s);
    if (r.status != PlanStatus::kOk) return r;
    update(now_us);
    if (count_ >= kMaxSegments) {
        r.status = PlanStatus::kQueueFull;
        return r;
    }
    const uint64_t end = end_time_us();
    const uint64_t t0 = end > now_us ? end : now_us;
    Segment sg;
    if (!plan(rest_state(final_pose()), target, false, min_duration_s, t0, sg)) {
        r.status = PlanStatus::kInfeasible;
        return r;
    }
    pending_.active = false;  // a queued waypoint follows the plan as it stands
    push(sg);
    r.duration_s = sg.duration_s;
    return r;
}

PlanResult Trajectory::move_to_point(Vec3 point_m, IkBranch branch, uint64_t now_us,
                                     float min_duration_s, bool append_to_queue,
                                     uint32_t lead_us) {
    PlanResult r;
    const JointState now = sample(now_us);
    const JointAngles from = append_to_queue ? final_pose()
                                             : JointAngles{now.theta_rad[0], now.theta_rad[1]};
    IkOptions opt;
    opt.theta1_hint_rad = from.theta1_rad;
    const IkResult ik = inverse_kinematics_m(params_, point_m, opt);
    r.ik = ik.status;
    if (ik.status != IkStatus::kOk) {
        r.status = ik.status == IkStatus::kNotFinite ? PlanStatus::kNotFinite
                                                     : PlanStatus::kUnreachable;
        return r;
    }
    JointAngles target;
    r.ik = select_branch(ik, branch, from, target);
    if (r.ik != IkStatus::kOk) {
        r.status = PlanStatus::kOutsideLimits;
        return r;
    }
    PlanResult planned = append_to_queue ? append(target, now_us, min_duration_s)
                         : lead_us > 0   ? move_to_deferred(target, now_us, min_duration_s, lead_us)
                                         : move_to(target, now_us, min_duration_s);
    planned.ik = IkStatus::kOk;
    return planned;
}

PlanResult Trajectory::stop(uint64_t now_us) {
    pending_.active = false;
    PlanResult r;
    const JointState s = sample(now_us);
    Segment sg;
    const bool ok = plan(s, JointAngles{s.theta_rad[0], s.theta_rad[1]}, true, 0.0f, now_us, sg);
    install_stop(sg, now_us);
    r.status = ok ? PlanStatus::kOk : PlanStatus::kInfeasible;
    r.duration_s = sg.duration_s;
    r.target = segment_target(sg);
    return r;
}

void Trajectory::install_stop(Segment sg, uint64_t t_us) {
    // The segment running at t_us may already stop sooner (it never overshoots its target).
    for (int i = 0; i < count_; ++i) {
        const Segment& run = seg(i);
        if (t_us >= run.t1_us) continue;
        if (t_us >= run.t0_us && run.t1_us <= sg.t1_us) sg = run;
        break;
    }
    head_ = 0;
    count_ = 0;
    push(sg);
}

bool Trajectory::at_rest(const JointState& s) {
    return s.dtheta_rad_s[0] == 0.0f && s.dtheta_rad_s[1] == 0.0f && s.ddtheta_rad_s2[0] == 0.0f &&
           s.ddtheta_rad_s2[1] == 0.0f;
}

PlanResult Trajectory::move_to_deferred(JointAngles target, uint64_t now_us, float min_duration_s,
                                        uint32_t lead_us) {
    PlanResult r;
    r.target = target;
    r.status = check_request(target, min_duration_s);
    if (r.status != PlanStatus::kOk) return r;
    pending_.active = true;
    pending_.stop = false;
    pending_.brake_first = false;
    pending_.start_us = now_us + lead_us;
    pending_.target = target;
    pending_.min_duration_s = min_duration_s;
    search_begin(pending_.search, sample(pending_.start_us), target, false, min_duration_s);
    return r;  // duration_s: known once in place
}

PlanResult Trajectory::stop_deferred(uint64_t now_us, uint32_t lead_us) {
    if (at_rest(sample(now_us))) return stop(now_us);
    PlanResult r;
    pending_.active = true;
    pending_.stop = true;
    pending_.brake_first = false;
    pending_.start_us = now_us + lead_us;
    const JointState s = sample(pending_.start_us);
    pending_.target = JointAngles{s.theta_rad[0], s.theta_rad[1]};
    search_begin(pending_.search, s, pending_.target, true, 0.0f);
    r.status = PlanStatus::kOk;
    return r;
}

bool Trajectory::plan_step(uint64_t now_us, int max_evals) {
    if (!pending_.active) return false;
    const bool due = now_us >= pending_.start_us;
    // At the start time whatever is left runs now (only a search longer than the lead).
    int left = due ? 2 * (1 + kGrowSteps + kRefineSteps) : max_evals;
    Search& s = pending_.search;
    left -= search_run(s, left);
    if (s.phase == Search::kDone && !s.ok && !pending_.stop && !pending_.brake_first) {
        // No single segment from this state meets the limits (a fast reversal): brake to rest
        // first, then go to the target from rest (always feasible).
        pending_.brake_first = true;
        const JointState start = s.start;
        search_begin(s, start, JointAngles{start.theta_rad[0], start.theta_rad[1]}, true, 0.0f);
        search_run(s, left);
    }
    if (!due) return true;
    pending_.active = false;
    const Segment sg = finish(s, pending_.start_us);
    if (!pending_.stop && !pending_.brake_first) {
        head_ = 0;
        count_ = 0;
        push(sg);
        last_deferred_ = PlanStatus::kOk;
        return false;
    }
    install_stop(sg, pending_.start_us);
    last_deferred_ = s.ok ? PlanStatus::kOk : PlanStatus::kInfeasible;
    if (pending_.brake_first) {
        const PlanResult go = append(pending_.target, now_us, pending_.min_duration_s);
        if (go.status != PlanStatus::kOk) last_deferred_ = go.status;
    }
    return false;
}

void Trajectory::delay(uint64_t from_us, uint64_t delay_us) {
    if (delay_us == 0) return;
    for (int i = 0; i < count_; ++i) {
        Segment& sg = segs_[(head_ + i) % kMaxSegments];
        if (sg.t1_us <= from_us) continue;  // finished before: retired by update()
        sg.t0_us += delay_us;
        sg.t1_us += delay_us;
    }
    // A pending plan starts from the state the current plan has at its start: both move.
    if (pending_.active) pending_.start_us += delay_us;
    revision_++;
}

void Trajectory::update(uint64_t now_us) {
    while (count_ > 0 && now_us >= seg(0).t1_us) {
        rest_pose_ = segment_target(seg(0));
        head_ = (head_ + 1) % kMaxSegments;
        --count_;
    }
}

JointState Trajectory::sample(uint64_t t_us) const {
    for (int i = 0; i < count_; ++i) {
        const Segment& sg = seg(i);
        if (t_us >= sg.t1_us) continue;
        // Segments last far less than the 71 min a 32-bit microsecond difference holds; the
        // 32-bit conversion is much cheaper than a 64-bit one in soft float.
        const float dt_s =
            t_us > sg.t0_us ? static_cast<float>(static_cast<uint32_t>(t_us - sg.t0_us)) * 1.0e-6f
                            : 0.0f;
        float u = dt_s * sg.inv_duration;
        if (u > 1.0f) u = 1.0f;
        JointState s;
        for (int j = 0; j < 2; ++j) {
            // quintic_eval with the derivative factors already folded in (Segment::vel, acc).
            const float* b = sg.q[j].b;
            const float* v = sg.vel[j];
            const float* a = sg.acc[j];
            s.theta_rad[j] = sg.q[j].p0 + u * (b[0] + u * (b[1] + u * (b[2] + u * (b[3] + u * b[4]))));
            s.dtheta_rad_s[j] = v[0] + u * (v[1] + u * (v[2] + u * (v[3] + u * v[4])));
            s.ddtheta_rad_s2[j] = a[0] + u * (a[1] + u * (a[2] + u * a[3]));
        }
        return s;
    }
    return rest_state(final_pose());
}

int Trajectory::preview(uint64_t t0_us, uint32_t step_us, int n, ArmWrench* out) const {
    if (n < 0 || out == nullptr) return 0;
    const uint64_t end = end_time_us();
    bool resting = false;  // the previous sample was already past the plan's end
    for (int k = 0; k < n; ++k) {
        const uint64_t t = t0_us + static_cast<uint64_t>(step_us) * static_cast<uint64_t>(k);
        if (resting) {
            out[k] = out[k - 1];  // at rest: the same static wrench, no recomputation
            continue;
        }
        out[k] = arm_wrench(model_, sample(t));
        resting = t >= end;
    }
    return n;
}

bool Trajectory::busy(uint64_t t_us) const { return count_ > 0 && t_us < end_time_us(); }

uint64_t Trajectory::end_time_us() const { return count_ > 0 ? seg(count_ - 1).t1_us : 0; }

JointAngles Trajectory::final_pose() const {
    return count_ > 0 ? segment_target(seg(count_ - 1)) : rest_pose_;
}

}  // namespace uavarm::arm
