#include "core/arm/thesis_model.hpp"

#include <cmath>

#include "core/arm/fastmath.hpp"

namespace uavarm::arm {

ThesisWrench thesis_wrench(const ArmParams& p, const JointState& s, float uav_mass_kg) {
    const SinCos j1 = sincos_f(s.theta_rad[0]);
    const SinCos j2 = sincos_f(s.theta_rad[1]);
    const float s1 = j1.s;
    const float c1 = j1.c;
    const float s2 = j2.s;
    const float c2 = j2.c;
    const float w1 = s.dtheta_rad_s[0];
    const float w2 = s.dtheta_rad_s[1];
    const float a1 = s.ddtheta_rad_s2[0];
    const float a2 = s.ddtheta_rad_s2[1];
    const float L = p.l2_m;

    const Vec3 l2v{L * c1 * s2, L * s1 * s2, L * c2};  // eq. 7
    const Vec3 r2v{l2v.x, l2v.y, 0.0f};
    const Vec3 z_axis{0.0f, 0.0f, 1.0f};
    const Vec3 k2{-s1, c1, 0.0f};
    const Vec3 o{0.0f, 0.0f, -p.l1_m};
    const Vec3 g{0.0f, 0.0f, -kGravity};

    // r2 = 0 on the axis (t2 = pi); below 1e-6 l2 we take it as exactly 0 so that float and
    // double agree on the thesis's discontinuity there (u_t = 0, q = 0).
    const bool r2_on_axis = dot(r2v, r2v) <= 1.0e-12f * L * L;

    ThesisWrench t;
    const Vec3 base_c{0.0f, 0.0f, -p.l1_m - 0.5f * p.base_height_m};
    const Vec3 centres[2] = {o + 0.5f * l2v, o + l2v};
    const float masses[2] = {p.m2_kg, p.m3_kg};
    const float total = uav_mass_kg + p.m1_kg + p.m2_kg + p.m3_kg;
    t.com_b_m = (1.0f / total) *
                (p.m1_kg * base_c + p.m2_kg * centres[0] + p.m3_kg * centres[1]);  // eq. 9

    Vec3 force = (p.m1_kg + p.m2_kg + p.m3_kg) * g;  // sum of F_Gi in eq. 14
    Vec3 torque{};
    for (int i = 0; i < 2; ++i) {
        const float hm = 0.5f * masses[i];
        const Vec3 fc1 = (hm * w1 * w1) * r2v;             // Table 1, joint 1
        const Vec3 fc2 = (hm * w2 * w2) * l2v;             // Table 1, joint 2
        const Vec3 fe1 = -hm * cross(a1 * z_axis, r2v);    // Table 2, joint 1
        const Vec3 fe2 = -hm * cross(a2 * k2, l2v);        // Table 2, joint 2
        const Vec3 fi = fc1 + fc2 + fe2;                   // eq. 10
        t.link_force_b_n[i] = fi;
        const Vec3 un = centres[i] - t.com_b_m;            // eq. 11
        const Vec3 ut = cross(cross(un, r2v), un);
        const float nn = dot(un, un);
        const float tt = dot(ut, ut);
        // Eq. 13 by least squares; u_n and u_t are orthogonal, so each coefficient is a
        // projection. A vanishing column drops out (minimum-norm solution, as lstsq gives).
        const float pi_ = nn > 0.0f ? dot(fi, un) / nn : 0.0f;
        const float qi = r2_on_axis || !(tt > 0.0f) ? 0.0f : dot(fi, ut) / tt;
        t.p[i] = pi_;
        t.q[i] = qi;
        force += pi_ * un;                                  // eq. 14
        torque += cross(un, qi * ut + fe1);                 // eq. 15, moment arm u_n
    }
    t.force_b_n = force;
    t.torque_c_nm = torque;
    return t;
}

}  // namespace uavarm::arm
