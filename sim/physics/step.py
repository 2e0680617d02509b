"""The whole physics step: pymunk in the x-z plane, numeric out of plane, servos, rotors.

One fixed step ``dt`` (``[sim] physics_rate_hz``, default 500 Hz) does, in order:

1. rotors: first-order lag from the commanded thrust and body torques to the applied ones;
2. servos: each XL-320 controller reads its horn (from the joint state through the joint's
   gear stage) and returns its motor torque (``VirtualXL320.step_driven``);
3. numeric part (:func:`uavarm.sim.physics.armdyn.predict`): the floating-base rigid-body
   equations of the UAV with the arm (thesis eq. 16-19 / 21-24, with the arm's loads from
   the simulator's own multibody model) give every acceleration of this step; y, roll, yaw
   and joint 1 are integrated from them;
4. pymunk: thrust and drag (x, z), the pitch torque, the joint-2 motor torque on the link
   and its reaction on the UAV, and the out-of-plane correction (below), then one step;
5. integration of the numeric states (semi-implicit Euler, like pymunk's).

pymunk's link always lies in the x-z plane (it is the arm at ``theta1 = 0``). What a
non-zero joint 1 or the UAV's roll/yaw motion changes in x, z, pitch and on joint 2 is the
difference between the arm model's loads for the true 3-D state and for that planar state,
both at the predicted accelerations; this difference is added to pymunk's bodies. It is
exactly zero for a planar motion, where the x/z/pitch disturbance comes from pymunk alone.
The 3-D loads in that difference cancel against the equations the prediction solves, so the
step applies what is left (the forces that give the predicted accelerations, the planar arm's
loads on top) without evaluating them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from uavarm.config import ArmParams, JointParams
from uavarm.sim.physics import native
from uavarm.sim.physics.armdyn import (
    ArmLoads,
    ArmModel,
    accelerations,
    arm_masses,
    planar_loads_cs,
)
from uavarm.sim.physics.planar import (
    BodyState,
    PlanarPhysics,
    chipmunk_addresses,
    space_stepper,
)
from uavarm.sim.physics.rotation import Mat3, Vec3, mul_mtv, mul_mv, rot_zyx
from uavarm.sim.scenario.params import G_MPS2, UavParams
from uavarm.sim.servos.servo import VirtualXL320
from uavarm.sim.servos.xl320 import CENTER_TICK, tick_to_rad

HORN_CENTER_RAD = tick_to_rad(CENTER_TICK)


def joint_to_horn_rad(joint: JointParams, joint_rad: float) -> float:
    """Servo horn angle (0 at tick 0) for a joint angle, through the joint's gear stage."""
    return HORN_CENTER_RAD + joint.direction * joint.gear_ratio * (joint_rad - joint.center_rad)


def horn_to_joint_rad(joint: JointParams, horn_rad: float) -> float:
    """Joint angle for a servo horn angle."""
    return joint.center_rad + (horn_rad - HORN_CENTER_RAD) / (joint.direction * joint.gear_ratio)


@dataclass(frozen=True)
class TrueState:
    """Ground truth of the UAV and the arm at one instant (world W, body B)."""

    t_s: float
    pos_w_m: Vec3
    vel_w_mps: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    omega_b_rad_s: Vec3
    theta1_rad: float
    theta2_rad: float
    dtheta1_rad_s: float
    dtheta2_rad_s: float
    payload_kg: float


@dataclass(frozen=True)
class TrueWrench:
    """The arm's true wrench on the UAV: force at B and moment about B, body frame."""

    force_b_n: Vec3
    torque_b_nm: Vec3
    joint_torque_nm: tuple[float, float]


@dataclass(frozen=True)
class PlantConstants:
    """What :func:`plant_forces` needs besides the state: the arm model and the vehicle."""

    model: ArmModel
    uav_mass_kg: float
    inertia: Vec3
    drag_n_per_mps: float
    cog_z_m: float  # the pymunk UAV body's centre of gravity in B (z)
    g_mps2: float

    def values(self) -> dict[str, float]:
        """Return the compiled kernel's constants by ``native.FIELDS`` name."""
        a = self.model
        return {
            "mu0": a.mu0, "mu1": a.mu1, "mu2": a.mu2, "zm": a.zm, "sfz": a.sfz, "jf": a.jf,
            "m_arm": a.m_arm, "isph": a.m.sphere_inertia_kgm2,
            "irot1": a.m.rotor1_inertia_kgm2, "irot2": a.m.rotor2_inertia_kgm2,
            "m": self.uav_mass_kg, "jx": self.inertia[0], "jy": self.inertia[1],
            "jz": self.inertia[2], "drag": self.drag_n_per_mps, "cz": self.cog_z_m,
            "g": self.g_mps2,
        }  # fmt: skip


def plant_forces(
    k: PlantConstants,
    roll: float,
    yaw: float,
    ang_u: float,
    w_u: float,
    omx: float,
    omz: float,
    th1: float,
    th2: float,
    dth1: float,
    dth2: float,
    vcx: float,
    vcz: float,
    vy: float,
    thrust: float,
    tbx: float,
    tby: float,
    tbz: float,
    tau1: float,
    tau2: float,
) -> tuple[float, ...]:
    """Return the numeric part of one step: the accelerations and what pymunk's bodies get.

    State: roll, yaw, pymunk's UAV angle ``ang_u`` (``-pitch``) and rate ``w_u``, the body
    rates ``omx, omz``, the joints, the pymunk UAV's centre-of-gravity velocity ``vcx, vcz``
    and the numeric ``vy``; inputs: the applied thrust and rotor torques, the servo torques.

    Returns ``(vx, vz, cos roll, sin roll, cos pitch, F_w x, y, z, a_w y, dOmega x, z,
    ddth1, pymunk UAV force x, z, its torque, the link's torque)``: B's in-plane velocity,
    what the Euler rates reuse, the rotors' force (thrust + drag, world), the predicted
    accelerations the numeric states integrate, and pymunk's inputs.
    """
    model = k.model
    g = k.g_mps2
    m = k.uav_mass_kg
    cz = k.cog_z_m
    ca, sa = math.cos(ang_u), math.sin(ang_u)
    vx = vcx + w_u * cz * ca  # pymunk's velocity is the cog's; add omega x (B - cog)
    vz = vcz + w_u * cz * sa
    # Body -> world rotation (rotation.rot_zyx inline; cos/sin of the pitch are those of
    # pymunk's angle, whose sign it flips).
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = ca, -sa
    cy, sy = math.cos(yaw), math.sin(yaw)
    r = (
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
    drag = k.drag_n_per_mps
    force_w = (
        r[2] * thrust - drag * vx,
        r[5] * thrust - drag * vy,
        r[8] * thrust - drag * vz,
    )
    c2, s2 = math.cos(th2), math.sin(th2)
    # Every acceleration of the 3-D system for this step.
    pax, pay, paz, pdx, pdy, pdz, ddth1, pddth2 = accelerations(
        model, r, omx, -w_u, omz, dth1, dth2, math.cos(th1), math.sin(th1), c2, s2,
        m, k.inertia, force_w, (tbx, tby, tbz), tau1, tau2, g,
    )  # fmt: skip
    # What pymunk's planar arm lacks is the difference between the arm's loads for the true
    # 3-D state and for the same arm held in the x-z plane, both at the predicted
    # accelerations (zero for a planar motion; no explicit lag, so no artificial coupling).
    # Added to the rotors' force and torque, the 3-D loads cancel against the equations the
    # prediction solves (m a = m g + F - R f, Euler's about B, q2 = tau2), which leaves
    # pymunk's UAV the force and the torque that give it the predicted accelerations with
    # the planar arm's loads on it, and the link the planar arm's joint-2 torque.
    pfx, pfz, pny, pq2 = planar_loads_cs(
        model, cp, sp, c2, s2, -w_u, dth2, pax, paz, pdy, pddth2, g
    )
    # pymunk torques are about -y: a torque about +y enters with a minus sign. The force
    # acts at B, not at the centre of gravity: add (B - cog) x F (pymunk resets forces
    # after each step, so these are assignments).
    fxw = m * pax + pfx
    fzw = m * (paz + g) + pfz
    lever = cz * (sa * fzw + ca * fxw)
    return (
        vx, vz, cr, sr, cp, force_w[0], force_w[1], force_w[2], pay, pdx, pdz, ddth1,
        fxw, fzw, lever - (k.inertia[1] * pdy + pny - pq2), -pq2,
    )  # fmt: skip


class Physics:
    """UAV + arm + servos, advanced by fixed steps.

    Parameters
    ----------
    uav, arm
        Vehicle and arm parameters.
    servos
        The two virtual XL-320s driving joint 1 and joint 2 (in that order).
    dt_s
        Physics step.
    iterations
        pymunk solver iterations.
    servo_sync_every
        Steps between the servos' register syncs (their controllers run every step).
    g_mps2
        Gravity (tests use 0 for free floating).
    theta_rad
        Initial joint angles (joint 1, joint 2).
    """

    def __init__(
        self,
        uav: UavParams,
        arm: ArmParams,
        servos: tuple[VirtualXL320, VirtualXL320],
        dt_s: float,
        iterations: int = 20,
        theta_rad: tuple[float, float] = (0.0, math.pi),
        servo_sync_every: int = 1,
        g_mps2: float = G_MPS2,
    ) -> None:
        self.uav_params = uav
        self.servo_sync_every = max(1, servo_sync_every)
        self.arm_params = arm
        self.servos = servos
        self.joints = (arm.joint1, arm.joint2)
        self.dt_s = dt_s
        self.g = g_mps2
        self.uav_mass_kg = uav.mass_kg
        self.inertia = uav.inertia_kgm2
        rotor = servos[0].dynamics.params.rotor_inertia_kgm2
        rotor2 = servos[1].dynamics.params.rotor_inertia_kgm2
        self._rotor_j = (
            rotor * arm.joint1.gear_ratio**2,
            rotor2 * arm.joint2.gear_ratio**2,
        )
        self.masses = arm_masses(arm, None, *self._rotor_j)
        self.model = ArmModel(self.masses)
        self.planar = PlanarPhysics(
            uav.mass_kg,
            self.inertia[1],
            self.masses,
            (0.0, uav.start_altitude_m),
            0.0,
            theta_rad[1],
            self.g,
            iterations,
        )
        self._cog_z = self.planar.uav.center_of_gravity.y
        # Constants and handles of the hot loop.
        self._uav = BodyState(self.planar.uav)
        self._link = BodyState(self.planar.link)
        self._space_step = space_stepper(self.planar.space)
        self._alpha = 1.0 - math.exp(-dt_s / uav.motor_time_constant_s)
        self._max_thrust = uav.max_thrust_n
        self._drag = uav.drag_n_per_mps
        # The numeric part compiled (physics/native.py), when it can be had: the same numbers.
        kern = native.kernel()
        self._kernel = kern
        self._cplant: Any = None if kern is None else kern.lib.uavarm_plant_forces
        self._cout: Any = None if kern is None else kern.output()
        self._unpack: Any = None if kern is None else kern.ffi.unpack
        self._consts = self._plant_constants()
        # And the rest of the step but the servos, calling Chipmunk itself, when pymunk's
        # internals are where pymunk 7 keeps them (physics/native.py).
        cm = chipmunk_addresses(self.planar.space, self.planar.uav, self.planar.link)
        self._cstep: Any = None
        self._cread: Any = None
        self._cchipmunk: Any = None
        self._cin: Any = None
        self._space_queues: tuple[Any, ...] = ()
        if kern is not None and cm is not None:
            self._cchipmunk = kern.chipmunk(cm[0])
            self._space_queues = cm[1]
            self._cstep = kern.lib.uavarm_step_forward
            self._cread = kern.lib.uavarm_step_read
            self._cin = kern.output()
        j1, j2 = arm.joint1, arm.joint2
        self._g1 = j1.direction * j1.gear_ratio
        self._g2 = j2.direction * j2.gear_ratio
        self._h1 = HORN_CENTER_RAD - self._g1 * j1.center_rad
        self._h2 = HORN_CENTER_RAD - self._g2 * j2.center_rad
        # Servo steps with and without the register sync (bound once).
        self._sync_step = (servos[0].step_driven, servos[1].step_driven)
        self._fast_step = (servos[0].dynamics.step_driven, servos[1].dynamics.step_driven)
        self.t_s = 0.0
        self.steps = 0
        # Numeric states.
        self.y_m = 0.0
        self.vy_mps = 0.0
        self.roll_rad = 0.0
        self.yaw_rad = 0.0
        self.omega_x = 0.0
        self.omega_z = 0.0
        self.theta1 = theta_rad[0]
        self.dtheta1 = 0.0
        # Applied rotor thrust and torques (after the rotor lag).
        self.thrust_n = 0.0
        self.torque_b = (0.0, 0.0, 0.0)
        # Last step's accelerations (in-plane from pymunk, out-of-plane from the solver).
        self.acc_w = (0.0, 0.0, 0.0)
        self.domega_b = (0.0, 0.0, 0.0)
        self.ddtheta = (0.0, 0.0)
        self.joint_torque_nm = (0.0, 0.0)
        # External force on the UAV (thrust + drag, world) applied over the last step.
        self.last_force_w: Vec3 = (0.0, 0.0, 0.0)
        for servo, joint, angle in zip(servos, self.joints, theta_rad, strict=True):
            servo.set_horn_angle_rad(joint_to_horn_rad(joint, angle))
        p = self.planar.uav.position
        # The truth after the last step, for the sensors: x, y, z, vx, vy, vz, roll, pitch, yaw.
        self.snapshot = (p.x, 0.0, p.y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    # -- state ----------------------------------------------------------------------------
    @property
    def pitch_rad(self) -> float:
        """Pitch (pymunk's UAV angle, sign-flipped)."""
        return -self._uav.angle()

    @property
    def rotation(self) -> Mat3:
        """Body -> world rotation."""
        return rot_zyx(self.roll_rad, self.pitch_rad, self.yaw_rad)

    @property
    def omega_b(self) -> Vec3:
        """Body angular velocity."""
        return (self.omega_x, -self._uav.angular_velocity(), self.omega_z)

    @property
    def theta2(self) -> float:
        """Joint-2 angle."""
        return self._uav.angle() - self._link.angle()  # as PlanarPhysics.theta2

    def true_state(self) -> TrueState:
        """Ground truth now."""
        p = self._uav.position()
        vx, vz = self.planar.b_velocity()
        return TrueState(
            self.t_s,
            (p.x, self.y_m, p.y),
            (vx, self.vy_mps, vz),
            self.roll_rad,
            self.pitch_rad,
            self.yaw_rad,
            self.omega_b,
            self.theta1,
            self.theta2,
            self.dtheta1,
            self._uav.angular_velocity() - self._link.angular_velocity(),
            self.masses.payload_kg,
        )

    def true_wrench(self) -> TrueWrench:
        """Return the arm's wrench from the model at the last step's state and accelerations."""
        loads = self._loads_now()
        f, n = loads.f_b, loads.n_b
        return TrueWrench((-f[0], -f[1], -f[2]), (-n[0], -n[1], -n[2]), self.joint_torque_nm)

    def _loads_now(self) -> ArmLoads:
        uav, link = self._uav, self._link
        th2_rate = uav.angular_velocity() - link.angular_velocity()
        th = (self.theta1, uav.angle() - link.angle(), self.dtheta1, th2_rate)
        return self.model.loads(
            self.rotation,
            self.omega_b,
            th,
            self.acc_w,
            self.domega_b,
            self.ddtheta[0],
            self.ddtheta[1],
            self.g,
        )

    def end_effector_w_m(self) -> Vec3:
        """End-effector position in the world frame (thesis eq. 3 through frames M, B, W)."""
        th1, th2 = self.theta1, self.theta2
        l2 = self.masses.l2_m
        e_b = (
            l2 * math.cos(th1) * math.sin(th2),
            l2 * math.sin(th1) * math.sin(th2),
            -self.masses.l1_m + l2 * math.cos(th2),
        )
        e_w = mul_mv(self.rotation, e_b)
        p = self._uav.position()
        return (p.x + e_w[0], self.y_m + e_w[1], p.y + e_w[2])

    def linear_momentum_w(self) -> Vec3:
        """Linear momentum of the whole 3-D system (UAV + arm) from the state (world)."""
        r = self.rotation
        s = self.true_state()
        v_b = mul_mtv(r, s.vel_w_mps)
        th = (s.theta1_rad, s.theta2_rad, s.dtheta1_rad_s, s.dtheta2_rad_s)
        arm_b = self.model.linear_momentum_b(th, v_b, s.omega_b_rad_s)
        arm_w = mul_mv(r, arm_b)
        m = self.uav_mass_kg
        return tuple(m * s.vel_w_mps[i] + arm_w[i] for i in range(3))  # type: ignore[return-value]

    @property
    def total_mass_kg(self) -> float:
        """UAV + arm + payload."""
        return self.uav_mass_kg + self.masses.total_kg

    # -- events ---------------------------------------------------------------------------
    def set_payload(self, mass_kg: float, radius_m: float = 0.0, at_rest: bool = True) -> None:
        """Attach a payload (``mass_kg > 0``; picked up at rest) or release it (0)."""
        self.masses = self.masses.with_payload(max(0.0, mass_kg), radius_m)
        self.model = ArmModel(self.masses)
        self._consts = self._plant_constants()
        if mass_kg > 0.0:
            self.planar.attach_payload(mass_kg, self.masses.sphere_inertia_kgm2, at_rest)
        else:
            self.planar.detach_payload()

    def _plant_constants(self) -> PlantConstants:
        k = PlantConstants(
            self.model, self.uav_mass_kg, self.inertia, self._drag, self._cog_z, self.g
        )
        self._cconsts: Any = None if self._kernel is None else self._kernel.constants(k.values())
        return k

    # -- stepping -------------------------------------------------------------------------
    def trim(self, thrust_n: float) -> None:
        """Start with the rotors already at a thrust (a trimmed hover, no spin-up)."""
        self.thrust_n = thrust_n

    def step(self, thrust_cmd_n: float, torque_cmd_b: Vec3) -> None:
        """Advance by one physics step under commanded thrust and body torques."""
        dt = self.dt_s
        alpha = self._alpha
        thrust_cmd = thrust_cmd_n if thrust_cmd_n > 0.0 else 0.0
        if thrust_cmd > self._max_thrust:
            thrust_cmd = self._max_thrust
        t = self.thrust_n + (thrust_cmd - self.thrust_n) * alpha
        self.thrust_n = t
        tb = self.torque_b
        self.torque_b = tb = (
            tb[0] + (torque_cmd_b[0] - tb[0]) * alpha,
            tb[1] + (torque_cmd_b[1] - tb[1]) * alpha,
            tb[2] + (torque_cmd_b[2] - tb[2]) * alpha,
        )
        uav = self._uav
        link = self._link
        cread = self._cread
        if cread is not None:
            cread(self._cchipmunk, self._cin)
            ang_u, w_u, th2, dth2, vcx, vcz = self._unpack(self._cin, 6)
        else:
            ang_u = uav.angle()
            w_u = uav.angular_velocity()
            th2 = ang_u - link.angle()
            dth2 = w_u - link.angular_velocity()
            v = uav.velocity()
            vcx, vcz = v.x, v.y
        # Servo torques at the joints (horn torque through the gear stage). The servos'
        # register sync (command in, present values out) runs every few steps, their
        # controllers every step; bus instructions refresh the registers themselves.
        g1, g2 = self._g1, self._g2
        if self.steps % self.servo_sync_every == 0:
            step1, step2 = self._sync_step
        else:
            step1, step2 = self._fast_step
        th1 = self.theta1
        dth1 = self.dtheta1
        horn1 = step1(dt, self._h1 + g1 * th1, g1 * dth1)
        horn2 = step2(dt, self._h2 + g2 * th2, g2 * dth2)
        tau1 = g1 * horn1
        tau2 = g2 * horn2
        self.joint_torque_nm = (tau1, tau2)
        omx, omz = self.omega_x, self.omega_z
        vy = self.vy_mps
        roll, yaw = self.roll_rad, self.yaw_rad
        cstep = self._cstep
        if cstep is not None and not any(self._space_queues):
            status = cstep(
                self._cchipmunk, self._cconsts, roll, yaw, ang_u, w_u, omx, omz, th1, th2,
                dth1, dth2, vcx, vcz, vy, t, tb[0], tb[1], tb[2], tau1, tau2, self.y_m, dt,
                self._cout,
            )  # fmt: skip
            if status == 0:
                (fwx, fwy, fwz, vy, y, omx, omz, dth1, th1, roll, yaw, ax, pay, az, pdx, dwy,
                 pdz, ddth1, ddth2, px, pz, vx1, vz1, pitch1) = self._unpack(
                    self._cout, 24
                )  # fmt: skip
                self.last_force_w = (fwx, fwy, fwz)
                self.vy_mps = vy
                self.y_m = y
                self.omega_x = omx
                self.omega_z = omz
                self.dtheta1 = dth1
                self.theta1 = th1
                self.roll_rad = roll
                self.yaw_rad = yaw
                self.acc_w = (ax, pay, az)
                self.domega_b = (pdx, dwy, pdz)
                self.ddtheta = (ddth1, ddth2)
                self.snapshot = (px, y, pz, vx1, vy, vz1, roll, pitch1, yaw)
                self.steps += 1
                self.t_s = self.steps * dt
                return
            if status == 3:  # pymunk stepped; the UAV's angle is infinite (as math.cos says)
                out3 = self._unpack(self._cout, 3)
                self.last_force_w = (out3[0], out3[1], out3[2])
                raise ValueError("math domain error")
            # Otherwise nothing changed yet: the code below raises where the kernel declined.
        cplant = self._cplant
        if cplant is not None and not cplant(
            self._cconsts, roll, yaw, ang_u, w_u, omx, omz, th1, th2, dth1, dth2,
            vcx, vcz, vy, t, tb[0], tb[1], tb[2], tau1, tau2, self._cout,
        ):  # fmt: skip
            out = self._unpack(self._cout, 16)
        else:  # no kernel, or the kernel's status says the Python code raises here
            out = plant_forces(
                self._consts, roll, yaw, ang_u, w_u, omx, omz, th1, th2, dth1, dth2,
                vcx, vcz, vy, t, tb[0], tb[1], tb[2], tau1, tau2,
            )  # fmt: skip
        (vx, vz, cr, sr, cp, fwx, fwy, fwz, pay, pdx, pdz, ddth1, fxw, fzw, tq_uav, tq_link) = out
        self.last_force_w = (fwx, fwy, fwz)
        uav.set_force((fxw, fzw))
        uav.set_torque(tq_uav)
        link.set_torque(tq_link)
        self._space_step(dt)
        # In-plane accelerations measured over the step.
        ang_u1 = uav.angle()
        w_u1 = uav.angular_velocity()
        dth2_1 = w_u1 - link.angular_velocity()
        v = uav.velocity()
        cz = self._cog_z
        vx1 = v.x + w_u1 * cz * math.cos(ang_u1)
        vz1 = v.y + w_u1 * cz * math.sin(ang_u1)
        ax = (vx1 - vx) / dt
        az = (vz1 - vz) / dt
        dwy = -(w_u1 - w_u) / dt
        ddth2 = (dth2_1 - dth2) / dt
        # Numeric integration (semi-implicit Euler).
        self.vy_mps = vy = vy + pay * dt
        self.y_m = y = self.y_m + vy * dt
        self.omega_x = omx = omx + pdx * dt
        self.omega_z = omz = omz + pdz * dt
        self.dtheta1 = dth1 = dth1 + ddth1 * dt
        self.theta1 = th1 + dth1 * dt
        # ZYX Euler rates (rotation.euler_rates, roll and yaw rows, inline; the attitude's
        # cosines and sines from above).
        qy = -w_u1
        tail = qy * sr + omz * cr
        self.roll_rad = roll = roll + (omx + tail * math.tan(-ang_u)) * dt
        self.yaw_rad = yaw = yaw + tail / cp * dt
        # The step's accelerations: in-plane as pymunk integrated them, the rest predicted.
        self.acc_w = (ax, pay, az)
        self.domega_b = (pdx, dwy, pdz)
        self.ddtheta = (ddth1, ddth2)
        p = uav.position()
        self.snapshot = (p.x, y, p.y, vx1, vy, vz1, roll, -ang_u1, yaw)
        self.steps += 1
        self.t_s = self.steps * dt
