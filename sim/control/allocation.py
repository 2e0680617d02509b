"""Rotor allocation: from normalized torque and thrust to rotor thrusts, as the autopilots do it.

The airframe (:func:`airframe`): ``n`` rotors on a circle of radius ``r`` at angles
``360 (k + 1/2) / n`` degrees from +x_B toward +y_B (a hexacopter in 'x' layout), spinning
alternately, each giving up to ``F_max`` of thrust linear in its command ``u`` in [0, 1] and a
yaw reaction ``+-km`` N m per N of thrust. Frame B is FLU (x forward, y left, z up); the
autopilots work in FRD, which flips the signs of pitch and yaw but none of the magnitudes.

Effectiveness (per unit command, N m and N): roll ``y_i F_max``, pitch ``-x_i F_max``, yaw
``s_i km F_max``, thrust ``F_max``.

**PX4** (``src/lib/control_allocation``, ``ControlAllocationPseudoInverse``): the mix is the
pseudo-inverse of the effectiveness; roll and pitch columns are divided by one common scale,
the larger of ``sqrt(|col|^2 / (nnz / 2))`` over the two (nnz: rotors with a non-zero entry),
yaw by its column's largest entry, thrust by its mean absolute entry. One normalized unit of
torque is then ``1 / scale`` N m: for 6 x 10 N rotors at 0.275 m and km 0.016 m, 6.74 N m in
roll and pitch, 0.96 N m in yaw, 60 N of thrust. Saturation (``ControlAllocationSequential
Desaturation``, MC_AIRMODE 0): roll, pitch and thrust are mixed, thrust is only ever reduced
to unsaturate, then roll and pitch are scaled back, then yaw is added and given up first
(allowed 15 % beyond the top, MINIMUM_YAW_MARGIN), then thrust is reduced again.

**ArduPilot** (``AP_MotorsMatrix``): each motor's roll, pitch and yaw factor is scaled so the
largest is 0.5 per axis (the roll factor is ``y_i``'s share, pitch ``x_i``'s, yaw the spin),
so a unit of roll is ``0.5 F_max sum(y_i^2) / max|y_i|`` N m. Priority (a simplified model of
``output_armed_stabilizing``): roll and pitch first, scaled back when they alone do not fit;
yaw limited to what keeps every motor inside [0, 1] but at least MOT_YAW_HEADROOM; then the
throttle is moved (down only) to fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavarm.sim.physics import native
from uavarm.sim.scenario.params import UavParams

EPS = 1e-7
MINIMUM_YAW_MARGIN = 0.15  # PX4 ControlAllocationSequentialDesaturation


@dataclass(frozen=True)
class Airframe:
    """Rotor positions in B (m), spin signs, and per-rotor limits."""

    x_m: tuple[float, ...]
    y_m: tuple[float, ...]
    spin: tuple[int, ...]
    max_thrust_per_rotor_n: float
    yaw_torque_per_thrust_m: float

    @property
    def rotor_count(self) -> int:
        """Number of rotors."""
        return len(self.x_m)

    def effectiveness(self) -> np.ndarray:
        """Return the (4, n) matrix from commands to (roll, pitch, yaw torque N m, thrust N)."""
        f = self.max_thrust_per_rotor_n
        km = self.yaw_torque_per_thrust_m
        return np.array(
            [
                [y * f for y in self.y_m],
                [-x * f for x in self.x_m],
                [s * km * f for s in self.spin],
                [f] * self.rotor_count,
            ]
        )

    def wrench(self, u: tuple[float, ...]) -> tuple[float, float, float, float]:
        """Return (roll, pitch, yaw torque N m, thrust N) of rotor commands ``u``."""
        if len(u) != self.rotor_count:
            raise ValueError(f"{len(u)} rotor commands for {self.rotor_count} rotors")
        return _rotor_wrench(self.rotor_terms(), self.max_thrust_per_rotor_n, u)

    def rotor_terms(self) -> tuple[tuple[float, float, float], ...]:
        """Per rotor ``(x, y, spin * km)``: what :meth:`wrench` sums (allocators keep them)."""
        km = self.yaw_torque_per_thrust_m
        return tuple((x, y, s * km) for x, y, s in zip(self.x_m, self.y_m, self.spin, strict=True))


def _rotor_wrench(
    rotors: tuple[tuple[float, float, float], ...], f: float, u: tuple[float, ...]
) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw torque, thrust) of commands ``u`` for :meth:`Airframe.rotor_terms`."""
    tx = ty = tz = t = 0.0
    for (x, y, skm), ui in zip(rotors, u, strict=True):
        fi = ui * f
        tx += y * fi
        ty -= x * fi
        tz += skm * fi
        t += fi
    return (tx, ty, tz, t)


def airframe(uav: UavParams) -> Airframe:
    """Return the rotor layout of the vehicle (rotors alternate their spin around the circle)."""
    n = uav.rotor_count
    r = uav.rotor_radius_m
    angles = [2.0 * math.pi * (k + 0.5) / n for k in range(n)]
    return Airframe(
        tuple(r * math.cos(a) for a in angles),
        tuple(r * math.sin(a) for a in angles),
        tuple(1 if k % 2 == 0 else -1 for k in range(n)),
        uav.max_thrust_per_rotor_n,
        uav.yaw_torque_per_thrust_m,
    )


@dataclass(frozen=True)
class Allocated:
    """Rotor commands in [0, 1], what they give, and which torque axes were cut back."""

    u: tuple[float, ...]
    torque_b_nm: tuple[float, float, float]
    thrust_n: float
    # Per axis: +1 the positive torque asked for was not reached, -1 the negative, 0 reached.
    saturated: tuple[int, int, int]


def _desaturation_gain(u: list[float], v: tuple[float, ...], lo: float, hi: float) -> float:
    k_min = 0.0
    k_max = 0.0
    for ui, vi in zip(u, v, strict=True):
        if abs(vi) < EPS:
            continue
        if ui < lo:
            k = (lo - ui) / vi
            k_min = min(k_min, k)
            k_max = max(k_max, k)
        if ui > hi:
            k = (hi - ui) / vi
            k_min = min(k_min, k)
            k_max = max(k_max, k)
    return k_min + k_max


def _desaturate(
    u: list[float], v: tuple[float, ...], lo: float, hi: float, reduce_only: bool = False
) -> None:
    """Move ``u`` along ``v`` to reduce the saturation (PX4's two-pass desaturateActuators).

    ``reduce_only``: only a negative gain is applied (along the thrust column: less thrust).
    """
    gain = _desaturation_gain(u, v, lo, hi)
    if reduce_only and gain > 0.0:
        return
    for i, vi in enumerate(v):
        u[i] += gain * vi
    gain = 0.5 * _desaturation_gain(u, v, lo, hi)
    for i, vi in enumerate(v):
        u[i] += gain * vi


def _saturation_signs(
    asked: tuple[float, float, float], got: tuple[float, float, float], unit: tuple[float, ...]
) -> tuple[int, int, int]:
    mx = (asked[0] - got[0]) / unit[0]
    my = (asked[1] - got[1]) / unit[1]
    mz = (asked[2] - got[2]) / unit[2]
    return (
        1 if mx > 1e-4 else (-1 if mx < -1e-4 else 0),
        1 if my > 1e-4 else (-1 if my < -1e-4 else 0),
        1 if mz > 1e-4 else (-1 if mz < -1e-4 else 0),
    )


# What an allocator returns on its fast path: (rotor commands, torques N m, thrust N, the
# saturation signs): :class:`Allocated`'s fields without the object.
AllocatedValues = tuple[tuple[float, ...], tuple[float, float, float], float, tuple[int, int, int]]

# The compiled allocation's saturation code (s_x + 1) + 3 (s_y + 1) + 9 (s_z + 1) -> signs.
_SIGNS: tuple[tuple[int, int, int], ...] = tuple(
    (c % 3 - 1, c // 3 % 3 - 1, c // 9 - 1) for c in range(27)
)


class Px4Allocation:
    """PX4's normalized pseudo-inverse allocation with sequential desaturation (airmode off).

    Parameters
    ----------
    frame
        The rotor layout.
    """

    def __init__(self, frame: Airframe) -> None:
        self.frame = frame
        b = frame.effectiveness()
        mix = np.linalg.pinv(b)  # (n, 4): roll, pitch, yaw, thrust
        scale = px4_scales(mix)
        self.units = tuple(1.0 / s for s in scale)  # N m (or N) per normalized unit
        mixn = mix / np.asarray(scale)
        mixn[np.abs(mixn) < 1e-3] = 0.0
        self._cols = tuple(tuple(float(v) for v in mixn[:, j]) for j in range(4))
        # Per rotor: its four mix entries (roll, pitch, yaw, thrust), for the mixing sums.
        self._rows = tuple(zip(*self._cols, strict=True))
        self._rotors = frame.rotor_terms()
        self._f = frame.max_thrust_per_rotor_n
        # The same allocation compiled (sim/physics/native.py), when it can be had.
        self._calloc: Any = None
        kern = native.kernel()
        if kern is not None:
            self._cparams = kern.px4_allocation(self._cols, self._rotors, self._f, self.units)
            if self._cparams is not None:
                self._calloc = kern.lib.uavarm_px4_allocate
                self._cout = kern.output()
                self._unpack = kern.ffi.unpack

    def allocate(self, roll: float, pitch: float, yaw: float, thrust: float) -> Allocated:
        """Allocate normalized torques and thrust (thrust in [0, 1] of the full collective)."""
        return Allocated(*self.allocate_values(roll, pitch, yaw, thrust))

    def allocate_values(
        self, roll: float, pitch: float, yaw: float, thrust: float
    ) -> AllocatedValues:
        """:meth:`allocate` as a plain tuple (the rate loop's path: no object per call).

        A desaturation pass whose column finds every command inside its limits has a gain of
        zero and changes nothing, so it is only run when a command is outside them. The
        compiled kernel computes the same numbers (:meth:`allocate_python` is its reference).
        """
        calloc = self._calloc
        if calloc is None:
            return self.allocate_python(roll, pitch, yaw, thrust)
        code = calloc(self._cparams, roll, pitch, yaw, thrust, self._cout)
        n = len(self._rotors)
        out = self._unpack(self._cout, n + 4)
        return (tuple(out[:n]), (out[n], out[n + 1], out[n + 2]), out[n + 3], _SIGNS[code])

    def allocate_python(
        self, roll: float, pitch: float, yaw: float, thrust: float
    ) -> AllocatedValues:
        """:meth:`allocate_values` in Python (without the compiled kernel)."""
        cr, cp, cy, ct = self._cols
        u = [r * roll + p * pitch + t * thrust for r, p, _, t in self._rows]
        if min(u) < 0.0 or max(u) > 1.0:
            _desaturate(u, ct, 0.0, 1.0, reduce_only=True)
            _desaturate(u, cr, 0.0, 1.0)
            _desaturate(u, cp, 0.0, 1.0)
        u = [ui + row[2] * yaw for ui, row in zip(u, self._rows, strict=True)]
        lo, hi = min(u), max(u)
        if lo < 0.0 or hi > 1.0 + MINIMUM_YAW_MARGIN:
            _desaturate(u, cy, 0.0, 1.0 + MINIMUM_YAW_MARGIN)
            lo, hi = min(u), max(u)
        if lo < 0.0 or hi > 1.0:
            _desaturate(u, ct, 0.0, 1.0, reduce_only=True)
            clipped = tuple(0.0 if v < 0.0 else (1.0 if v > 1.0 else v) for v in u)
        else:
            clipped = tuple(u)
        tx, ty, tz, t = _rotor_wrench(self._rotors, self._f, clipped)
        un = self.units
        sat = _saturation_signs((roll * un[0], pitch * un[1], yaw * un[2]), (tx, ty, tz), un)
        return (clipped, (tx, ty, tz), t, sat)


def px4_scales(mix: np.ndarray) -> tuple[float, float, float, float]:
    """PX4's normalization scales of a (n, 4) mix (roll, pitch, yaw, thrust columns)."""

    def rp_scale(col: np.ndarray) -> float:
        nnz = int(np.count_nonzero(np.abs(col) > 1e-3))
        return float(math.sqrt(float(col @ col) / (nnz / 2.0))) if nnz else 1.0

    s_rp = max(rp_scale(mix[:, 0]), rp_scale(mix[:, 1]))
    s_yaw = float(np.max(mix[:, 2]))
    thrust = np.abs(mix[:, 3])
    nnz = int(np.count_nonzero(thrust > 1e-7))
    s_t = float(thrust.sum() / nnz) if nnz else 1.0
    return (s_rp, s_rp, s_yaw, s_t)


def px4_torque_units(uav: UavParams) -> tuple[float, float, float, float]:
    """N m per normalized unit of roll, pitch and yaw torque, and N per unit of thrust (PX4)."""
    u = Px4Allocation(airframe(uav)).units
    return (u[0], u[1], u[2], u[3])


class ArduPilotMixer:
    """ArduPilot's matrix mixer: factors normalized to +-0.5, roll/pitch before yaw before throttle.

    Parameters
    ----------
    frame
        The rotor layout.
    yaw_headroom
        MOT_YAW_HEADROOM as a fraction (0.2: 200 per mille).
    """

    def __init__(self, frame: Airframe, yaw_headroom: float) -> None:
        self.frame = frame
        self.yaw_headroom = yaw_headroom
        ymax = max(abs(v) for v in frame.y_m)
        xmax = max(abs(v) for v in frame.x_m)
        self.roll_f = tuple(0.5 * y / ymax for y in frame.y_m)
        self.pitch_f = tuple(-0.5 * x / xmax for x in frame.x_m)
        self.yaw_f = tuple(0.5 * s for s in frame.spin)
        f = frame.max_thrust_per_rotor_n
        km = frame.yaw_torque_per_thrust_m
        self.units = (
            f * sum(y * r for y, r in zip(frame.y_m, self.roll_f, strict=True)),
            f * sum(-x * p for x, p in zip(frame.x_m, self.pitch_f, strict=True)),
            f * km * sum(s * w for s, w in zip(frame.spin, self.yaw_f, strict=True)),
            f * frame.rotor_count,
        )
        self._factors = tuple(zip(self.roll_f, self.pitch_f, self.yaw_f, strict=True))
        self._rotors = frame.rotor_terms()
        self._f = f

    def allocate(self, roll: float, pitch: float, yaw: float, throttle: float) -> Allocated:
        """Mix normalized roll, pitch, yaw (each in [-1, 1]) and throttle (mean command, [0, 1])."""
        return Allocated(*self.allocate_values(roll, pitch, yaw, throttle))

    def allocate_values(
        self, roll: float, pitch: float, yaw: float, throttle: float
    ) -> AllocatedValues:
        """:meth:`allocate` as a plain tuple (the rate loop's path: no object per call)."""
        fac = self._factors
        rp = [r * roll + p * pitch for r, p, _ in fac]
        lo, hi = min(rp), max(rp)
        span = hi - lo
        if not span <= 1.0:  # roll/pitch alone must fit in [0, 1]
            scale = 1.0 / span
            rp = [v * scale for v in rp]
            hi = hi * scale
        # The throttle the roll/pitch mix sits on: lowered to fit, never raised (no airmode).
        thr = min(throttle, 1.0 - hi)
        # Yaw: as much as keeps every motor inside [0, 1] around that, at least the headroom.
        sign = 1.0 if yaw >= 0.0 else -1.0
        room = math.inf
        for v, (_, _, yf) in zip(rp, fac, strict=True):
            base = thr + v
            up = yf * sign
            r = (1.0 - base) / up if up > 0.0 else base / -up
            if r < room:
                room = r
        limit = max(room, self.yaw_headroom / 0.5, 0.0)
        yaw_used = sign * min(abs(yaw), limit)
        u = [thr + v + yf * yaw_used for v, (_, _, yf) in zip(rp, fac, strict=True)]
        top = max(u)
        if top > 1.0:
            u = [v - (top - 1.0) for v in u]
        clipped = tuple(0.0 if v < 0.0 else (1.0 if v > 1.0 else v) for v in u)
        tx, ty, tz, t = _rotor_wrench(self._rotors, self._f, clipped)
        un = self.units
        sat = _saturation_signs((roll * un[0], pitch * un[1], yaw * un[2]), (tx, ty, tz), un)
        return (clipped, (tx, ty, tz), t, sat)


def ardupilot_torque_units(uav: UavParams) -> tuple[float, float, float, float]:
    """N m per unit of ArduPilot's roll, pitch, yaw output, and N per unit of throttle."""
    u = ArduPilotMixer(airframe(uav), 0.2).units
    return (u[0], u[1], u[2], u[3])
