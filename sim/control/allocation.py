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

import numpy as np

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
        f = self.max_thrust_per_rotor_n
        km = self.yaw_torque_per_thrust_m
        tx = ty = tz = t = 0.0
        for x, y, s, ui in zip(self.x_m, self.y_m, self.spin, u, strict=True):
            fi = ui * f
            tx += y * fi
            ty -= x * fi
            tz += s * km * fi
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


def _desaturation_gain(
    u: list[float], v: tuple[float, ...], lo: float, hi: float
) -> float:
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
    out = []
    for a, g, s in zip(asked, got, unit, strict=False):
        miss = (a - g) / s
        out.append(1 if miss > 1e-4 else (-1 if miss < -1e-4 else 0))
    return (out[0], out[1], out[2])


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

    def allocate(
        self, roll: float, pitch: float, yaw: float, thrust: float
    ) -> Allocated:
        """Allocate normalized torques and thrust (thrust in [0, 1] of the full collective)."""
        cr, cp, cy, ct = self._cols
        n = len(ct)
        u = [cr[i] * roll + cp[i] * pitch + ct[i] * thrust for i in range(n)]
        _desaturate(u, ct, 0.0, 1.0, reduce_only=True)
        _desaturate(u, cr, 0.0, 1.0)
        _desaturate(u, cp, 0.0, 1.0)
        for i in range(n):
            u[i] += cy[i] * yaw
        _desaturate(u, cy, 0.0, 1.0 + MINIMUM_YAW_MARGIN)
        _desaturate(u, ct, 0.0, 1.0, reduce_only=True)
        clipped = tuple(0.0 if v < 0.0 else (1.0 if v > 1.0 else v) for v in u)
        tx, ty, tz, t = self.frame.wrench(clipped)
        asked = (roll * self.units[0], pitch * self.units[1], yaw * self.units[2])
        sat = _saturation_signs(asked, (tx, ty, tz), self.units)
        return Allocated(clipped, (tx, ty, tz), t, sat)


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

    def allocate(self, roll: float, pitch: float, yaw: float, throttle: float) -> Allocated:
        """Mix normalized roll, pitch, yaw (each in [-1, 1]) and throttle (mean command, [0, 1])."""
        n = self.frame.rotor_count
        rp = [self.roll_f[i] * roll + self.pitch_f[i] * pitch for i in range(n)]
        lo, hi = min(rp), max(rp)
        span = hi - lo
        scale = 1.0 if span <= 1.0 else 1.0 / span  # roll/pitch alone must fit in [0, 1]
        rp = [v * scale for v in rp]
        hi = hi * scale
        # The throttle the roll/pitch mix sits on: lowered to fit, never raised (no airmode).
        thr = min(throttle, 1.0 - hi)
        # Yaw: as much as keeps every motor inside [0, 1] around that, at least the headroom.
        sign = 1.0 if yaw >= 0.0 else -1.0
        room = math.inf
        for i in range(n):
            base = thr + rp[i]
            up = self.yaw_f[i] * sign
            room = min(room, (1.0 - base) / up if up > 0.0 else base / -up)
        limit = max(room, self.yaw_headroom / 0.5, 0.0)
        yaw_used = sign * min(abs(yaw), limit)
        u = [thr + rp[i] + self.yaw_f[i] * yaw_used for i in range(n)]
        top = max(u)
        if top > 1.0:
            u = [v - (top - 1.0) for v in u]
        clipped = tuple(0.0 if v < 0.0 else (1.0 if v > 1.0 else v) for v in u)
        tx, ty, tz, t = self.frame.wrench(clipped)
        asked = (roll * self.units[0], pitch * self.units[1], yaw * self.units[2])
        sat = _saturation_signs(asked, (tx, ty, tz), self.units)
        return Allocated(clipped, (tx, ty, tz), t, sat)


def ardupilot_torque_units(uav: UavParams) -> tuple[float, float, float, float]:
    """N m per unit of ArduPilot's roll, pitch, yaw output, and N per unit of throttle."""
    u = ArduPilotMixer(airframe(uav), 0.2).units
    return (u[0], u[1], u[2], u[3])
