#include "core/arm/kinematics.hpp"

#include <cmath>

#include "core/arm/fastmath.hpp"

namespace uavarm::arm {

namespace {

bool in_limits(float a, const JointParams& lim) { return a >= lim.min_rad && a <= lim.max_rad; }

// The representation a + 2 pi k closest to `ref` that lies within `lim`; false (and `a`
// unchanged) when none does. Three candidates cover every limit span up to 2 pi.
bool fit_angle(float a, const JointParams& lim, float ref, float& out) {
    const float k0 = std::nearbyint((ref - a) / kTwoPi);
    bool found = false;
    float best_dist = 0.0f;
    for (int i = -1; i <= 1; ++i) {
        const float cand = a + (k0 + static_cast<float>(i)) * kTwoPi;
        if (!in_limits(cand, lim)) continue;
        const float dist = std::fabs(cand - ref);
        if (!found || dist < best_dist) {
            found = true;
            best_dist = dist;
            out = cand;
        }
    }
    if (!found) out = a;
    return found;
}

float mid(const JointParams& lim) { return 0.5f * (lim.min_rad + lim.max_rad); }

}  // namespace

const char* ik_status_name(IkStatus s) {
    switch (s) {
        case IkStatus::kOk: return "ok";
        case IkStatus::kNotFinite: return "not_finite";
        case IkStatus::kOffSphere: return "off_sphere";
        case IkStatus::kUpperHemisphere: return "upper_hemisphere";
        case IkStatus::kOutsideLimits: return "outside_limits";
        case IkStatus::kBadParams: return "bad_params";
    }
    return "unknown";
}

float wrap_pi(float a) {
    // Two corrections at most for any |a| < 3 pi; fmod keeps huge inputs bounded too.
    if (a > kPi || a <= -kPi) {
        a = std::fmod(a, kTwoPi);
        if (a > kPi) a -= kTwoPi;
        if (a <= -kPi) a += kTwoPi;
    }
    return a;
}

Vec3 forward_kinematics_m(const ArmParams& p, JointAngles q) {
    const SinCos j1 = sincos_f(q.theta1_rad);
    const SinCos j2 = sincos_f(q.theta2_rad);
    const float s1 = j1.s;
    const float c1 = j1.c;
    const float s2 = j2.s;
    const float c2 = j2.c;
    return {p.l2_m * c1 * s2, p.l2_m * s1 * s2, p.l2_m * c2};
}

bool within_limits(const ArmParams& p, JointAngles q) {
    return in_limits(q.theta1_rad, p.joint1) && in_limits(q.theta2_rad, p.joint2);
}

JointAngles clamp_to_limits(const ArmParams& p, JointAngles q) {
    auto clamp = [](float a, const JointParams& lim) {
        return a < lim.min_rad ? lim.min_rad : (a > lim.max_rad ? lim.max_rad : a);
    };
    return {clamp(q.theta1_rad, p.joint1), clamp(q.theta2_rad, p.joint2)};
}

IkResult inverse_kinematics_m(const ArmParams& p, Vec3 point_m, const IkOptions& opt) {
    IkResult r;
    if (!params_valid(p) || !std::isfinite(opt.tolerance_m) || opt.tolerance_m < 0.0f ||
        !std::isfinite(opt.theta1_hint_rad)) {
        r.status = IkStatus::kBadParams;
        return r;
    }
    if (!std::isfinite(point_m.x) || !std::isfinite(point_m.y) || !std::isfinite(point_m.z)) {
        r.status = IkStatus::kNotFinite;
        return r;
    }
    const float rho = std::sqrt(point_m.x * point_m.x + point_m.y * point_m.y);
    const float radius = std::sqrt(rho * rho + point_m.z * point_m.z);
    if (std::fabs(radius - p.l2_m) > opt.tolerance_m) {
        r.status = IkStatus::kOffSphere;
        return r;
    }
    if (point_m.z > opt.tolerance_m) {
        r.status = IkStatus::kUpperHemisphere;
        return r;
    }
    // Targets within the tolerance above the equator are taken on it (theta2 = pi/2).
    const float z = point_m.z > 0.0f ? 0.0f : point_m.z;
    // Below this horizontal distance atan2(y, x) is noise: treat as the axis (25 um at l2 = 25 cm).
    const float singular_rho = 1.0e-4f * p.l2_m;
    float t1;
    float t2;
    if (rho <= singular_rho) {
        r.singular = true;
        t1 = opt.theta1_hint_rad;
        t2 = kPi;
    } else {
        t1 = std::atan2(point_m.y, point_m.x);
        // atan2(rho, z) equals eq. 5's acos(z / |p|) but stays accurate near the axis.
        t2 = std::atan2(rho, z);
    }
    JointAngles b0{t1, t2};
    // Mirrored branch; at the singularity both branches are the same pose (no base turn).
    JointAngles b1 = r.singular ? b0 : JointAngles{wrap_pi(t1 + kPi), kTwoPi - t2};
    const float hint = opt.theta1_hint_rad;
    JointAngles* branches[2] = {&b0, &b1};
    for (int i = 0; i < 2; ++i) {
        JointAngles& b = *branches[i];
        float a1 = 0.0f;
        float a2 = 0.0f;
        const bool ok1 = fit_angle(b.theta1_rad, p.joint1, hint, a1);
        const bool ok2 = fit_angle(b.theta2_rad, p.joint2, mid(p.joint2), a2);
        b.theta1_rad = ok1 ? a1 : wrap_pi(b.theta1_rad);
        b.theta2_rad = a2;
        r.within_limits[i] = ok1 && ok2;
        r.branch[i] = b;
    }
    r.status = IkStatus::kOk;
    return r;
}

IkStatus select_branch(const IkResult& ik, IkBranch which, JointAngles current, JointAngles& out) {
    if (ik.status != IkStatus::kOk) return ik.status;
    if (which == IkBranch::kPrimary || which == IkBranch::kMirrored) {
        const int i = which == IkBranch::kPrimary ? 0 : 1;
        if (!ik.within_limits[i]) return IkStatus::kOutsideLimits;
        out = ik.branch[i];
        return IkStatus::kOk;
    }
    int best = -1;
    float best_move = 0.0f;
    for (int i = 0; i < 2; ++i) {
        if (!ik.within_limits[i]) continue;
        const float d1 = std::fabs(ik.branch[i].theta1_rad - current.theta1_rad);
        const float d2 = std::fabs(ik.branch[i].theta2_rad - current.theta2_rad);
        const float move = d1 > d2 ? d1 : d2;
        if (best < 0 || move < best_move) {
            best = i;
            best_move = move;
        }
    }
    if (best < 0) return IkStatus::kOutsideLimits;
    out = ik.branch[best];
    return IkStatus::kOk;
}

}  // namespace uavarm::arm
