"""The simulator's own multibody model of the arm under the UAV (independent of host/firmware).

The arm is a set of point masses and one link-fixed inertia, exact for the thesis's geometry:

- fixed to the UAV: the base and first link ``m1`` (at ``l1/2`` below B) and one sixth of the
  second link at M (``l1`` below B);
- on the second link (direction ``u`` from M, thesis eq. 3): two thirds of the link at
  ``l2/2`` and one sixth of it plus the payload at ``l2``. A thin uniform rod and these three
  lumps have the same mass, first and second moments (Simpson's rule is exact for
  quadratics), so they are the same rigid body;
- link-fixed inertia: the payload sphere ``2/5 m r^2`` (isotropic) and the joint-2 servo's
  rotor inertia reflected through the 8/3 stage, about the joint-2 axis;
- the joint-1 rotor inertia acts on the joint only (a 238:1 gear: its reaction on the UAV is
  1/238 of that).

Generalized accelerations are ``[a_w (world linear acceleration of B), dOmega (body), ddth1,
ddth2]``. :func:`arm_loads` returns the arm's generalized inertial-plus-gravity forces for
given accelerations (affine in them): the body-frame force ``f`` and moment ``n`` about B the
UAV must apply to the arm, and the joint torques ``q1``, ``q2`` the servos must apply. The
arm's wrench on the UAV is ``(-f, -n)``. :func:`predict` solves the same equations
for all accelerations of the UAV and the joints (the numeric part's prediction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.config import ArmParams
from uavarm.sim.physics.rotation import Mat3, Vec3

# A symmetric 3x3 tensor as (xx, yy, zz, xy, xz, yz).
Sym3 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class ArmMasses:
    """Lumped-mass description of the arm (see the module docstring)."""

    l1_m: float
    l2_m: float
    base_kg: float
    base_z_m: float
    root_kg: float
    mid_kg: float
    tip_kg: float
    payload_kg: float
    sphere_inertia_kgm2: float
    rotor1_inertia_kgm2: float
    rotor2_inertia_kgm2: float

    @property
    def total_kg(self) -> float:
        """Mass of everything below the UAV."""
        return self.base_kg + self.root_kg + self.mid_kg + self.tip_kg

    @property
    def link_kg(self) -> float:
        """Mass of link 2 without the payload."""
        return self.root_kg + self.mid_kg + (self.tip_kg - self.payload_kg)

    def with_payload(self, payload_kg: float, radius_m: float = 0.0) -> ArmMasses:
        """Return the same arm carrying another payload (attach / detach)."""
        rod_tip = self.tip_kg - self.payload_kg
        return ArmMasses(
            self.l1_m,
            self.l2_m,
            self.base_kg,
            self.base_z_m,
            self.root_kg,
            self.mid_kg,
            rod_tip + payload_kg,
            payload_kg,
            0.4 * payload_kg * radius_m * radius_m,
            self.rotor1_inertia_kgm2,
            self.rotor2_inertia_kgm2,
        )


def arm_masses(
    arm: ArmParams,
    payload_kg: float | None = None,
    rotor1_inertia_kgm2: float = 0.0,
    rotor2_inertia_kgm2: float = 0.0,
) -> ArmMasses:
    """Lumped masses for an arm; rotor inertias are at the joints (after any gear stage)."""
    m3 = arm.m3_kg if payload_kg is None else payload_kg
    m2 = arm.m2_kg
    return ArmMasses(
        l1_m=arm.l1_m,
        l2_m=arm.l2_m,
        base_kg=arm.m1_kg,
        base_z_m=-0.5 * arm.l1_m,
        root_kg=m2 / 6.0,
        mid_kg=2.0 * m2 / 3.0,
        tip_kg=m2 / 6.0 + m3,
        payload_kg=m3,
        sphere_inertia_kgm2=0.4 * m3 * arm.payload_radius_m**2,
        rotor1_inertia_kgm2=rotor1_inertia_kgm2,
        rotor2_inertia_kgm2=rotor2_inertia_kgm2,
    )


@dataclass(frozen=True)
class ArmLoads:
    """Generalized forces of the arm (body frame B; see :func:`arm_loads`)."""

    f_b: Vec3  # force the UAV applies to the arm at B (N)
    n_b: Vec3  # moment about B the UAV applies to the arm (N m)
    q1_nm: float  # torque joint 1 must apply to the link
    q2_nm: float  # torque joint 2 must apply to the link


class _Kin:
    """Joint kinematics: direction u, its partials, velocity and velocity-product terms."""

    __slots__ = ("a2", "j", "l", "p", "s", "u", "u1", "u2", "v", "w", "wrel", "wrel_dot_vp")

    def __init__(self, th1: float, th2: float, dth1: float, dth2: float) -> None:
        c1, s1 = math.cos(th1), math.sin(th1)
        c2, s2 = math.cos(th2), math.sin(th2)
        self.u = (c1 * s2, s1 * s2, c2)
        self.u1 = (-s1 * s2, c1 * s2, 0.0)  # du/dth1 = e_z x u
        self.u2 = (c1 * c2, s1 * c2, -s2)  # du/dth2 = a2 x u
        self.a2 = (-s1, c1, 0.0)  # joint-2 axis in B
        self.v = (
            self.u1[0] * dth1 + self.u2[0] * dth2,
            self.u1[1] * dth1 + self.u2[1] * dth2,
            self.u2[2] * dth2,
        )
        # Velocity-product part of u'': d2u/dth1^2 th1'^2 + 2 d2u/dth1dth2 th1' th2' - u th2'^2.
        a = dth1 * dth1
        b = 2.0 * dth1 * dth2
        c = dth2 * dth2
        self.w = (
            -c1 * s2 * a - s1 * c2 * b - c1 * s2 * c,
            -s1 * s2 * a + c1 * c2 * b - s1 * s2 * c,
            -c2 * c,
        )
        self.wrel = (-s1 * dth2, c1 * dth2, dth1)  # th1' e_z + th2' a2
        # d(a2)/dt th2' = th1' th2' (e_z x a2) = th1' th2' (-c1, -s1, 0).
        self.wrel_dot_vp = (-c1 * dth1 * dth2, -s1 * dth1 * dth2, 0.0)
        # Mass properties, filled by ArmModel.config.
        self.s: Vec3 = (0.0, 0.0, 0.0)
        self.p: Vec3 = (0.0, 0.0, 0.0)
        self.j: Sym3 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.l: Sym3 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class ArmModel:
    """Evaluates the arm's loads for one mass description (cheap to rebuild on payload change)."""

    def __init__(self, masses: ArmMasses) -> None:
        self.m = masses
        zm = -masses.l1_m
        self.zm = zm
        self.mu0 = masses.mid_kg + masses.tip_kg
        self.mu1 = masses.l2_m * (0.5 * masses.mid_kg + masses.tip_kg)
        self.mu2 = masses.l2_m**2 * (0.25 * masses.mid_kg + masses.tip_kg)
        self.m_arm = masses.total_kg
        # Fixed points lie on the z axis of B.
        self.sfz = masses.base_kg * masses.base_z_m + masses.root_kg * zm
        self.jf = masses.base_kg * masses.base_z_m**2 + masses.root_kg * zm * zm

    # -- mass properties ------------------------------------------------------------------
    def config(self, th1: float, th2: float, dth1: float, dth2: float) -> _Kin:
        """Kinematics and mass properties of one joint state."""
        k = _Kin(th1, th2, dth1, dth2)
        k.s = self.first_moment(k)
        k.p = self._p(k)
        k.j = self.inertia(k)
        k.l = self.link_inertia(k)
        return k

    def first_moment(self, k: _Kin) -> Vec3:
        """S = sum m rho (kg m), body frame."""
        u = k.u
        return (self.mu1 * u[0], self.mu1 * u[1], self.sfz + self.mu0 * self.zm + self.mu1 * u[2])

    def _p(self, k: _Kin) -> Vec3:
        u = k.u
        return (self.mu2 * u[0], self.mu2 * u[1], self.mu1 * self.zm + self.mu2 * u[2])

    def inertia(self, k: _Kin) -> tuple[float, float, float, float, float, float]:
        """Point-mass inertia about B: (xx, yy, zz, xy, xz, yz), products as tensor entries."""
        ux, uy, uz = k.u
        mu0, mu1, mu2, zm = self.mu0, self.mu1, self.mu2, self.zm
        pxx = mu2 * ux * ux
        pyy = mu2 * uy * uy
        pzz = mu0 * zm * zm + 2.0 * mu1 * zm * uz + mu2 * uz * uz
        pxy = mu2 * ux * uy
        pxz = mu1 * zm * ux + mu2 * ux * uz
        pyz = mu1 * zm * uy + mu2 * uy * uz
        tr = pxx + pyy + pzz
        jf = self.jf
        return (tr - pxx + jf, tr - pyy + jf, tr - pzz, -pxy, -pxz, -pyz)

    def link_inertia(self, k: _Kin) -> tuple[float, float, float, float, float, float]:
        """Link-fixed inertia (sphere + joint-2 rotor about a2), same layout."""
        i = self.m.sphere_inertia_kgm2
        j = self.m.rotor2_inertia_kgm2
        ax, ay, _ = k.a2
        return (i + j * ax * ax, i + j * ay * ay, i, j * ax * ay, 0.0, 0.0)

    def linear_momentum_b(
        self, th: tuple[float, float, float, float], vel_b: Vec3, omega_b: Vec3
    ) -> Vec3:
        """Return the arm's linear momentum (body axes) for B's velocity ``vel_b`` (body axes)."""
        k = self.config(*th)
        sx, sy, sz = k.s
        ox, oy, oz = omega_b
        ma, mu1 = self.m_arm, self.mu1
        return (
            ma * vel_b[0] + (oy * sz - oz * sy) + mu1 * k.v[0],
            ma * vel_b[1] + (oz * sx - ox * sz) + mu1 * k.v[1],
            ma * vel_b[2] + (ox * sy - oy * sx) + mu1 * k.v[2],
        )

    # -- loads ----------------------------------------------------------------------------
    def loads(
        self,
        r: Mat3,
        omega_b: Vec3,
        th: tuple[float, float, float, float],
        acc_w: Vec3,
        domega_b: Vec3,
        ddth1: float,
        ddth2: float,
        g_mps2: float,
    ) -> ArmLoads:
        """Generalized forces for a state ``th = (th1, th2, dth1, dth2)`` and accelerations."""
        k = self.config(*th)
        return self._loads(k, r, omega_b, acc_w, domega_b, ddth1, ddth2, g_mps2)

    def _loads(
        self,
        k: _Kin,
        r: Mat3,
        om: Vec3,
        acc_w: Vec3,
        dom: Vec3,
        ddth1: float,
        ddth2: float,
        g: float,
    ) -> ArmLoads:
        # Body-frame linear acceleration of B minus gravity: A - g_b = R^T (a_w - g_w).
        ax, ay, az = acc_w[0], acc_w[1], acc_w[2] + g
        agx = r[0] * ax + r[3] * ay + r[6] * az
        agy = r[1] * ax + r[4] * ay + r[7] * az
        agz = r[2] * ax + r[5] * ay + r[8] * az
        sx, sy, sz = k.s
        px, py, pz = k.p
        ox, oy, oz = om
        dx, dy, dz = dom
        vx, vy, vz = k.v
        u1, u2, w = k.u1, k.u2, k.w
        # h = 2 Omega x v + U thdd + w (the link's relative acceleration per unit distance).
        hx = 2.0 * (oy * vz - oz * vy) + u1[0] * ddth1 + u2[0] * ddth2 + w[0]
        hy = 2.0 * (oz * vx - ox * vz) + u1[1] * ddth1 + u2[1] * ddth2 + w[1]
        hz = 2.0 * (ox * vy - oy * vx) + u2[2] * ddth2 + w[2]
        # Omega x (Omega x S) and dOmega x S.
        cx, cy, cz = oy * sz - oz * sy, oz * sx - ox * sz, ox * sy - oy * sx
        ma = self.m_arm
        mu1 = self.mu1
        fx = ma * agx + (dy * sz - dz * sy) + (oy * cz - oz * cy) + mu1 * hx
        fy = ma * agy + (dz * sx - dx * sz) + (oz * cx - ox * cz) + mu1 * hy
        fz = ma * agz + (dx * sy - dy * sx) + (ox * cy - oy * cx) + mu1 * hz
        jxx, jyy, jzz, jxy, jxz, jyz = k.j
        # J dOmega + Omega x J Omega.
        jdx = jxx * dx + jxy * dy + jxz * dz
        jdy = jxy * dx + jyy * dy + jyz * dz
        jdz = jxz * dx + jyz * dy + jzz * dz
        jox = jxx * ox + jxy * oy + jxz * oz
        joy = jxy * ox + jyy * oy + jyz * oz
        joz = jxz * ox + jyz * oy + jzz * oz
        nx = (sy * agz - sz * agy) + jdx + (oy * joz - oz * joy) + (py * hz - pz * hy)
        ny = (sz * agx - sx * agz) + jdy + (oz * jox - ox * joz) + (pz * hx - px * hz)
        nz = (sx * agy - sy * agx) + jdz + (ox * joy - oy * jox) + (px * hy - py * hx)
        # Link-fixed inertia: tau_L = I alpha_L + omega_L x I omega_L.
        wr = k.wrel
        wv = k.wrel_dot_vp
        a2 = k.a2
        alx = dx + a2[0] * ddth2 + wv[0] + (oy * wr[2] - oz * wr[1])
        aly = dy + a2[1] * ddth2 + wv[1] + (oz * wr[0] - ox * wr[2])
        alz = dz + ddth1 + wv[2] + (ox * wr[1] - oy * wr[0])
        lxx, lyy, lzz, lxy, lxz, lyz = k.l
        wlx, wly, wlz = ox + wr[0], oy + wr[1], oz + wr[2]
        iwx = lxx * wlx + lxy * wly + lxz * wlz
        iwy = lxy * wlx + lyy * wly + lyz * wlz
        iwz = lxz * wlx + lyz * wly + lzz * wlz
        tlx = lxx * alx + lxy * aly + lxz * alz + (wly * iwz - wlz * iwy)
        tly = lxy * alx + lyy * aly + lyz * alz + (wlz * iwx - wlx * iwz)
        tlz = lxz * alx + lyz * aly + lzz * alz + (wlx * iwy - wly * iwx)
        nx += tlx
        ny += tly
        nz += tlz
        # Joint torques: U_j . [mu1 (A - g) + dOmega x p + Omega x (Omega x p) + mu2 h] + axis.
        mu2 = self.mu2
        cpx, cpy, cpz = oy * pz - oz * py, oz * px - ox * pz, ox * py - oy * px
        gx = mu1 * agx + (dy * pz - dz * py) + (oy * cpz - oz * cpy) + mu2 * hx
        gy = mu1 * agy + (dz * px - dx * pz) + (oz * cpx - ox * cpz) + mu2 * hy
        gz = mu1 * agz + (dx * py - dy * px) + (ox * cpy - oy * cpx) + mu2 * hz
        q1 = u1[0] * gx + u1[1] * gy + tlz + self.m.rotor1_inertia_kgm2 * ddth1
        q2 = u2[0] * gx + u2[1] * gy + u2[2] * gz + a2[0] * tlx + a2[1] * tly
        return ArmLoads((fx, fy, fz), (nx, ny, nz), q1, q2)


@dataclass(frozen=True)
class Prediction:
    """Accelerations of the whole UAV + arm for one state, and the arm's loads with them."""

    acc_w: Vec3  # world linear acceleration of B
    domega_b: Vec3  # body angular acceleration
    ddth1: float
    ddth2: float
    loads: ArmLoads


def predict(
    model: ArmModel,
    r: Mat3,
    omega_b: Vec3,
    th: tuple[float, float, float, float],
    uav_mass_kg: float,
    uav_inertia: Vec3,
    force_w: Vec3,
    torque_b: Vec3,
    joint_torque_nm: tuple[float, float],
    g_mps2: float,
) -> Prediction:
    """Solve the floating-base equations of the UAV with the arm for all accelerations.

    Unknowns: the UAV's linear acceleration, its angular acceleration and both joints'.
    Equations: Newton for the UAV (``m a = m g + F - R f``), Euler about B
    (``J dOmega + Omega x J Omega = tau - n``) and the joints (``q_j = tau_j``), with ``f``,
    ``n``, ``q`` the arm's loads of :meth:`ArmModel.loads`. The linear acceleration is
    eliminated first (its block is ``M_total I``), leaving a 5x5 symmetric positive definite
    system in ``[dOmega, ddth1, ddth2]``. ``force_w``: external forces on the UAV except
    gravity (thrust, drag); ``torque_b``: rotor torques; ``joint_torque_nm``: servo torques.
    """
    a = predict_values(
        model, r, omega_b, th, uav_mass_kg, uav_inertia, force_w, torque_b, joint_torque_nm,
        g_mps2,
    )  # fmt: skip
    return Prediction(
        (a[0], a[1], a[2]),
        (a[3], a[4], a[5]),
        a[6],
        a[7],
        ArmLoads((a[8], a[9], a[10]), (a[11], a[12], a[13]), a[14], a[15]),
    )


def predict_values(
    model: ArmModel,
    r: Mat3,
    omega_b: Vec3,
    th: tuple[float, float, float, float],
    uav_mass_kg: float,
    uav_inertia: Vec3,
    force_w: Vec3,
    torque_b: Vec3,
    joint_torque_nm: tuple[float, float],
    g_mps2: float,
) -> tuple[float, ...]:
    """:func:`predict` as one flat tuple.

    ``(a_w x, y, z, dOmega x, y, z, ddth1, ddth2, f x, y, z, n x, y, z, q1, q2)``: the
    accelerations of :func:`accelerations` and the arm's loads with them
    (:meth:`ArmModel.loads`).
    """
    th1, th2, dth1, dth2 = th
    a = accelerations(
        model, r, omega_b[0], omega_b[1], omega_b[2], dth1, dth2,
        math.cos(th1), math.sin(th1), math.cos(th2), math.sin(th2),
        uav_mass_kg, uav_inertia, force_w, torque_b, joint_torque_nm[0], joint_torque_nm[1],
        g_mps2,
    )  # fmt: skip
    loads = model.loads(r, omega_b, th, (a[0], a[1], a[2]), (a[3], a[4], a[5]), a[6], a[7], g_mps2)
    f, n = loads.f_b, loads.n_b
    return (*a, f[0], f[1], f[2], n[0], n[1], n[2], loads.q1_nm, loads.q2_nm)


def accelerations(
    model: ArmModel,
    r: Mat3,
    ox: float,
    oy: float,
    oz: float,
    dth1: float,
    dth2: float,
    c1: float,
    s1: float,
    c2: float,
    s2: float,
    uav_mass_kg: float,
    uav_inertia: Vec3,
    force_w: Vec3,
    torque_b: Vec3,
    tau1: float,
    tau2: float,
    g_mps2: float,
) -> tuple[float, float, float, float, float, float, float, float]:
    """Return the accelerations of :func:`predict` (the step's path: floats in and out).

    ``(a_w x, y, z, dOmega x, y, z, ddth1, ddth2)`` for body rates ``ox, oy, oz``, joint rates
    ``dth1, dth2``, ``c1, s1, c2, s2`` the cosines and sines of the joint angles, and the servo
    torques ``tau1, tau2``.
    """
    ux, uy, uz = c1 * s2, s1 * s2, c2
    u1x, u1y = -s1 * s2, c1 * s2  # U1 = e_z x u (z = 0)
    u2x, u2y, u2z = c1 * c2, s1 * c2, -s2  # U2 = a2 x u
    a2x, a2y = -s1, c1  # joint-2 axis (z = 0)
    vx = u1x * dth1 + u2x * dth2
    vy = u1y * dth1 + u2y * dth2
    vz = u2z * dth2
    qa, qb, qc = dth1 * dth1, 2.0 * dth1 * dth2, dth2 * dth2
    wx = -c1 * s2 * qa - s1 * c2 * qb - c1 * s2 * qc
    wy = -s1 * s2 * qa + c1 * c2 * qb - s1 * s2 * qc
    wz = -c2 * qc
    mu0, mu1, mu2, zm = model.mu0, model.mu1, model.mu2, model.zm
    ma = model.m_arm
    mt = uav_mass_kg + ma
    sx, sy, sz = mu1 * ux, mu1 * uy, model.sfz + mu0 * zm + mu1 * uz
    px, py, pz = mu2 * ux, mu2 * uy, mu1 * zm + mu2 * uz
    pxx, pyy = mu2 * ux * ux, mu2 * uy * uy
    pzz = mu0 * zm * zm + 2.0 * mu1 * zm * uz + mu2 * uz * uz
    tr = pxx + pyy + pzz
    jf = model.jf
    ijxx, ijyy, ijzz = tr - pxx + jf, tr - pyy + jf, tr - pzz
    ijxy = -mu2 * ux * uy
    ijxz = -(mu1 * zm * ux + mu2 * ux * uz)
    ijyz = -(mu1 * zm * uy + mu2 * uy * uz)
    isph = model.m.sphere_inertia_kgm2
    irot = model.m.rotor2_inertia_kgm2
    # Link-fixed inertia L = isph I + irot a2 a2^T (its xz, yz entries are zero).
    lxx, lyy, lzz, lxy = isph + irot * s1 * s1, isph + irot * c1 * c1, isph, -irot * s1 * c1
    # Gravity in B.
    gbx, gby, gbz = -g_mps2 * r[6], -g_mps2 * r[7], -g_mps2 * r[8]
    # Velocity-product part of the link's relative acceleration per unit length.
    hvx = 2.0 * (oy * vz - oz * vy) + wx
    hvy = 2.0 * (oz * vx - ox * vz) + wy
    hvz = 2.0 * (ox * vy - oy * vx) + wz
    # Omega x (Omega x S), Omega x (Omega x p), Omega x J_a Omega.
    cx, cy, cz = oy * sz - oz * sy, oz * sx - ox * sz, ox * sy - oy * sx
    oosx, oosy, oosz = oy * cz - oz * cy, oz * cx - ox * cz, ox * cy - oy * cx
    cpx, cpy, cpz = oy * pz - oz * py, oz * px - ox * pz, ox * py - oy * px
    oopx, oopy, oopz = oy * cpz - oz * cpy, oz * cpx - ox * cpz, ox * cpy - oy * cpx
    jox = ijxx * ox + ijxy * oy + ijxz * oz
    joy = ijxy * ox + ijyy * oy + ijyz * oz
    joz = ijxz * ox + ijyz * oy + ijzz * oz
    # Link-fixed inertia velocity terms: L (wrel_dot_vp + Omega x wrel) + w_L x L w_L.
    wrx, wry, wrz = -s1 * dth2, c1 * dth2, dth1
    d12 = dth1 * dth2
    bax = -c1 * d12 + (oy * wrz - oz * wry)
    bay = -s1 * d12 + (oz * wrx - ox * wrz)
    baz = ox * wry - oy * wrx
    wlx, wly, wlz = ox + wrx, oy + wry, oz + wrz
    iwx = lxx * wlx + lxy * wly
    iwy = lxy * wlx + lyy * wly
    iwz = lzz * wlz
    tvx = lxx * bax + lxy * bay + (wly * iwz - wlz * iwy)
    tvy = lxy * bax + lyy * bay + (wlz * iwx - wlx * iwz)
    tvz = lzz * baz + (wlx * iwy - wly * iwx)
    # r_lin = M g_b + F_b - Omega x (Omega x S) - mu1 h_v (the linear row's right side).
    fbx = r[0] * force_w[0] + r[3] * force_w[1] + r[6] * force_w[2]
    fby = r[1] * force_w[0] + r[4] * force_w[1] + r[7] * force_w[2]
    fbz = r[2] * force_w[0] + r[5] * force_w[1] + r[8] * force_w[2]
    rlx = mt * gbx + fbx - oosx - mu1 * hvx
    rly = mt * gby + fby - oosy - mu1 * hvy
    rlz = mt * gbz + fbz - oosz - mu1 * hvz
    # n0 (arm moment at zero unknowns, without the S x A term) and q_j0.
    n0x = -(sy * gbz - sz * gby) + (oy * joz - oz * joy) + (py * hvz - pz * hvy) + tvx
    n0y = -(sz * gbx - sx * gbz) + (oz * jox - ox * joz) + (pz * hvx - px * hvz) + tvy
    n0z = -(sx * gby - sy * gbx) + (ox * joy - oy * jox) + (px * hvy - py * hvx) + tvz
    gvx = -mu1 * gbx + oopx + mu2 * hvx
    gvy = -mu1 * gby + oopy + mu2 * hvy
    gvz = -mu1 * gbz + oopz + mu2 * hvz
    q10 = u1x * gvx + u1y * gvy + tvz
    q20 = u2x * gvx + u2y * gvy + u2z * gvz + a2x * tvx + a2y * tvy
    jx, jy, jz = uav_inertia
    im = 1.0 / mt
    k_mu = mu1 * im
    # M_OO = J + J_a + L - (|S|^2 I - S S^T) / M.
    ss = sx * sx + sy * sy + sz * sz
    m00 = jx + ijxx + lxx - (ss - sx * sx) * im
    m11 = jy + ijyy + lyy - (ss - sy * sy) * im
    m22 = jz + ijzz + lzz - (ss - sz * sz) * im
    m01 = ijxy + lxy + sx * sy * im
    m02 = ijxz + sx * sz * im
    m12 = ijyz + sy * sz * im
    # M_Oj = p x U_j + L axis_j - (mu1 / M) S x U_j.
    m03 = -pz * u1y - k_mu * (-sz * u1y)
    m13 = pz * u1x - k_mu * (sz * u1x)
    m23 = px * u1y - py * u1x + lzz - k_mu * (sx * u1y - sy * u1x)
    m04 = (py * u2z - pz * u2y) + lxx * a2x + lxy * a2y - k_mu * (sy * u2z - sz * u2y)
    m14 = (pz * u2x - px * u2z) + lxy * a2x + lyy * a2y - k_mu * (sz * u2x - sx * u2z)
    m24 = (px * u2y - py * u2x) - k_mu * (sx * u2y - sy * u2x)
    # M_jk = (mu2 - mu1^2 / M) U_j . U_k + axis_j . L axis_k (+ the joint-1 rotor).
    mu_eff = mu2 - mu1 * k_mu
    m33 = mu_eff * s2 * s2 + lzz + model.m.rotor1_inertia_kgm2
    m34 = 0.0  # U1 . U2 = 0, e_z . L a2 = 0
    m44 = mu_eff + lxx * a2x * a2x + 2.0 * lxy * a2x * a2y + lyy * a2y * a2y
    b0 = torque_b[0] - (jz - jy) * oy * oz - n0x - (sy * rlz - sz * rly) * im
    b1 = torque_b[1] - (jx - jz) * oz * ox - n0y - (sz * rlx - sx * rlz) * im
    b2 = torque_b[2] - (jy - jx) * ox * oy - n0z - (sx * rly - sy * rlx) * im
    b3 = tau1 - q10 - k_mu * (u1x * rlx + u1y * rly)
    b4 = tau2 - q20 - k_mu * (u2x * rlx + u2y * rly + u2z * rlz)
    dx, dy, dz, t1, t2 = _solve_spd5(
        (m00, m01, m02, m03, m04, m11, m12, m13, m14, m22, m23, m24, m33, m34, m44),
        (b0, b1, b2, b3, b4),
    )
    # Body linear acceleration A = (r_lin - dOmega x S - mu1 U thdd) / M.
    hx = hvx + u1x * t1 + u2x * t2
    hy = hvy + u1y * t1 + u2y * t2
    hz = hvz + u2z * t2
    dsx, dsy, dsz = dy * sz - dz * sy, dz * sx - dx * sz, dx * sy - dy * sx
    abx = (rlx - dsx - mu1 * (hx - hvx)) * im
    aby = (rly - dsy - mu1 * (hy - hvy)) * im
    abz = (rlz - dsz - mu1 * (hz - hvz)) * im
    awx = r[0] * abx + r[1] * aby + r[2] * abz
    awy = r[3] * abx + r[4] * aby + r[5] * abz
    awz = r[6] * abx + r[7] * aby + r[8] * abz
    return (awx, awy, awz, dx, dy, dz, t1, t2)


def planar_loads(
    model: ArmModel,
    pitch_rad: float,
    omega_y: float,
    th2: float,
    dth2: float,
    acc_x_w: float,
    acc_z_w: float,
    domega_y: float,
    ddth2: float,
    g_mps2: float,
) -> tuple[float, float, float, float]:
    """Return the loads of the same arm held in the x-z plane (joint 1 at 0, no roll or yaw).

    What pymunk's planar arm produces: ``(f_x, f_z)`` in the world frame, ``n_y`` and
    ``q2``. Equal to :meth:`ArmModel.loads` with those arguments, with the terms that vanish
    in the plane left out (it runs every step).
    """
    return planar_loads_cs(
        model, math.cos(pitch_rad), math.sin(pitch_rad), math.cos(th2), math.sin(th2),
        omega_y, dth2, acc_x_w, acc_z_w, domega_y, ddth2, g_mps2,
    )  # fmt: skip


def planar_loads_cs(
    model: ArmModel,
    cp: float,
    sp: float,
    c2: float,
    s2: float,
    omega_y: float,
    dth2: float,
    acc_x_w: float,
    acc_z_w: float,
    domega_y: float,
    ddth2: float,
    g_mps2: float,
) -> tuple[float, float, float, float]:
    """:func:`planar_loads` with the pitch's and joint 2's cosine and sine given (the step's)."""
    m = model.m
    azg = acc_z_w + g_mps2
    agx = cp * acc_x_w - sp * azg
    agz = sp * acc_x_w + cp * azg
    mu0, mu1, mu2, zm = model.mu0, model.mu1, model.mu2, model.zm
    sx = mu1 * s2
    sz = model.sfz + mu0 * zm + mu1 * c2
    px = mu2 * s2
    pz = mu1 * zm + mu2 * c2
    vx, vz = c2 * dth2, -s2 * dth2
    d2 = dth2 * dth2
    hx = 2.0 * omega_y * vz + c2 * ddth2 - s2 * d2
    hz = -2.0 * omega_y * vx - s2 * ddth2 - c2 * d2
    oy2 = omega_y * omega_y
    ma = model.m_arm
    fx = ma * agx + domega_y * sz - oy2 * sx + mu1 * hx
    fz = ma * agz - domega_y * sx - oy2 * sz + mu1 * hz
    jyy = mu2 + mu0 * zm * zm + 2.0 * mu1 * zm * c2 + model.jf
    link = (m.sphere_inertia_kgm2 + m.rotor2_inertia_kgm2) * (domega_y + ddth2)
    ny = sz * agx - sx * agz + jyy * domega_y + pz * hx - px * hz + link
    gx = mu1 * agx + domega_y * pz - oy2 * px + mu2 * hx
    gz = mu1 * agz - domega_y * px - oy2 * pz + mu2 * hz
    q2 = c2 * gx - s2 * gz + link
    return (cp * fx + sp * fz, -sp * fx + cp * fz, ny, q2)


def _solve_spd5(m: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    """Solve a 5x5 symmetric positive definite system by an unrolled LDL^T factorisation.

    ``m`` holds the upper triangle row by row (m00, m01, .., m04, m11, .., m44).
    """
    a00, a01, a02, a03, a04, a11, a12, a13, a14, a22, a23, a24, a33, a34, a44 = m
    b0, b1, b2, b3, b4 = b
    if not a00 > 0.0:
        raise ZeroDivisionError("mass matrix is not positive definite")
    # Eliminate column 0.
    l10, l20, l30, l40 = a01 / a00, a02 / a00, a03 / a00, a04 / a00
    a11 -= l10 * a01
    a12 -= l10 * a02
    a13 -= l10 * a03
    a14 -= l10 * a04
    a22 -= l20 * a02
    a23 -= l20 * a03
    a24 -= l20 * a04
    a33 -= l30 * a03
    a34 -= l30 * a04
    a44 -= l40 * a04
    b1 -= l10 * b0
    b2 -= l20 * b0
    b3 -= l30 * b0
    b4 -= l40 * b0
    # Column 1.
    l21, l31, l41 = a12 / a11, a13 / a11, a14 / a11
    a22 -= l21 * a12
    a23 -= l21 * a13
    a24 -= l21 * a14
    a33 -= l31 * a13
    a34 -= l31 * a14
    a44 -= l41 * a14
    b2 -= l21 * b1
    b3 -= l31 * b1
    b4 -= l41 * b1
    # Column 2.
    l32, l42 = a23 / a22, a24 / a22
    a33 -= l32 * a23
    a34 -= l32 * a24
    a44 -= l42 * a24
    b3 -= l32 * b2
    b4 -= l42 * b2
    # Column 3.
    l43 = a34 / a33
    a44 -= l43 * a34
    b4 -= l43 * b3
    x4 = b4 / a44
    x3 = (b3 - a34 * x4) / a33
    x2 = (b2 - a23 * x3 - a24 * x4) / a22
    x1 = (b1 - a12 * x2 - a13 * x3 - a14 * x4) / a11
    x0 = (b0 - a01 * x1 - a02 * x2 - a03 * x3 - a04 * x4) / a00
    return (x0, x1, x2, x3, x4)
