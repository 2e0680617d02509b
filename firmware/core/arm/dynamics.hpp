// The wrench the arm exerts on the UAV: exact Newton-Euler for the three bodies, for a level,
// non-accelerating UAV (the arm's own motion only), gravity included. Also the arm's centre of
// mass and inertia tensor (thesis eqs. 9, 26-36). Float math.
//
// Cost on the Cortex-M3 (soft float, qemu instruction count): everything that depends on the
// parameters only is folded into an ArmModel once (arm_model, ~3k); from a model, arm_wrench
// costs ~5k and arm_dynamics (wrench and tensor from one sin/cos pair) ~6k. The ArmParams
// overloads build the model on every call (the old API: tests, tools, rare callers).
//
// Bodies (frame B, origin at the UAV centre of mass, z up; o = M's origin = (0, 0, -l1)):
//   1 base, mass m1, fixed to the UAV: solid box w x d x h centred at o - (0, 0, h/2) (eq. 27).
//   2 link, mass m2, solid cylinder of radius link_radius along u, centre at o + (l2/2) u.
//   3 payload, mass m3 at o + l2 u: a point, or a solid sphere fixed to the link when
//     payload_radius > 0.
//   u = (c1 s2, s1 s2, c2) is the link direction (FK eq. 3 / l2).
// Link angular velocity  w = t1' z + t2' k2, with k2 = (-s1, c1, 0) the joint-2 axis.
// Force on the UAV   F = sum m_i (g - a_i)
// Torque about B's origin  T = sum r_i x m_i (g - a_i) - sum (I_i alpha_i + w_i x I_i w_i)
// (the negated rate of change of the arm's momenta, plus gravity).
#pragma once

#include "core/arm/params.hpp"
#include "core/arm/vec3.hpp"

namespace uavarm::arm {

// Joint positions, rates and accelerations: planned or measured.
struct JointState {
    float theta_rad[2] = {0.0f, kPi};
    float dtheta_rad_s[2] = {0.0f, 0.0f};
    float ddtheta_rad_s2[2] = {0.0f, 0.0f};
};

struct ArmWrench {
    Vec3 force_b_n;    // force the arm exerts on the UAV, in B
    Vec3 torque_b_nm;  // torque about B's origin (the UAV centre of mass), in B
    Vec3 com_b_m;      // the arm's centre of mass in B
    float mass_kg = 0.0f;  // m1 + m2 + m3
};

// The parameter-only constants of the model below (masses, moments along the link, the fixed
// part of the inertia tensor), so the per-state functions do no division. arm_model() fills
// every field; the scalars have no default (the payload schedule holds six of these, and
// zeroing them all in the application's constructor cost 0.7 KB of flash): value-initialise
// (ArmModel{}) one that is read before arm_model() fills it.
struct ArmModel {
    float mass_kg;      // m1 + m2 + m3
    float weight_n;     // mass * g
    float k_kgm;        // K = m2 l2/2 + m3 l2: first moment of the moving masses
    float q_kgm2;       // Q = m2 (l2/2)^2 + m3 l2^2: second moment
    float kg;           // K g
    float kl1;          // K l1
    float rot_transverse;  // link about a transverse axis + payload sphere
    float rot_axial_minus_transverse;  // link: axial minus transverse moment
    float com_along_link;  // K / mass
    float com_fixed_z_m;   // z of the centre of mass with the link's part left out
    Sym3 inertia_fixed;    // tensor about B's origin without its u-dependent part
    float inertia_uu;      // coefficient of u u^T in the tensor
};

ArmModel arm_model(const ArmParams& p);

// Wrench and centre of mass from a model (no tensor).
ArmWrench arm_wrench(const ArmModel& m, const JointState& s);
ArmWrench arm_wrench(const ArmParams& p, const JointState& s);

// Inertia tensor of the whole arm about B's origin, in B (eqs. 27-33, about B not M).
Sym3 arm_inertia_b(const ArmModel& m, float theta1_rad, float theta2_rad);
Sym3 arm_inertia_b(const ArmParams& p, float theta1_rad, float theta2_rad);

// Both at one joint state, sharing the sin/cos of the joint angles.
struct ArmDynamics {
    ArmWrench wrench;
    Sym3 inertia_b_kgm2;  // arm_inertia_b at the state's angles
};
ArmDynamics arm_dynamics(const ArmModel& m, const JointState& s);

struct CombinedMass {
    Vec3 com_b_m;          // r_c, eq. 9: centre of mass of UAV + arm in B
    Sym3 inertia_c_kgm2;   // J_N, eq. 36: about r_c, axes of B
    float mass_kg = 0.0f;  // M = m_uav + m_arm
};

// UAV + arm. uav_inertia_b is the UAV's own tensor about its centre of mass (eq. 26).
CombinedMass combine_with_uav(const ArmParams& p, float theta1_rad, float theta2_rad,
                              float uav_mass_kg, const Sym3& uav_inertia_b);

// What WRENCH reports for one state: the arm's and the combined centre of mass and both
// tensors about the combined centre of mass r_c (axes of B), from one arm_dynamics result.
struct ArmAndUav {
    Vec3 combined_com_b_m;       // r_c, eq. 9
    Sym3 arm_inertia_c_kgm2;     // the arm alone, about r_c
    Sym3 combined_inertia_c_kgm2;  // UAV + arm about r_c (eq. 36)
};
ArmAndUav combine_with_uav(const ArmDynamics& arm, float uav_mass_kg, const Sym3& uav_inertia_b);

}  // namespace uavarm::arm
