"""The physics step compiled, but for the servos: the same arithmetic in C.

The plant (the 3-D prediction, the planar arm's loads and what pymunk's bodies get, about 600
floating-point operations) is most of a physics step's own time in Python, and the rest of
the step (a dozen calls into Chipmunk, the read-out and the numeric integration) most of what
is left. This module holds both in C: ``uavarm_plant_forces`` is
:func:`~uavarm.sim.physics.step.plant_forces`; ``uavarm_step_forward`` is
:meth:`~uavarm.sim.physics.step.Physics.step` from the plant on, calling Chipmunk's own
functions through the addresses pymunk's cffi module gives
(:func:`~uavarm.sim.physics.planar.chipmunk_addresses`) where pymunk's ``Space.step`` has
nothing queued. The servos (Python objects) run between the step's read of the bodies and
this call. The kernel is built with cffi the first time a :class:`~uavarm.sim.physics.step
.Physics` is made and kept in a directory of compiled kernels (``build/sim-kernel`` of the
checkout, else ``uavarm-sim-kernel-<uid>`` in the temporary directory; ``$UAVARM_NATIVE_DIR``
overrides), under a name that hashes the source and the compiler flags, so an edit builds a
new one and never loads a stale one.

It computes the same numbers, not merely close ones: every expression is the Python one in
the same order of operations, doubles throughout, no contraction into fused multiply-adds,
the C library's ``sin`` and ``cos`` as Python's ``math`` calls them. The tests compare the
two bit for bit. Where the Python code would raise (a division by zero, the cosine of an
infinity) the kernel returns a non-zero status instead and the step runs the Python code,
which raises.

Without a C compiler, cffi or Python's headers, or with ``UAVARM_NATIVE=0``, :func:`kernel`
returns None and the step runs the Python code: the same flights, slower.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

# The constants' struct fields, in order (PlantConstants and the arm model give them).
FIELDS = (
    "mu0", "mu1", "mu2", "zm", "sfz", "jf", "m_arm", "isph", "irot1", "irot2",
    "m", "jx", "jy", "jz", "drag", "cz", "g",
)  # fmt: skip
OUTPUTS = 16  # the length of plant_forces' tuple
STEP_OUTPUTS = 24  # uavarm_step_forward's
MAX_ROTORS = 16  # uavarm_px4_allocate's (more: the Python allocation)
CHIPMUNK_FIELDS = (
    "angle", "angular_velocity", "velocity", "position", "set_force", "set_torque",
    "space_step", "space", "uav", "link",
)  # fmt: skip

CDEF = """
struct uavarm_plant {
    double mu0, mu1, mu2, zm, sfz, jf, m_arm, isph, irot1, irot2;
    double m, jx, jy, jz, drag, cz, g;
};
int uavarm_plant_forces(const struct uavarm_plant *k, double roll, double yaw,
    double ang_u, double w_u, double omx, double omz, double th1, double th2, double dth1,
    double dth2, double vcx, double vcz, double vy, double thrust, double tbx, double tby,
    double tbz, double tau1, double tau2, double *out);
typedef struct { double x, y; } uavarm_vect;
struct uavarm_chipmunk {
    double (*angle)(void *);
    double (*angular_velocity)(void *);
    uavarm_vect (*velocity)(void *);
    uavarm_vect (*position)(void *);
    void (*set_force)(void *, uavarm_vect);
    void (*set_torque)(void *, double);
    void (*space_step)(void *, double);
    void *space, *uav, *link;
};
int uavarm_step_forward(const struct uavarm_chipmunk *cm, const struct uavarm_plant *k,
    double roll, double yaw, double ang_u, double w_u, double omx, double omz, double th1,
    double th2, double dth1, double dth2, double vcx, double vcz, double vy, double thrust,
    double tbx, double tby, double tbz, double tau1, double tau2, double y, double dt,
    double *out);
void uavarm_step_read(const struct uavarm_chipmunk *cm, double *out);
struct uavarm_px4_alloc {
    int n;
    double cols[4][16];
    double x[16], y[16], skm[16];
    double f;
    double units[4];
};
int uavarm_px4_allocate(const struct uavarm_px4_alloc *a, double roll, double pitch,
    double yaw, double thrust, double *out);
"""

# Each block follows its Python original line by line (sim/physics/step.py plant_forces,
# sim/physics/armdyn.py accelerations, _solve_spd5 and planar_loads_cs).
SOURCE = r"""
#include <math.h>

struct uavarm_plant {
    double mu0, mu1, mu2, zm, sfz, jf, m_arm, isph, irot1, irot2;
    double m, jx, jy, jz, drag, cz, g;
};

/* armdyn._solve_spd5; 0, or 1 where Python divides by zero. */
static int solve_spd5(const double *m, const double *b, double *x)
{
    double a00 = m[0], a01 = m[1], a02 = m[2], a03 = m[3], a04 = m[4];
    double a11 = m[5], a12 = m[6], a13 = m[7], a14 = m[8];
    double a22 = m[9], a23 = m[10], a24 = m[11], a33 = m[12], a34 = m[13], a44 = m[14];
    double b0 = b[0], b1 = b[1], b2 = b[2], b3 = b[3], b4 = b[4];
    if (!(a00 > 0.0))
        return 1;
    double l10 = a01 / a00, l20 = a02 / a00, l30 = a03 / a00, l40 = a04 / a00;
    a11 -= l10 * a01;
    a12 -= l10 * a02;
    a13 -= l10 * a03;
    a14 -= l10 * a04;
    a22 -= l20 * a02;
    a23 -= l20 * a03;
    a24 -= l20 * a04;
    a33 -= l30 * a03;
    a34 -= l30 * a04;
    a44 -= l40 * a04;
    b1 -= l10 * b0;
    b2 -= l20 * b0;
    b3 -= l30 * b0;
    b4 -= l40 * b0;
    if (a11 == 0.0)
        return 1;
    double l21 = a12 / a11, l31 = a13 / a11, l41 = a14 / a11;
    a22 -= l21 * a12;
    a23 -= l21 * a13;
    a24 -= l21 * a14;
    a33 -= l31 * a13;
    a34 -= l31 * a14;
    a44 -= l41 * a14;
    b2 -= l21 * b1;
    b3 -= l31 * b1;
    b4 -= l41 * b1;
    if (a22 == 0.0)
        return 1;
    double l32 = a23 / a22, l42 = a24 / a22;
    a33 -= l32 * a23;
    a34 -= l32 * a24;
    a44 -= l42 * a24;
    b3 -= l32 * b2;
    b4 -= l42 * b2;
    if (a33 == 0.0)
        return 1;
    double l43 = a34 / a33;
    a44 -= l43 * a34;
    b4 -= l43 * b3;
    if (a44 == 0.0)
        return 1;
    double x4 = b4 / a44;
    double x3 = (b3 - a34 * x4) / a33;
    double x2 = (b2 - a23 * x3 - a24 * x4) / a22;
    double x1 = (b1 - a12 * x2 - a13 * x3 - a14 * x4) / a11;
    double x0 = (b0 - a01 * x1 - a02 * x2 - a03 * x3 - a04 * x4) / a00;
    x[0] = x0;
    x[1] = x1;
    x[2] = x2;
    x[3] = x3;
    x[4] = x4;
    return 0;
}

/* armdyn.accelerations: acc = (a_w x, y, z, dOmega x, y, z, ddth1, ddth2). */
static int accelerations(const struct uavarm_plant *k, const double *r, double ox,
    double oy, double oz, double dth1, double dth2, double c1, double s1, double c2,
    double s2, const double *force_w, double tbx, double tby, double tbz, double tau1,
    double tau2, double *acc)
{
    const double g_mps2 = k->g;
    const double ux = c1 * s2, uy = s1 * s2, uz = c2;
    const double u1x = -s1 * s2, u1y = c1 * s2;
    const double u2x = c1 * c2, u2y = s1 * c2, u2z = -s2;
    const double a2x = -s1, a2y = c1;
    const double vx = u1x * dth1 + u2x * dth2;
    const double vy = u1y * dth1 + u2y * dth2;
    const double vz = u2z * dth2;
    const double qa = dth1 * dth1, qb = 2.0 * dth1 * dth2, qc = dth2 * dth2;
    const double wx = -c1 * s2 * qa - s1 * c2 * qb - c1 * s2 * qc;
    const double wy = -s1 * s2 * qa + c1 * c2 * qb - s1 * s2 * qc;
    const double wz = -c2 * qc;
    const double mu0 = k->mu0, mu1 = k->mu1, mu2 = k->mu2, zm = k->zm;
    const double ma = k->m_arm;
    const double mt = k->m + ma;
    const double sx = mu1 * ux, sy = mu1 * uy, sz = k->sfz + mu0 * zm + mu1 * uz;
    const double px = mu2 * ux, py = mu2 * uy, pz = mu1 * zm + mu2 * uz;
    const double pxx = mu2 * ux * ux, pyy = mu2 * uy * uy;
    const double pzz = mu0 * zm * zm + 2.0 * mu1 * zm * uz + mu2 * uz * uz;
    const double tr = pxx + pyy + pzz;
    const double jf = k->jf;
    const double ijxx = tr - pxx + jf, ijyy = tr - pyy + jf, ijzz = tr - pzz;
    const double ijxy = -mu2 * ux * uy;
    const double ijxz = -(mu1 * zm * ux + mu2 * ux * uz);
    const double ijyz = -(mu1 * zm * uy + mu2 * uy * uz);
    const double isph = k->isph;
    const double irot = k->irot2;
    const double lxx = isph + irot * s1 * s1, lyy = isph + irot * c1 * c1, lzz = isph;
    const double lxy = -irot * s1 * c1;
    const double gbx = -g_mps2 * r[6], gby = -g_mps2 * r[7], gbz = -g_mps2 * r[8];
    const double hvx = 2.0 * (oy * vz - oz * vy) + wx;
    const double hvy = 2.0 * (oz * vx - ox * vz) + wy;
    const double hvz = 2.0 * (ox * vy - oy * vx) + wz;
    const double cx = oy * sz - oz * sy, cy = oz * sx - ox * sz, cz = ox * sy - oy * sx;
    const double oosx = oy * cz - oz * cy, oosy = oz * cx - ox * cz, oosz = ox * cy - oy * cx;
    const double cpx = oy * pz - oz * py, cpy = oz * px - ox * pz, cpz = ox * py - oy * px;
    const double oopx = oy * cpz - oz * cpy, oopy = oz * cpx - ox * cpz;
    const double oopz = ox * cpy - oy * cpx;
    const double jox = ijxx * ox + ijxy * oy + ijxz * oz;
    const double joy = ijxy * ox + ijyy * oy + ijyz * oz;
    const double joz = ijxz * ox + ijyz * oy + ijzz * oz;
    const double wrx = -s1 * dth2, wry = c1 * dth2, wrz = dth1;
    const double d12 = dth1 * dth2;
    const double bax = -c1 * d12 + (oy * wrz - oz * wry);
    const double bay = -s1 * d12 + (oz * wrx - ox * wrz);
    const double baz = ox * wry - oy * wrx;
    const double wlx = ox + wrx, wly = oy + wry, wlz = oz + wrz;
    const double iwx = lxx * wlx + lxy * wly;
    const double iwy = lxy * wlx + lyy * wly;
    const double iwz = lzz * wlz;
    const double tvx = lxx * bax + lxy * bay + (wly * iwz - wlz * iwy);
    const double tvy = lxy * bax + lyy * bay + (wlz * iwx - wlx * iwz);
    const double tvz = lzz * baz + (wlx * iwy - wly * iwx);
    const double fbx = r[0] * force_w[0] + r[3] * force_w[1] + r[6] * force_w[2];
    const double fby = r[1] * force_w[0] + r[4] * force_w[1] + r[7] * force_w[2];
    const double fbz = r[2] * force_w[0] + r[5] * force_w[1] + r[8] * force_w[2];
    const double rlx = mt * gbx + fbx - oosx - mu1 * hvx;
    const double rly = mt * gby + fby - oosy - mu1 * hvy;
    const double rlz = mt * gbz + fbz - oosz - mu1 * hvz;
    const double n0x = -(sy * gbz - sz * gby) + (oy * joz - oz * joy) + (py * hvz - pz * hvy)
        + tvx;
    const double n0y = -(sz * gbx - sx * gbz) + (oz * jox - ox * joz) + (pz * hvx - px * hvz)
        + tvy;
    const double n0z = -(sx * gby - sy * gbx) + (ox * joy - oy * jox) + (px * hvy - py * hvx)
        + tvz;
    const double gvx = -mu1 * gbx + oopx + mu2 * hvx;
    const double gvy = -mu1 * gby + oopy + mu2 * hvy;
    const double gvz = -mu1 * gbz + oopz + mu2 * hvz;
    const double q10 = u1x * gvx + u1y * gvy + tvz;
    const double q20 = u2x * gvx + u2y * gvy + u2z * gvz + a2x * tvx + a2y * tvy;
    const double jx = k->jx, jy = k->jy, jz = k->jz;
    if (mt == 0.0)
        return 1;
    const double im = 1.0 / mt;
    const double k_mu = mu1 * im;
    const double ss = sx * sx + sy * sy + sz * sz;
    double m[15], b[5], x[5];
    m[0] = jx + ijxx + lxx - (ss - sx * sx) * im;
    m[5] = jy + ijyy + lyy - (ss - sy * sy) * im;
    m[9] = jz + ijzz + lzz - (ss - sz * sz) * im;
    m[1] = ijxy + lxy + sx * sy * im;
    m[2] = ijxz + sx * sz * im;
    m[6] = ijyz + sy * sz * im;
    m[3] = -pz * u1y - k_mu * (-sz * u1y);
    m[7] = pz * u1x - k_mu * (sz * u1x);
    m[10] = px * u1y - py * u1x + lzz - k_mu * (sx * u1y - sy * u1x);
    m[4] = (py * u2z - pz * u2y) + lxx * a2x + lxy * a2y - k_mu * (sy * u2z - sz * u2y);
    m[8] = (pz * u2x - px * u2z) + lxy * a2x + lyy * a2y - k_mu * (sz * u2x - sx * u2z);
    m[11] = (px * u2y - py * u2x) - k_mu * (sx * u2y - sy * u2x);
    const double mu_eff = mu2 - mu1 * k_mu;
    m[12] = mu_eff * s2 * s2 + lzz + k->irot1;
    m[13] = 0.0;
    m[14] = mu_eff + lxx * a2x * a2x + 2.0 * lxy * a2x * a2y + lyy * a2y * a2y;
    b[0] = tbx - (jz - jy) * oy * oz - n0x - (sy * rlz - sz * rly) * im;
    b[1] = tby - (jx - jz) * oz * ox - n0y - (sz * rlx - sx * rlz) * im;
    b[2] = tbz - (jy - jx) * ox * oy - n0z - (sx * rly - sy * rlx) * im;
    b[3] = tau1 - q10 - k_mu * (u1x * rlx + u1y * rly);
    b[4] = tau2 - q20 - k_mu * (u2x * rlx + u2y * rly + u2z * rlz);
    if (solve_spd5(m, b, x))
        return 1;
    const double dx = x[0], dy = x[1], dz = x[2], t1 = x[3], t2 = x[4];
    const double hx = hvx + u1x * t1 + u2x * t2;
    const double hy = hvy + u1y * t1 + u2y * t2;
    const double hz = hvz + u2z * t2;
    const double dsx = dy * sz - dz * sy, dsy = dz * sx - dx * sz, dsz = dx * sy - dy * sx;
    const double abx = (rlx - dsx - mu1 * (hx - hvx)) * im;
    const double aby = (rly - dsy - mu1 * (hy - hvy)) * im;
    const double abz = (rlz - dsz - mu1 * (hz - hvz)) * im;
    acc[0] = r[0] * abx + r[1] * aby + r[2] * abz;
    acc[1] = r[3] * abx + r[4] * aby + r[5] * abz;
    acc[2] = r[6] * abx + r[7] * aby + r[8] * abz;
    acc[3] = dx;
    acc[4] = dy;
    acc[5] = dz;
    acc[6] = t1;
    acc[7] = t2;
    return 0;
}

/* armdyn.planar_loads_cs: loads = (f_x, f_z world, n_y, q2). */
static void planar_loads(const struct uavarm_plant *k, double cp, double sp, double c2,
    double s2, double omega_y, double dth2, double acc_x_w, double acc_z_w, double domega_y,
    double ddth2, double *loads)
{
    const double g_mps2 = k->g;
    const double azg = acc_z_w + g_mps2;
    const double agx = cp * acc_x_w - sp * azg;
    const double agz = sp * acc_x_w + cp * azg;
    const double mu0 = k->mu0, mu1 = k->mu1, mu2 = k->mu2, zm = k->zm;
    const double sx = mu1 * s2;
    const double sz = k->sfz + mu0 * zm + mu1 * c2;
    const double px = mu2 * s2;
    const double pz = mu1 * zm + mu2 * c2;
    const double vx = c2 * dth2, vz = -s2 * dth2;
    const double d2 = dth2 * dth2;
    const double hx = 2.0 * omega_y * vz + c2 * ddth2 - s2 * d2;
    const double hz = -2.0 * omega_y * vx - s2 * ddth2 - c2 * d2;
    const double oy2 = omega_y * omega_y;
    const double ma = k->m_arm;
    const double fx = ma * agx + domega_y * sz - oy2 * sx + mu1 * hx;
    const double fz = ma * agz - domega_y * sx - oy2 * sz + mu1 * hz;
    const double jyy = mu2 + mu0 * zm * zm + 2.0 * mu1 * zm * c2 + k->jf;
    const double link = (k->isph + k->irot2) * (domega_y + ddth2);
    const double ny = sz * agx - sx * agz + jyy * domega_y + pz * hx - px * hz + link;
    const double gx = mu1 * agx + domega_y * pz - oy2 * px + mu2 * hx;
    const double gz = mu1 * agz - domega_y * px - oy2 * pz + mu2 * hz;
    const double q2 = c2 * gx - s2 * gz + link;
    loads[0] = cp * fx + sp * fz;
    loads[1] = -sp * fx + cp * fz;
    loads[2] = ny;
    loads[3] = q2;
}

/* step.plant_forces; 0, or non-zero where the Python code raises. */
static int plant_forces(const struct uavarm_plant *k, double roll, double yaw,
    double ang_u, double w_u, double omx, double omz, double th1, double th2, double dth1,
    double dth2, double vcx, double vcz, double vy, double thrust, double tbx, double tby,
    double tbz, double tau1, double tau2, double *out)
{
    if (isinf(ang_u) || isinf(roll) || isinf(yaw) || isinf(th1) || isinf(th2))
        return 2; /* math.cos raises */
    const double g = k->g;
    const double m = k->m;
    const double cz = k->cz;
    const double ca = cos(ang_u), sa = sin(ang_u);
    const double vx = vcx + w_u * cz * ca;
    const double vz = vcz + w_u * cz * sa;
    const double cr = cos(roll), sr = sin(roll);
    const double cp = ca, sp = -sa;
    const double cy = cos(yaw), sy = sin(yaw);
    double r[9];
    r[0] = cy * cp;
    r[1] = cy * sp * sr - sy * cr;
    r[2] = cy * sp * cr + sy * sr;
    r[3] = sy * cp;
    r[4] = sy * sp * sr + cy * cr;
    r[5] = sy * sp * cr - cy * sr;
    r[6] = -sp;
    r[7] = cp * sr;
    r[8] = cp * cr;
    const double drag = k->drag;
    double force_w[3];
    force_w[0] = r[2] * thrust - drag * vx;
    force_w[1] = r[5] * thrust - drag * vy;
    force_w[2] = r[8] * thrust - drag * vz;
    const double c2 = cos(th2), s2 = sin(th2);
    double acc[8], loads[4];
    if (accelerations(k, r, omx, -w_u, omz, dth1, dth2, cos(th1), sin(th1), c2, s2, force_w,
            tbx, tby, tbz, tau1, tau2, acc))
        return 1;
    const double pax = acc[0], pay = acc[1], paz = acc[2];
    const double pdx = acc[3], pdy = acc[4], pdz = acc[5], ddth1 = acc[6], pddth2 = acc[7];
    planar_loads(k, cp, sp, c2, s2, -w_u, dth2, pax, paz, pdy, pddth2, loads);
    const double pfx = loads[0], pfz = loads[1], pny = loads[2], pq2 = loads[3];
    const double fxw = m * pax + pfx;
    const double fzw = m * (paz + g) + pfz;
    const double lever = cz * (sa * fzw + ca * fxw);
    out[0] = vx;
    out[1] = vz;
    out[2] = cr;
    out[3] = sr;
    out[4] = cp;
    out[5] = force_w[0];
    out[6] = force_w[1];
    out[7] = force_w[2];
    out[8] = pay;
    out[9] = pdx;
    out[10] = pdz;
    out[11] = ddth1;
    out[12] = fxw;
    out[13] = fzw;
    out[14] = lever - (k->jy * pdy + pny - pq2);
    out[15] = -pq2;
    return 0;
}

int uavarm_plant_forces(const struct uavarm_plant *k, double roll, double yaw,
    double ang_u, double w_u, double omx, double omz, double th1, double th2, double dth1,
    double dth2, double vcx, double vcz, double vy, double thrust, double tbx, double tby,
    double tbz, double tau1, double tau2, double *out)
{
    return plant_forces(k, roll, yaw, ang_u, w_u, omx, omz, th1, th2, dth1, dth2, vcx, vcz,
        vy, thrust, tbx, tby, tbz, tau1, tau2, out);
}

typedef struct { double x, y; } uavarm_vect;
struct uavarm_chipmunk {
    double (*angle)(void *);
    double (*angular_velocity)(void *);
    uavarm_vect (*velocity)(void *);
    uavarm_vect (*position)(void *);
    void (*set_force)(void *, uavarm_vect);
    void (*set_torque)(void *, double);
    void (*space_step)(void *, double);
    void *space, *uav, *link;
};

/* step.Physics.step's read of the bodies: out = ang_u, w_u, th2, dth2, vcx, vcz. */
void uavarm_step_read(const struct uavarm_chipmunk *cm, double *out)
{
    const double ang_u = cm->angle(cm->uav);
    const double w_u = cm->angular_velocity(cm->uav);
    const uavarm_vect v = cm->velocity(cm->uav);
    out[0] = ang_u;
    out[1] = w_u;
    out[2] = ang_u - cm->angle(cm->link);
    out[3] = w_u - cm->angular_velocity(cm->link);
    out[4] = v.x;
    out[5] = v.y;
}

/* step.Physics.step from the plant on: pymunk's inputs, its step, the read-out and the
   numeric integration. 0; 1 or 2 before anything is changed where the Python code raises
   (the caller runs it); 3 after pymunk's step where Python's cos raises on the UAV's angle.
   out: F_w x, y, z, vy, y, omega x, z, dth1, th1, roll, yaw, a_w x, y, z, dOmega x, y, z,
   ddth1, ddth2, then the snapshot's x, z, vx, vz, pitch. */
int uavarm_step_forward(const struct uavarm_chipmunk *cm, const struct uavarm_plant *k,
    double roll, double yaw, double ang_u, double w_u, double omx, double omz, double th1,
    double th2, double dth1, double dth2, double vcx, double vcz, double vy, double thrust,
    double tbx, double tby, double tbz, double tau1, double tau2, double y, double dt,
    double *out)
{
    double pl[16];
    int status = plant_forces(k, roll, yaw, ang_u, w_u, omx, omz, th1, th2, dth1, dth2, vcx,
        vcz, vy, thrust, tbx, tby, tbz, tau1, tau2, pl);
    if (status)
        return status;
    const double vx = pl[0], vz = pl[1], cr = pl[2], sr = pl[3], cp = pl[4];
    if (cp == 0.0 || dt == 0.0)
        return 1; /* tail / cp, x / dt */
    const double pay = pl[8], pdx = pl[9], pdz = pl[10], ddth1 = pl[11];
    out[0] = pl[5];
    out[1] = pl[6];
    out[2] = pl[7];
    uavarm_vect force = {pl[12], pl[13]};
    cm->set_force(cm->uav, force);
    cm->set_torque(cm->uav, pl[14]);
    cm->set_torque(cm->link, pl[15]);
    cm->space_step(cm->space, dt);
    const double ang_u1 = cm->angle(cm->uav);
    const double w_u1 = cm->angular_velocity(cm->uav);
    const double dth2_1 = w_u1 - cm->angular_velocity(cm->link);
    const uavarm_vect v = cm->velocity(cm->uav);
    if (isinf(ang_u1))
        return 3;
    const double cz = k->cz;
    const double vx1 = v.x + w_u1 * cz * cos(ang_u1);
    const double vz1 = v.y + w_u1 * cz * sin(ang_u1);
    const double ax = (vx1 - vx) / dt;
    const double az = (vz1 - vz) / dt;
    const double dwy = -(w_u1 - w_u) / dt;
    const double ddth2 = (dth2_1 - dth2) / dt;
    vy = vy + pay * dt;
    y = y + vy * dt;
    omx = omx + pdx * dt;
    omz = omz + pdz * dt;
    dth1 = dth1 + ddth1 * dt;
    th1 = th1 + dth1 * dt;
    const double qy = -w_u1;
    const double tail = qy * sr + omz * cr;
    roll = roll + (omx + tail * tan(-ang_u)) * dt;
    yaw = yaw + tail / cp * dt;
    const uavarm_vect p = cm->position(cm->uav);
    out[3] = vy;
    out[4] = y;
    out[5] = omx;
    out[6] = omz;
    out[7] = dth1;
    out[8] = th1;
    out[9] = roll;
    out[10] = yaw;
    out[11] = ax;
    out[12] = pay;
    out[13] = az;
    out[14] = pdx;
    out[15] = dwy;
    out[16] = pdz;
    out[17] = ddth1;
    out[18] = ddth2;
    out[19] = p.x;
    out[20] = p.y;
    out[21] = vx1;
    out[22] = vz1;
    out[23] = -ang_u1;
    return 0;
}

/* sim/control/allocation.py: Px4Allocation.allocate_values. */
#define UAVARM_MAX_ROTORS 16
struct uavarm_px4_alloc {
    int n;
    double cols[4][UAVARM_MAX_ROTORS]; /* roll, pitch, yaw, thrust mix columns */
    double x[UAVARM_MAX_ROTORS], y[UAVARM_MAX_ROTORS], skm[UAVARM_MAX_ROTORS];
    double f;
    double units[4];
};

/* min(u) and max(u) as Python's builtins compute them (the first of equals, NaN as found). */
static double py_min(const double *u, int n)
{
    double m = u[0];
    for (int i = 1; i < n; i++)
        if (u[i] < m)
            m = u[i];
    return m;
}

static double py_max(const double *u, int n)
{
    double m = u[0];
    for (int i = 1; i < n; i++)
        if (u[i] > m)
            m = u[i];
    return m;
}

/* allocation._desaturation_gain */
static double desaturation_gain(const double *u, const double *v, int n, double lo, double hi)
{
    double k_min = 0.0, k_max = 0.0;
    for (int i = 0; i < n; i++) {
        const double ui = u[i], vi = v[i];
        if (fabs(vi) < 1e-7)
            continue;
        if (ui < lo) {
            const double k = (lo - ui) / vi;
            if (k < k_min)
                k_min = k;
            if (k > k_max)
                k_max = k;
        }
        if (ui > hi) {
            const double k = (hi - ui) / vi;
            if (k < k_min)
                k_min = k;
            if (k > k_max)
                k_max = k;
        }
    }
    return k_min + k_max;
}

/* allocation._desaturate */
static void desaturate(double *u, const double *v, int n, double lo, double hi, int reduce_only)
{
    double gain = desaturation_gain(u, v, n, lo, hi);
    if (reduce_only && gain > 0.0)
        return;
    for (int i = 0; i < n; i++)
        u[i] += gain * v[i];
    gain = 0.5 * desaturation_gain(u, v, n, lo, hi);
    for (int i = 0; i < n; i++)
        u[i] += gain * v[i];
}

static int sat_sign(double miss)
{
    return miss > 1e-4 ? 1 : (miss < -1e-4 ? -1 : 0);
}

/* out: the n clipped commands, then torque x, y, z and thrust. Returns the saturation signs
   as (s_x + 1) + 3 (s_y + 1) + 9 (s_z + 1). */
int uavarm_px4_allocate(const struct uavarm_px4_alloc *a, double roll, double pitch,
    double yaw, double thrust, double *out)
{
    const int n = a->n;
    const double *cr = a->cols[0], *cp = a->cols[1], *cy = a->cols[2], *ct = a->cols[3];
    double u[UAVARM_MAX_ROTORS] = {0.0};
    for (int i = 0; i < n; i++)
        u[i] = cr[i] * roll + cp[i] * pitch + ct[i] * thrust;
    if (py_min(u, n) < 0.0 || py_max(u, n) > 1.0) {
        desaturate(u, ct, n, 0.0, 1.0, 1);
        desaturate(u, cr, n, 0.0, 1.0, 0);
        desaturate(u, cp, n, 0.0, 1.0, 0);
    }
    for (int i = 0; i < n; i++)
        u[i] = u[i] + cy[i] * yaw;
    const double yaw_hi = 1.0 + 0.15; /* MINIMUM_YAW_MARGIN */
    double lo = py_min(u, n), hi = py_max(u, n);
    if (lo < 0.0 || hi > yaw_hi) {
        desaturate(u, cy, n, 0.0, yaw_hi, 0);
        lo = py_min(u, n);
        hi = py_max(u, n);
    }
    if (lo < 0.0 || hi > 1.0) {
        desaturate(u, ct, n, 0.0, 1.0, 1);
        for (int i = 0; i < n; i++)
            u[i] = u[i] < 0.0 ? 0.0 : (u[i] > 1.0 ? 1.0 : u[i]);
    }
    const double f = a->f;
    double tx = 0.0, ty = 0.0, tz = 0.0, t = 0.0;
    for (int i = 0; i < n; i++) {
        const double fi = u[i] * f;
        tx += a->y[i] * fi;
        ty -= a->x[i] * fi;
        tz += a->skm[i] * fi;
        t += fi;
        out[i] = u[i];
    }
    out[n] = tx;
    out[n + 1] = ty;
    out[n + 2] = tz;
    out[n + 3] = t;
    const double *un = a->units;
    const int sx = sat_sign((roll * un[0] - tx) / un[0]);
    const int sy = sat_sign((pitch * un[1] - ty) / un[1]);
    const int sz = sat_sign((yaw * un[2] - tz) / un[2]);
    return (sx + 1) + 3 * (sy + 1) + 9 * (sz + 1);
}
"""

# Doubles as the Python code has them: no fused multiply-add (aarch64 and any -march with
# FMA would contract), no fast-math reassociation, no sin+cos folded into sincos. No warnings
# on the user's terminal (the source compiles clean with -Wall -Wextra).
CFLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math", "-fno-builtin", "-w")


@dataclass(frozen=True)
class Kernel:
    """The loaded kernel: ``lib.uavarm_plant_forces`` and cffi's ``ffi``."""

    ffi: Any
    lib: Any
    path: Path

    def constants(self, values: dict[str, float]) -> Any:
        """Return a ``struct uavarm_plant *`` holding ``values`` (every name of FIELDS)."""
        c = self.ffi.new("struct uavarm_plant *")
        for name in FIELDS:
            setattr(c, name, float(values[name]))
        return c

    def output(self) -> Any:
        """Return a buffer for one call's outputs (large enough for every function)."""
        return self.ffi.new(f"double[{max(OUTPUTS, STEP_OUTPUTS, MAX_ROTORS + 4)}]")

    def px4_allocation(
        self,
        cols: tuple[tuple[float, ...], ...],
        rotors: tuple[tuple[float, float, float], ...],
        f: float,
        units: tuple[float, ...],
    ) -> Any:
        """Return a ``struct uavarm_px4_alloc *`` (None past MAX_ROTORS rotors).

        ``cols``: the roll, pitch, yaw and thrust mix columns; ``rotors``: per rotor
        ``(x, y, spin * km)``; ``f``: a rotor's full thrust; ``units``: N m (N) per unit.
        """
        n = len(rotors)
        if not 0 < n <= MAX_ROTORS:
            return None
        a = self.ffi.new("struct uavarm_px4_alloc *")
        a.n = n
        for j in range(4):
            for i in range(n):
                a.cols[j][i] = cols[j][i]
        for i, (x, y, skm) in enumerate(rotors):
            a.x[i], a.y[i], a.skm[i] = x, y, skm
        a.f = f
        for j in range(4):
            a.units[j] = units[j]
        return a

    def chipmunk(self, addresses: dict[str, int]) -> Any:
        """Return a ``struct uavarm_chipmunk *`` from the addresses of CHIPMUNK_FIELDS.

        (``planar.chipmunk_addresses`` gives them; their objects must outlive it.)
        """
        c = self.ffi.new("struct uavarm_chipmunk *")
        for name in CHIPMUNK_FIELDS:
            setattr(c, name, self.ffi.cast(self.ffi.typeof(getattr(c, name)), addresses[name]))
        return c


_UNSET = object()
_loaded: Any = _UNSET


def module_name() -> str:
    """Name of the compiled module for this source and these flags."""
    h = hashlib.sha256()
    for part in (CDEF, SOURCE, " ".join(CFLAGS)):
        h.update(part.encode())
    return f"_uavarm_plant_{h.hexdigest()[:16]}"


def kernel_dir() -> Path:
    """Where compiled kernels are kept (see the module docstring)."""
    override = os.environ.get("UAVARM_NATIVE_DIR")
    if override:
        return Path(override)
    from uavarm.paths import checkout_root

    root = checkout_root()
    if root is not None and (root / "build").is_dir():
        return root / "build" / "sim-kernel"
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"uavarm-sim-kernel-{uid}"


def _suffix() -> str:
    return importlib.machinery.EXTENSION_SUFFIXES[0]


def _build(directory: Path, name: str) -> Path:
    """Compile the kernel into ``directory`` (atomically: concurrent builds are harmless)."""
    import cffi

    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    ffi.set_source(name, SOURCE, extra_compile_args=list(CFLAGS), libraries=["m"])
    directory.mkdir(parents=True, exist_ok=True)
    final = directory / f"{name}{_suffix()}"
    with tempfile.TemporaryDirectory(dir=directory, prefix=".build-") as tmp:
        built = Path(ffi.compile(tmpdir=tmp, verbose=False))
        os.replace(built, final)
    return final


def _load(path: Path, name: str) -> Kernel:
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    if spec is None:
        raise ImportError(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return Kernel(mod.ffi, mod.lib, path)


def kernel() -> Kernel | None:
    """Return the compiled kernel, building it when needed; None when it cannot be had.

    The outcome is kept for the process (one build attempt). ``UAVARM_NATIVE=0`` turns the
    kernel off (the step then runs the Python code).
    """
    global _loaded
    if os.environ.get("UAVARM_NATIVE", "1").strip() == "0":
        return None
    if _loaded is not _UNSET:
        return _loaded  # type: ignore[no-any-return]
    name = module_name()
    try:
        directory = kernel_dir()
        path = directory / f"{name}{_suffix()}"
        if not path.is_file():
            path = _build(directory, name)
        _loaded = _load(path, name)
    except Exception as exc:  # no compiler, no cffi, no headers, unwritable directory
        log.info("physics kernel not available (%s); the step runs in Python", exc)
        _loaded = None
    return _loaded  # type: ignore[no-any-return]
