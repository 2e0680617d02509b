#include "core/arm/dynamics.hpp"

#include <cmath>

#include "core/arm/fastmath.hpp"

namespace uavarm::arm {

namespace {

// The link direction and its derivatives at one pose: u = (c1 s2, s1 s2, c2).
struct Pose {
    float s1, c1, s2, c2;
    Vec3 u;
};

Pose pose_of(float theta1_rad, float theta2_rad) {
    const SinCos j1 = sincos_f(theta1_rad);
    const SinCos j2 = sincos_f(theta2_rad);
    return {j1.s, j1.c, j2.s, j2.c, Vec3{j1.c * j2.s, j1.s * j2.s, j2.c}};
}

ArmWrench wrench_at(const ArmModel& m, const Pose& ps, const JointState& s) {
    const float s1 = ps.s1;
    const float c1 = ps.c1;
    const float s2 = ps.s2;
    const float c2 = ps.c2;
    const Vec3 u = ps.u;
    const float w1 = s.dtheta_rad_s[0];
    const float w2 = s.dtheta_rad_s[1];
    const float a1 = s.ddtheta_rad_s2[0];
    const float a2 = s.ddtheta_rad_s2[1];

    // Second time derivative of u: a1 du/dt1 + a2 du/dt2 - w1^2 (ux, uy, 0)
    // + 2 w1 w2 (-s1 c2, c1 c2, 0) - w2^2 u, with du/dt1 = (-uy, ux, 0) and
    // du/dt2 = (c1 c2, s1 c2, -s2).
    const float cc = c1 * c2;
    const float sc = s1 * c2;
    const float w11 = w1 * w1;
    const float w22 = w2 * w2;
    const float w12 = w1 * w2;
    const float ww = w11 + w22;
    const float t = w12 + w12;
    const Vec3 ddu{-a1 * u.y + a2 * cc - ww * u.x - t * sc,
                   a1 * u.x + a2 * sc - ww * u.y + t * cc, -a2 * s2 - w22 * c2};

    // F = sum m_i (g - a_i) with a_i = c_i ddu (the base does not move).
    ArmWrench w;
    w.mass_kg = m.mass_kg;
    w.force_b_n = Vec3{-m.k_kgm * ddu.x, -m.k_kgm * ddu.y, -m.weight_n - m.k_kgm * ddu.z};

    // sum r_i x m_i (g - a_i), r_i = o + c_i u, o = (0, 0, -l1), g = (0, 0, -g):
    // K u x g - K o x ddu - Q u x ddu (o x g = 0; the base lies on the z axis).
    const Vec3 uxd = cross(u, ddu);
    Vec3 torque{-m.kg * u.y - m.kl1 * ddu.y - m.q_kgm2 * uxd.x,
                m.kg * u.x + m.kl1 * ddu.x - m.q_kgm2 * uxd.y, -m.q_kgm2 * uxd.z};

    // Rotational part of the link (axisymmetric about u) and the payload sphere:
    // I alpha + w x I w with I = a 1 + d u u^T, w = (-s1 w2, c1 w2, w1) (w x a w = 0), so
    // = a alpha + d (u.alpha) u + d (u.w) (w x u); here u.w = c2 w1,
    // u.alpha = c2 a1 - s2 w1 w2 and w x u = (w2 c1 c2 - w1 uy, w1 ux + w2 s1 c2, -w2 s2).
    const Vec3 alpha{-s1 * a2 - c1 * w12, c1 * a2 - s1 * w12, a1};
    const float d = m.rot_axial_minus_transverse;
    const float du_alpha = d * (c2 * a1 - s2 * w12);
    const float du_omega = d * (c2 * w1);
    const Vec3 w_x_u{w2 * cc - w1 * u.y, w1 * u.x + w2 * sc, -w2 * s2};
    torque -= m.rot_transverse * alpha + du_alpha * u + du_omega * w_x_u;
    w.torque_b_nm = torque;

    w.com_b_m = Vec3{m.com_along_link * u.x, m.com_along_link * u.y,
                     m.com_fixed_z_m + m.com_along_link * u.z};
    return w;
}

// The tensor about B's origin: fixed part + e u u^T + the cross terms of the moving masses
// with M's offset o (see arm_model).
Sym3 inertia_at(const ArmModel& m, Vec3 u) {
    const float e = m.inertia_uu;
    const float eux = e * u.x;
    const float euy = e * u.y;
    const float euz = e * u.z;
    const float kz2 = 2.0f * m.kl1 * u.z;
    const Sym3& f = m.inertia_fixed;
    return {f.xx + eux * u.x - kz2,       f.yy + euy * u.y - kz2,       f.zz + euz * u.z,
            f.xy + eux * u.y,             f.xz + eux * u.z + m.kl1 * u.x,
            f.yz + euy * u.z + m.kl1 * u.y};
}

}  // namespace

ArmModel arm_model(const ArmParams& p) {
    ArmModel m{};
    const float L = p.l2_m;
    const float l1 = p.l1_m;
    m.mass_kg = p.m1_kg + p.m2_kg + p.m3_kg;
    m.weight_n = m.mass_kg * kGravity;
    // Moments of the moving masses along the link (c = l2/2 for the link, l2 for the payload).
    m.k_kgm = L * (0.5f * p.m2_kg + p.m3_kg);
    m.q_kgm2 = L * L * (0.25f * p.m2_kg + p.m3_kg);
    m.kg = m.k_kgm * kGravity;
    m.kl1 = m.k_kgm * l1;
    // Solid cylinder: m (3 r^2 + L^2) / 12 transverse, m r^2 / 2 axial; solid sphere 2/5 m r^2.
    const float r2 = p.link_radius_m * p.link_radius_m;
    const float link_transverse = p.m2_kg * (3.0f * r2 + L * L) / 12.0f;
    const float link_axial = 0.5f * p.m2_kg * r2;
    const float payload_iso = 0.4f * p.m3_kg * p.payload_radius_m * p.payload_radius_m;
    m.rot_transverse = link_transverse + payload_iso;
    m.rot_axial_minus_transverse = link_axial - link_transverse;
    const float base_z = -l1 - 0.5f * p.base_height_m;
    m.com_along_link = m.k_kgm / m.mass_kg;
    m.com_fixed_z_m = (p.m1_kg * base_z - (p.m2_kg + p.m3_kg) * l1) / m.mass_kg;

    // Tensor about B's origin (eqs. 27-33):
    //  base box about its centre (eq. 27's J_b) + Steiner to B's origin (constant);
    //  link: a 1 + d u u^T (eq. 28 as R J R^T); payload sphere: iso 1;
    //  Steiner of the moving masses, sum m_i S(o + c_i u) with S(v) = |v|^2 1 - v v^T:
    //    = (m2 + m3) S(o) + 2 K (o.u) 1 - K (o u^T + u o^T) + Q 1 - Q u u^T.
    // With o = (0, 0, -l1): (m2 + m3) l1^2 diag(1, 1, 0) + Q 1 (fixed), -2 K l1 u_z on xx and
    // yy, K l1 u_x on xz and K l1 u_y on yz (the zz terms cancel), and (d - Q) u u^T.
    const float w2 = p.base_width_m * p.base_width_m;
    const float d2 = p.base_depth_m * p.base_depth_m;
    const float h2 = p.base_height_m * p.base_height_m;
    const float mb = p.m1_kg / 12.0f;
    Sym3 fixed{mb * (d2 + h2), mb * (w2 + h2), mb * (w2 + d2), 0.0f, 0.0f, 0.0f};
    fixed = fixed + steiner(p.m1_kg, Vec3{0.0f, 0.0f, base_z});
    const float iso = link_transverse + payload_iso + m.q_kgm2;
    const float moving_l1 = (p.m2_kg + p.m3_kg) * l1 * l1;
    fixed.xx += iso + moving_l1;
    fixed.yy += iso + moving_l1;
    fixed.zz += iso;
    m.inertia_fixed = fixed;
    m.inertia_uu = m.rot_axial_minus_transverse - m.q_kgm2;
    return m;
}

ArmWrench arm_wrench(const ArmModel& m, const JointState& s) {
    return wrench_at(m, pose_of(s.theta_rad[0], s.theta_rad[1]), s);
}

ArmWrench arm_wrench(const ArmParams& p, const JointState& s) { return arm_wrench(arm_model(p), s); }

Sym3 arm_inertia_b(const ArmModel& m, float theta1_rad, float theta2_rad) {
    return inertia_at(m, pose_of(theta1_rad, theta2_rad).u);
}

Sym3 arm_inertia_b(const ArmParams& p, float theta1_rad, float theta2_rad) {
    return arm_inertia_b(arm_model(p), theta1_rad, theta2_rad);
}

ArmDynamics arm_dynamics(const ArmModel& m, const JointState& s) {
    const Pose ps = pose_of(s.theta_rad[0], s.theta_rad[1]);
    return {wrench_at(m, ps, s), inertia_at(m, ps.u)};
}

CombinedMass combine_with_uav(const ArmParams& p, float theta1_rad, float theta2_rad,
                              float uav_mass_kg, const Sym3& uav_inertia_b) {
    JointState s;
    s.theta_rad[0] = theta1_rad;
    s.theta_rad[1] = theta2_rad;
    const ArmDynamics arm = arm_dynamics(arm_model(p), s);
    const ArmAndUav both = combine_with_uav(arm, uav_mass_kg, uav_inertia_b);
    CombinedMass c;
    c.mass_kg = uav_mass_kg + arm.wrench.mass_kg;
    c.com_b_m = both.combined_com_b_m;
    c.inertia_c_kgm2 = both.combined_inertia_c_kgm2;
    return c;
}

ArmAndUav combine_with_uav(const ArmDynamics& arm, float uav_mass_kg, const Sym3& uav_inertia_b) {
    // Eq. 9 with the UAV's own centre of mass at B's origin: r_c = r a, r = m_arm / M.
    const float m_arm = arm.wrench.mass_kg;
    const float m_total = m_arm + uav_mass_kg;
    const float r = m_arm / m_total;
    const Vec3 a = arm.wrench.com_b_m;
    ArmAndUav out;
    out.combined_com_b_m = r * a;
    // Steiner, with S(v) = |v|^2 1 - v v^T (thesis eq. 30 per unit mass) and a - r_c = (1 - r) a:
    //   arm about r_c = J_arm,B - m_arm S(a) + m_arm S(a - r_c) = J_arm,B - m_arm (1 - (1-r)^2) S(a)
    //   UAV + arm about r_c = J_uav + J_arm,B - M S(r_c) = ... - M r^2 S(a) = ... - m_arm r S(a)
    // (eqs. 33-36): one S(a), two scaled subtractions.
    const float xx = a.x * a.x;
    const float yy = a.y * a.y;
    const float zz = a.z * a.z;
    const Sym3 sa{yy + zz, xx + zz, xx + yy, -a.x * a.y, -a.x * a.z, -a.y * a.z};
    const float k_all = m_arm * r;
    const float k_arm = k_all * (2.0f - r);  // m_arm (1 - (1-r)^2), without the cancellation
    const Sym3& j = arm.inertia_b_kgm2;
    out.arm_inertia_c_kgm2 = Sym3{j.xx - k_arm * sa.xx, j.yy - k_arm * sa.yy, j.zz - k_arm * sa.zz,
                                  j.xy - k_arm * sa.xy, j.xz - k_arm * sa.xz, j.yz - k_arm * sa.yz};
    const Sym3 sum = j + uav_inertia_b;
    out.combined_inertia_c_kgm2 =
        Sym3{sum.xx - k_all * sa.xx, sum.yy - k_all * sa.yy, sum.zz - k_all * sa.zz,
             sum.xy - k_all * sa.xy, sum.xz - k_all * sa.xz, sum.yz - k_all * sa.yz};
    return out;
}

}  // namespace uavarm::arm
