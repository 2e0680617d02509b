// Exact wrench vs an independent numerical differentiation of the arm's momenta; centre of mass;
// inertia tensor vs a discretised mass cloud.
//
// The reference model here is written separately from dynamics.cpp on purpose: positions from
// FK, orientations as rotation matrices Rz(t1) Ry(t2), velocities and angular velocities by
// central differences, momenta summed body by body, then differentiated again (double).
#include <cmath>

#include "core/arm/dynamics.hpp"
#include "core/arm/kinematics.hpp"
#include "testing.hpp"

using namespace uavarm::arm;

namespace {

struct D3 {
    double x, y, z;
};
D3 add(D3 a, D3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
D3 sub(D3 a, D3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
D3 mul(double s, D3 a) { return {s * a.x, s * a.y, s * a.z}; }
D3 crs(D3 a, D3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
D3 d3(Vec3 v) { return {static_cast<double>(v.x), static_cast<double>(v.y), static_cast<double>(v.z)}; }
constexpr double kPiD = 3.14159265358979;
double norm(D3 a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

struct M3 {
    double m[3][3];
};
M3 mat_mul(const M3& a, const M3& b) {
    M3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r.m[i][j] += a.m[i][k] * b.m[k][j];
    return r;
}
M3 transpose(const M3& a) {
    M3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r.m[i][j] = a.m[j][i];
    return r;
}
D3 mat_vec(const M3& a, D3 v) {
    return {a.m[0][0] * v.x + a.m[0][1] * v.y + a.m[0][2] * v.z,
            a.m[1][0] * v.x + a.m[1][1] * v.y + a.m[1][2] * v.z,
            a.m[2][0] * v.x + a.m[2][1] * v.y + a.m[2][2] * v.z};
}

// The parameters in double, so the reference model never mixes precisions.
struct DP {
    double l1, l2, m1, m2, m3, rs, rl, bw, bd, bh;
};
DP dp_of(const ArmParams& p) {
    auto d = [](float v) { return static_cast<double>(v); };
    return {d(p.l1_m), d(p.l2_m), d(p.m1_kg), d(p.m2_kg), d(p.m3_kg), d(p.payload_radius_m),
            d(p.link_radius_m), d(p.base_width_m), d(p.base_depth_m), d(p.base_height_m)};
}

// A smooth joint trajectory with analytic rates.
struct Traj {
    double a1, f1, p1, b1;  // t1 = a1 sin(f1 t + p1) + b1 t
    double c2, a2, f2, p2;  // t2 = c2 + a2 sin(f2 t + p2)
    void at(double t, double q[2], double dq[2], double ddq[2]) const {
        q[0] = a1 * std::sin(f1 * t + p1) + b1 * t;
        dq[0] = a1 * f1 * std::cos(f1 * t + p1) + b1;
        ddq[0] = -a1 * f1 * f1 * std::sin(f1 * t + p1);
        q[1] = c2 + a2 * std::sin(f2 * t + p2);
        dq[1] = a2 * f2 * std::cos(f2 * t + p2);
        ddq[1] = -a2 * f2 * f2 * std::sin(f2 * t + p2);
    }
};

struct RefPose {
    D3 r[3];  // body centres in B
    M3 rot;   // link orientation: body z along the link
};

RefPose pose(const DP& p, const Traj& tr, double t) {
    double q[2], dq[2], ddq[2];
    tr.at(t, q, dq, ddq);
    const double c1 = std::cos(q[0]), s1 = std::sin(q[0]);
    const double c2 = std::cos(q[1]), s2 = std::sin(q[1]);
    const M3 rz{{{c1, -s1, 0}, {s1, c1, 0}, {0, 0, 1}}};
    const M3 ry{{{c2, 0, s2}, {0, 1, 0}, {-s2, 0, c2}}};
    RefPose ps;
    ps.rot = mat_mul(rz, ry);
    const D3 axis{ps.rot.m[0][2], ps.rot.m[1][2], ps.rot.m[2][2]};
    const double l1 = p.l1, l2 = p.l2;
    ps.r[0] = {0.0, 0.0, -l1 - 0.5 * p.bh};
    ps.r[1] = add(D3{0, 0, -l1}, mul(0.5 * l2, axis));
    ps.r[2] = add(D3{0, 0, -l1}, mul(l2, axis));
    return ps;
}

struct Momenta {
    D3 linear;
    D3 angular;  // about B's origin
};

Momenta momenta(const DP& p, const Traj& tr, double t) {
    const double h = 1e-5;
    const RefPose a = pose(p, tr, t - h), b = pose(p, tr, t + h), c = pose(p, tr, t);
    const double m[3] = {p.m1, p.m2, p.m3};
    Momenta out{{0, 0, 0}, {0, 0, 0}};
    for (int i = 0; i < 3; ++i) {
        const D3 v = mul(1.0 / (2 * h), sub(b.r[i], a.r[i]));
        out.linear = add(out.linear, mul(m[i], v));
        out.angular = add(out.angular, crs(c.r[i], mul(m[i], v)));
    }
    // Angular velocity from dR/dt R^T (skew-symmetric).
    M3 dr{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) dr.m[i][j] = (b.rot.m[i][j] - a.rot.m[i][j]) / (2 * h);
    const M3 w = mat_mul(dr, transpose(c.rot));
    const D3 omega{0.5 * (w.m[2][1] - w.m[1][2]), 0.5 * (w.m[0][2] - w.m[2][0]),
                   0.5 * (w.m[1][0] - w.m[0][1])};
    const double rr = p.rl * p.rl;
    const double ll = p.l2 * p.l2;
    const double it = p.m2 * (3 * rr + ll) / 12.0, ia = 0.5 * p.m2 * rr;
    const M3 body{{{it, 0, 0}, {0, it, 0}, {0, 0, ia}}};
    const M3 iworld = mat_mul(mat_mul(c.rot, body), transpose(c.rot));
    out.angular = add(out.angular, mat_vec(iworld, omega));
    const double is = 0.4 * p.m3 * p.rs * p.rs;
    out.angular = add(out.angular, mul(is, omega));
    return out;
}

void check_against_momenta(const ArmParams& pf, const Traj& tr) {
    const DP p = dp_of(pf);
    const double H = 1e-4;
    const double g = static_cast<double>(kGravity);
    for (int k = 0; k < 12; ++k) {
        const double t = 0.137 * k;
        const Momenta m0 = momenta(p, tr, t - H), m1 = momenta(p, tr, t + H);
        const D3 dp = mul(1.0 / (2 * H), sub(m1.linear, m0.linear));
        const D3 dl = mul(1.0 / (2 * H), sub(m1.angular, m0.angular));
        // Gravity's share, computed here from the reference positions.
        const RefPose ps = pose(p, tr, t);
        const double m[3] = {p.m1, p.m2, p.m3};
        D3 grav_torque{0, 0, 0};
        double mass = 0;
        for (int i = 0; i < 3; ++i) {
            grav_torque = add(grav_torque, crs(ps.r[i], D3{0, 0, -m[i] * g}));
            mass += m[i];
        }
        double q[2], dq[2], ddq[2];
        tr.at(t, q, dq, ddq);
        JointState s;
        for (int j = 0; j < 2; ++j) {
            s.theta_rad[j] = static_cast<float>(q[j]);
            s.dtheta_rad_s[j] = static_cast<float>(dq[j]);
            s.ddtheta_rad_s2[j] = static_cast<float>(ddq[j]);
        }
        const ArmWrench w = arm_wrench(pf, s);
        // Dynamic parts: exact minus gravity against minus the momentum rates.
        const D3 f_dyn = add(d3(w.force_b_n), D3{0, 0, mass * g});
        const D3 t_dyn = sub(d3(w.torque_b_nm), grav_torque);
        const double f_err = norm(add(f_dyn, dp));
        const double t_err = norm(add(t_dyn, dl));
        CHECK(norm(dp) > 0.05);  // the trajectory really is dynamic
        CHECK(f_err <= 0.005 * norm(dp) + 2e-5);
        CHECK(t_err <= 0.005 * norm(dl) + 2e-6);
        // Whole wrench (gravity included) well inside 0.5 % too.
        const D3 f_num{-dp.x, -dp.y, -mass * g - dp.z};
        CHECK(norm(sub(d3(w.force_b_n), f_num)) <=
              0.005 * norm(f_num));
    }
}

}  // namespace

TEST_CASE("arm wrench: exact model matches numerically differentiated momenta (point payload)") {
    const ArmParams p;
    check_against_momenta(p, Traj{0.9, 3.1, 0.2, 0.8, kPiD - 0.3, 0.6, 4.3, 0.5});
    check_against_momenta(p, Traj{0.0, 0.0, 0.0, 5.0, kPiD - 0.7, 0.0, 0.0, 0.0});  // spin only
    check_against_momenta(p, Traj{0.0, 0.0, 0.0, 0.0, kPiD, 0.9, 6.0, 0.0});        // swing only
}

TEST_CASE("arm wrench: exact model matches momenta (sphere payload, thick link)") {
    ArmParams p;
    p.payload_radius_m = 0.04f;
    p.link_radius_m = 0.02f;
    p.l1_m = 0.08f;
    check_against_momenta(p, Traj{1.2, 2.3, -0.4, 0.3, kPiD + 0.2, 0.7, 3.7, 1.1});
    check_against_momenta(p, Traj{0.0, 0.0, 0.0, 0.0, kPiD, 0.9, 6.0, 0.0});
}

TEST_CASE("arm wrench: static poses") {
    const ArmParams p;
    const float mass = p.m1_kg + p.m2_kg + p.m3_kg;
    JointState s;  // hanging straight down, at rest
    ArmWrench w = arm_wrench(p, s);
    CHECK_NEAR(w.force_b_n.x, 0.0f, 1e-6f);
    CHECK_NEAR(w.force_b_n.z, -mass * kGravity, 1e-5f);
    CHECK_NEAR(w.torque_b_nm.x, 0.0f, 1e-6f);
    CHECK_NEAR(w.torque_b_nm.y, 0.0f, 1e-6f);
    CHECK_NEAR(w.mass_kg, mass, 1e-7f);
    const float zc = -(p.m1_kg * (p.l1_m + 0.5f * p.base_height_m) + p.m2_kg * (p.l1_m + 0.5f * p.l2_m) +
                       p.m3_kg * (p.l1_m + p.l2_m)) / mass;
    CHECK_NEAR(w.com_b_m.z, zc, 1e-6f);
    // Tilted 45 deg toward +x: gravity torque about +y is g (m2 l2/2 + m3 l2) sin t2.
    s.theta_rad[1] = 0.75f * kPi;
    w = arm_wrench(p, s);
    const float lever = p.l2_m * (0.5f * p.m2_kg + p.m3_kg) * std::sin(0.75f * kPi);
    CHECK_NEAR(w.torque_b_nm.y, kGravity * lever, 1e-5f);
    CHECK_NEAR(w.torque_b_nm.x, 0.0f, 1e-6f);
    CHECK_NEAR(w.com_b_m.x, lever / mass, 1e-6f);
}

TEST_CASE("arm wrench: centripetal force of a base spin is m w^2 r (no 1/2 for the payload)") {
    const ArmParams p;
    JointState s;
    s.theta_rad[0] = 0.0f;
    s.theta_rad[1] = 0.75f * kPi;
    s.dtheta_rad_s[0] = 3.0f;
    const ArmWrench w = arm_wrench(p, s);
    const float r = p.l2_m * std::sin(0.75f * kPi);
    CHECK_NEAR(w.force_b_n.x, 9.0f * (p.m2_kg * 0.5f * r + p.m3_kg * r), 1e-5f);
    CHECK_NEAR(w.force_b_n.y, 0.0f, 1e-6f);
}

namespace {

// Second moments of a point cloud approximating the three bodies (midpoint rule).
Sym3 cloud_inertia(const ArmParams& pf, JointAngles q) {
    const DP p = dp_of(pf);
    double J[6] = {0, 0, 0, 0, 0, 0};  // xx yy zz xy xz yz
    auto add_point = [&J](double m, double x, double y, double z) {
        J[0] += m * (y * y + z * z);
        J[1] += m * (z * z + x * x);
        J[2] += m * (x * x + y * y);
        J[3] -= m * x * y;
        J[4] -= m * x * z;
        J[5] -= m * y * z;
    };
    const int nb = 12;
    for (int i = 0; i < nb; ++i)
        for (int j = 0; j < nb; ++j)
            for (int k = 0; k < 4; ++k)
                add_point(p.m1 / (nb * nb * 4), p.bw * ((i + 0.5) / nb - 0.5),
                          p.bd * ((j + 0.5) / nb - 0.5), -p.l1 - p.bh * (k + 0.5) / 4);
    const double t1 = static_cast<double>(q.theta1_rad), t2 = static_cast<double>(q.theta2_rad);
    const double c1 = std::cos(t1), s1 = std::sin(t1);
    const double c2 = std::cos(t2), s2 = std::sin(t2);
    const double u[3] = {c1 * s2, s1 * s2, c2};
    const double e1[3] = {c1 * c2, s1 * c2, -s2};  // perpendicular to u
    const double e2[3] = {-s1, c1, 0.0};
    // Cylinder: slices along u, each a polar grid of equal-area cells.
    const int ns = 200, nr = 6, na = 16;
    const double R = p.rl;
    const double dm = p.m2 / (ns * nr * na);
    for (int i = 0; i < ns; ++i) {
        const double a = p.l2 * (i + 0.5) / ns;
        for (int j = 0; j < nr; ++j) {
            const double rad = R * std::sqrt((j + 0.5) / nr);
            for (int k = 0; k < na; ++k) {
                const double phi = 2.0 * 3.14159265358979 * (k + 0.5) / na;
                const double ca = rad * std::cos(phi), sa = rad * std::sin(phi);
                add_point(dm, a * u[0] + ca * e1[0] + sa * e2[0], a * u[1] + ca * e1[1] + sa * e2[1],
                          -p.l1 + a * u[2] + ca * e1[2] + sa * e2[2]);
            }
        }
    }
    // Payload: a point, or a sphere on a cubic grid (with the mass renormalised over the cells).
    const double pc[3] = {p.l2 * u[0], p.l2 * u[1], -p.l1 + p.l2 * u[2]};
    if (p.rs <= 0.0) {
        add_point(p.m3, pc[0], pc[1], pc[2]);
    } else {
        const int n = 30;
        const double Rs = p.rs;
        int cells = 0;
        for (int pass = 0; pass < 2; ++pass) {
            for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j)
                    for (int k = 0; k < n; ++k) {
                        const double x = Rs * (2.0 * (i + 0.5) / n - 1.0);
                        const double y = Rs * (2.0 * (j + 0.5) / n - 1.0);
                        const double z = Rs * (2.0 * (k + 0.5) / n - 1.0);
                        if (x * x + y * y + z * z > Rs * Rs) continue;
                        if (pass == 0) ++cells;
                        else add_point(p.m3 / cells, pc[0] + x, pc[1] + y, pc[2] + z);
                    }
        }
    }
    return {static_cast<float>(J[0]), static_cast<float>(J[1]), static_cast<float>(J[2]),
            static_cast<float>(J[3]), static_cast<float>(J[4]), static_cast<float>(J[5])};
}

void check_sym_near(const Sym3& a, const Sym3& b, float tol) {
    CHECK_NEAR(a.xx, b.xx, tol);
    CHECK_NEAR(a.yy, b.yy, tol);
    CHECK_NEAR(a.zz, b.zz, tol);
    CHECK_NEAR(a.xy, b.xy, tol);
    CHECK_NEAR(a.xz, b.xz, tol);
    CHECK_NEAR(a.yz, b.yz, tol);
}

}  // namespace

TEST_CASE("arm inertia: tensor about B's origin matches a discretised mass cloud") {
    ArmParams p;
    p.link_radius_m = 0.015f;
    const JointAngles poses[3] = {{0.0f, kPi}, {0.6f, 2.5f}, {-2.0f, 3.9f}};
    for (const JointAngles& q : poses) {
        const Sym3 a = arm_inertia_b(p, q.theta1_rad, q.theta2_rad);
        const Sym3 c = cloud_inertia(p, q);
        check_sym_near(a, c, 2e-3f * c.xx);
        CHECK(c.xx > 0.03f);
    }
    p.payload_radius_m = 0.05f;
    const Sym3 a = arm_inertia_b(p, 0.6f, 2.5f);
    const Sym3 c = cloud_inertia(p, {0.6f, 2.5f});
    check_sym_near(a, c, 2e-3f * c.xx);
    // Axial spin of the hanging arm: only the base, the link's axis term and the sphere.
    p.payload_radius_m = 0.0f;
    const Sym3 h = arm_inertia_b(p, 0.3f, kPi);
    const float base_zz = p.m1_kg * (p.base_width_m * p.base_width_m + p.base_depth_m * p.base_depth_m) / 12.0f;
    CHECK_NEAR(h.zz, base_zz + 0.5f * p.m2_kg * p.link_radius_m * p.link_radius_m, 1e-8f);
}

TEST_CASE("arm inertia: combined UAV + arm about the common centre of mass (eqs. 9, 33-36)") {
    const ArmParams p;
    const float m_uav = 2.5f;
    const Sym3 j_uav{0.03f, 0.035f, 0.05f, 0.0f, 0.0f, 0.0f};
    const JointAngles q{0.6f, 2.5f};
    const CombinedMass cm = combine_with_uav(p, q.theta1_rad, q.theta2_rad, m_uav, j_uav);
    JointState s;
    s.theta_rad[0] = q.theta1_rad;
    s.theta_rad[1] = q.theta2_rad;
    const ArmWrench w = arm_wrench(p, s);
    CHECK_NEAR(cm.mass_kg, m_uav + w.mass_kg, 1e-6f);
    CHECK_NEAR(cm.com_b_m.x, w.mass_kg * w.com_b_m.x / cm.mass_kg, 1e-7f);
    CHECK_NEAR(cm.com_b_m.z, w.mass_kg * w.com_b_m.z / cm.mass_kg, 1e-7f);
    // Independently: Steiner every part from its own centre to r_c.
    const Vec3 rc = cm.com_b_m;
    const Sym3 arm_about_com = arm_inertia_b(p, q.theta1_rad, q.theta2_rad) - steiner(w.mass_kg, w.com_b_m);
    const Sym3 expect = j_uav + steiner(m_uav, -rc) + arm_about_com + steiner(w.mass_kg, w.com_b_m - rc);
    check_sym_near(cm.inertia_c_kgm2, expect, 1e-6f);
    // About r_c the tensor is smaller than about B's origin (the parallel-axis theorem).
    CHECK(cm.inertia_c_kgm2.xx < j_uav.xx + arm_inertia_b(p, q.theta1_rad, q.theta2_rad).xx);
}

TEST_CASE("arm dynamics: one pass from a model gives the wrench and the tensor of the separate calls") {
    ArmParams p;
    p.payload_radius_m = 0.03f;
    p.link_radius_m = 0.012f;
    const ArmModel m = arm_model(p);
    const float states[4][6] = {{0.0f, kPi, 0.0f, 0.0f, 0.0f, 0.0f},
                                {0.6f, 2.5f, 1.2f, -0.7f, 3.0f, 2.0f},
                                {-2.0f, 3.9f, -2.5f, 1.4f, -6.0f, 4.0f},
                                {2.4f, 2.2f, 0.3f, 1.5f, 0.5f, -4.0f}};
    for (const auto& v : states) {
        JointState s;
        s.theta_rad[0] = v[0];
        s.theta_rad[1] = v[1];
        s.dtheta_rad_s[0] = v[2];
        s.dtheta_rad_s[1] = v[3];
        s.ddtheta_rad_s2[0] = v[4];
        s.ddtheta_rad_s2[1] = v[5];
        const ArmDynamics d = arm_dynamics(m, s);
        const ArmWrench w = arm_wrench(p, s);
        const Sym3 j = arm_inertia_b(p, v[0], v[1]);
        CHECK(d.wrench.force_b_n.x == w.force_b_n.x && d.wrench.force_b_n.z == w.force_b_n.z);
        CHECK(d.wrench.torque_b_nm.y == w.torque_b_nm.y && d.wrench.com_b_m.z == w.com_b_m.z);
        CHECK(d.inertia_b_kgm2.xx == j.xx && d.inertia_b_kgm2.xz == j.xz);
        // And both against the independent references of this file.
        check_sym_near(d.inertia_b_kgm2, cloud_inertia(p, {v[0], v[1]}), 2e-3f * j.xx);
    }
}

TEST_CASE("arm dynamics: arm and UAV + arm tensors about r_c equal the part-by-part Steiner sums") {
    const ArmParams p;
    const float m_uav = 2.5f;
    const Sym3 j_uav{0.03f, 0.035f, 0.05f, 0.001f, -0.002f, 0.0005f};
    const ArmModel m = arm_model(p);
    const JointAngles poses[3] = {{0.6f, 2.5f}, {-2.4f, 3.9f}, {0.0f, kPi}};
    for (const JointAngles& q : poses) {
        JointState s;
        s.theta_rad[0] = q.theta1_rad;
        s.theta_rad[1] = q.theta2_rad;
        s.dtheta_rad_s[0] = 1.0f;  // rates do not enter the mass properties
        const ArmDynamics d = arm_dynamics(m, s);
        const ArmAndUav both = combine_with_uav(d, m_uav, j_uav);
        const float m_arm = d.wrench.mass_kg;
        const Vec3 a = d.wrench.com_b_m;
        const Vec3 rc = both.combined_com_b_m;
        CHECK_NEAR(rc.x, m_arm * a.x / (m_arm + m_uav), 1e-7f);
        CHECK_NEAR(rc.z, m_arm * a.z / (m_arm + m_uav), 1e-7f);
        // The arm: from B's origin to its own centre, then to r_c; the UAV from its centre.
        const Sym3 arm_c = d.inertia_b_kgm2 - steiner(m_arm, a) + steiner(m_arm, a - rc);
        check_sym_near(both.arm_inertia_c_kgm2, arm_c, 1e-6f);
        check_sym_near(both.combined_inertia_c_kgm2, arm_c + j_uav + steiner(m_uav, -rc), 1e-6f);
        const CombinedMass cm = combine_with_uav(p, q.theta1_rad, q.theta2_rad, m_uav, j_uav);
        check_sym_near(cm.inertia_c_kgm2, both.combined_inertia_c_kgm2, 1e-7f);
    }
}
