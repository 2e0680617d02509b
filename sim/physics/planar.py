"""The pymunk part of the physics: the vertical x-z plane of the world.

pymunk's 2-D coordinates are (world x, world z). Its angles are counter-clockwise in that
plane, which is a rotation about world -y, so ``pymunk angle = -(rotation about +y)``:
the UAV body's angle is ``-pitch`` and the link's angle ``-(pitch + theta2)`` (the link
points along its local +Y axis; straight down at ``theta2 = pi``). The bodies:

- the UAV with the arm's base (one rigid body; its origin is B, its centre of gravity
  moved by the base mass);
- link 2 (a rod pivoted at M, origin at M) with the joint-2 rotor inertia;
- the payload (a separate body on a pivot and a gear joint at the link's end, so it can be
  attached and released mid-flight; the gear makes it turn with the link).

Joint 2 is driven by the servo: its motor torque is applied to the link and, reversed, to the
UAV (see :class:`uavarm.sim.physics.step.Physics`).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import pymunk

from uavarm.sim.physics.armdyn import ArmMasses

try:  # Chipmunk's C functions, as pymunk's own properties call them
    from pymunk._chipmunk import lib as _cp
except ImportError:  # pragma: no cover - another pymunk layout: the public API below
    _cp = None

# pymunk bodies need a positive moment; a point payload gets this (negligible) one.
_MIN_MOMENT_KGM2 = 1e-7


class BodyState:
    """Fast reads and writes of one body's state for the physics step.

    pymunk's properties wrap each Chipmunk call in Python (a Vec2d per vector, a type-check
    mixin per assignment): about half a microsecond each, and the step makes a dozen. These
    call Chipmunk directly (the same numbers), falling back to the properties when pymunk's
    internals are not where pymunk 7 keeps them. ``velocity()`` and ``position()`` return
    an object with ``x`` and ``y``.
    """

    def __init__(self, body: pymunk.Body) -> None:
        handle = getattr(body, "_body", None)
        self.angle: Callable[[], float]
        self.angular_velocity: Callable[[], float]
        self.velocity: Callable[[], Any]
        self.position: Callable[[], Any]
        self.set_force: Callable[[tuple[float, float]], Any]
        self.set_torque: Callable[[float], Any]
        if _cp is not None and handle is not None:
            self.angle = partial(_cp.cpBodyGetAngle, handle)
            self.angular_velocity = partial(_cp.cpBodyGetAngularVelocity, handle)
            self.velocity = partial(_cp.cpBodyGetVelocity, handle)
            self.position = partial(_cp.cpBodyGetPosition, handle)
            self.set_force = partial(_cp.cpBodySetForce, handle)
            self.set_torque = partial(_cp.cpBodySetTorque, handle)
        else:  # pragma: no cover
            self.angle = lambda: body.angle
            self.angular_velocity = lambda: body.angular_velocity
            self.velocity = lambda: body.velocity
            self.position = lambda: body.position
            self.set_force = lambda f: setattr(body, "force", f)
            self.set_torque = lambda t: setattr(body, "torque", t)


def space_stepper(space: pymunk.Space) -> Callable[[float], None]:
    """Return ``step(dt)`` for the space: Chipmunk's step when pymunk has nothing queued.

    pymunk's ``Space.step`` also runs its bookkeeping (bodies to check, additions and removals
    queued during a step, post-step callbacks); this space has none of them between our own
    add/remove calls, so the bookkeeping is only done when something is queued.
    """
    handle = getattr(space, "_space", None)
    queues = ("_bodies_to_check", "_add_later", "_remove_later", "_post_step_callbacks")
    if _cp is None or handle is None or not all(hasattr(space, q) for q in queues):
        return space.step  # pragma: no cover
    cp = _cp
    check, add_later = space._bodies_to_check, space._add_later
    remove_later, callbacks = space._remove_later, space._post_step_callbacks

    def step(dt: float) -> None:
        if check or add_later or remove_later or callbacks:
            space.step(dt)
        else:
            cp.cpSpaceStep(handle, dt)

    return step


# The Chipmunk functions a compiled step calls (physics/native.py), by the names it uses.
CHIPMUNK_FUNCTIONS = {
    "angle": "cpBodyGetAngle",
    "angular_velocity": "cpBodyGetAngularVelocity",
    "velocity": "cpBodyGetVelocity",
    "position": "cpBodyGetPosition",
    "set_force": "cpBodySetForce",
    "set_torque": "cpBodySetTorque",
    "space_step": "cpSpaceStep",
}


def chipmunk_addresses(
    space: pymunk.Space, uav: pymunk.Body, link: pymunk.Body
) -> tuple[dict[str, int], tuple[Any, ...]] | None:
    """Return what a compiled step needs to call Chipmunk itself, or None.

    The addresses of :data:`CHIPMUNK_FUNCTIONS` and of the space and the two bodies
    (``space``, ``uav``, ``link``), and pymunk's queues of the space: while any of them is not
    empty, a step must go through ``Space.step`` (see :func:`space_stepper`). None when
    pymunk keeps its internals elsewhere than pymunk 7 does. The objects must outlive every
    use of the addresses (the caller keeps them).
    """
    queues = ("_bodies_to_check", "_add_later", "_remove_later", "_post_step_callbacks")
    handles = {"space": space, "uav": uav, "link": link}
    if _cp is None or not all(hasattr(space, q) for q in queues):
        return None
    try:
        from pymunk._chipmunk import ffi
    except ImportError:  # pragma: no cover
        return None
    out: dict[str, int] = {}
    for name, fn in CHIPMUNK_FUNCTIONS.items():
        if not hasattr(_cp, fn):
            return None  # pragma: no cover
        out[name] = int(ffi.cast("uintptr_t", ffi.addressof(_cp, fn)))
    for name, obj in handles.items():
        handle = getattr(obj, "_space" if name == "space" else "_body", None)
        if handle is None:
            return None  # pragma: no cover
        out[name] = int(ffi.cast("uintptr_t", handle))
    return out, tuple(getattr(space, q) for q in queues)


class PlanarPhysics:
    """The pymunk space with the UAV, link and payload bodies."""

    def __init__(
        self,
        uav_mass_kg: float,
        uav_inertia_yy_kgm2: float,
        masses: ArmMasses,
        position_xz_m: tuple[float, float],
        pitch_rad: float,
        theta2_rad: float,
        g_mps2: float,
        iterations: int,
    ) -> None:
        self.space = pymunk.Space()
        self.space.gravity = (0.0, -g_mps2)
        self.space.iterations = iterations
        self.l1_m = masses.l1_m
        self.l2_m = masses.l2_m
        m_total = uav_mass_kg + masses.base_kg
        cog_z = masses.base_kg * masses.base_z_m / m_total
        # Inertia about the shifted centre of gravity (parallel axis for both parts).
        moment = (
            uav_inertia_yy_kgm2
            + uav_mass_kg * cog_z * cog_z
            + masses.base_kg * (masses.base_z_m - cog_z) ** 2
        )
        self.uav = pymunk.Body(m_total, moment)
        self.uav.center_of_gravity = (0.0, cog_z)
        self.uav.position = position_xz_m
        self.uav.angle = -pitch_rad
        link_kg = masses.link_kg
        # Rod about its centre + the joint-2 rotor (a disc on the joint axis).
        link_moment = link_kg * self.l2_m**2 / 12.0 + masses.rotor2_inertia_kgm2
        self.link = pymunk.Body(link_kg, link_moment)
        self.link.center_of_gravity = (0.0, 0.5 * self.l2_m)
        self.link.angle = -(pitch_rad + theta2_rad)
        self.link.position = self.uav.local_to_world((0.0, -self.l1_m))
        self.pivot = pymunk.PivotJoint(self.uav, self.link, (0.0, -self.l1_m), (0.0, 0.0))
        self.space.add(self.uav, self.link, self.pivot)
        self.payload: pymunk.Body | None = None
        self._payload_joints: tuple[pymunk.Constraint, ...] = ()
        if masses.payload_kg > 0.0:
            self.attach_payload(masses.payload_kg, masses.sphere_inertia_kgm2, at_rest=False)

    # -- payload --------------------------------------------------------------------------
    def attach_payload(self, mass_kg: float, inertia_kgm2: float, at_rest: bool) -> None:
        """Fix a payload to the link's end (``at_rest``: it was still in the world)."""
        self.detach_payload()
        body = pymunk.Body(mass_kg, max(inertia_kgm2, _MIN_MOMENT_KGM2))
        tip = (0.0, self.l2_m)
        body.position = self.link.local_to_world(tip)
        body.angle = self.link.angle
        if not at_rest:
            body.velocity = self.link.velocity_at_local_point(tip)
            body.angular_velocity = self.link.angular_velocity
        pivot = pymunk.PivotJoint(self.link, body, tip, (0.0, 0.0))
        gear = pymunk.GearJoint(self.link, body, 0.0, 1.0)
        self.space.add(body, pivot, gear)
        self.payload = body
        self._payload_joints = (pivot, gear)

    def detach_payload(self) -> None:
        """Release the payload (it leaves the simulation)."""
        if self.payload is None:
            return
        self.space.remove(self.payload, *self._payload_joints)
        self.payload = None
        self._payload_joints = ()

    # -- read-out -------------------------------------------------------------------------
    def b_velocity(self) -> tuple[float, float]:
        """World velocity of B (the UAV's own centre of mass)."""
        v = self.uav.velocity_at_local_point((0.0, 0.0))
        return (v.x, v.y)

    def theta2(self) -> float:
        """Joint-2 angle from the bodies' angles."""
        return self.uav.angle - self.link.angle

    def theta2_rate(self) -> float:
        """Joint-2 rate."""
        return self.uav.angular_velocity - self.link.angular_velocity

    def momentum(self, bodies: list[pymunk.Body] | None = None) -> tuple[float, float, float]:
        """Return the momentum (p_x, p_z, L) of the bodies (all of them by default).

        ``L`` is the angular momentum about the world origin in pymunk's sense (about -y).
        """
        px = pz = lo = 0.0
        for b in self.space.bodies if bodies is None else bodies:
            v = b.velocity
            c = b.local_to_world(b.center_of_gravity)
            px += b.mass * v.x
            pz += b.mass * v.y
            lo += b.mass * (c.x * v.y - c.y * v.x) + b.moment * b.angular_velocity
        return (px, pz, lo)

    def arm_bodies(self) -> list[pymunk.Body]:
        """Return the bodies hanging from the pivot (link, and payload when attached)."""
        return [self.link] if self.payload is None else [self.link, self.payload]
