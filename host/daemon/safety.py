"""The shell's safety rules as pure functions: finite inputs, plausible outputs, the final clamp.

:class:`~uavarm.host.daemon.loop.DaemonLoop` applies them every cycle, whatever the correction
step does (a step is a plug-in: the shell trusts none of it):

- :func:`nonfinite_inputs` names every NaN or infinity in what the step is about to see (the
  firmware's telemetry is checked as it arrives, in the telemetry store; the flight stack's
  setpoint and state here); :func:`without_nonfinite` drops those inputs from the snapshot;
- :func:`output_problem` says what is wrong with a step's answer (not a correction, not
  finite, or further off than :data:`IMPLAUSIBLE_FACTOR` times a limit: a broken step, not a
  correction to clamp);
- :func:`final_clamp` is the one safety limit on what is published: the tilt magnitude
  (roll and pitch together, direction kept), the yaw addition, each axis of the position
  offset, the mass parameter within a plausible band around the configured masses
  (outside it, NaN: the flight stack keeps its own) and the thrust addition within what a
  mass change across that band needs (:func:`thrust_limit_n`);
- :class:`SwitchOff` latches a switch-off until the cause has been gone for a while.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from uavarm.host.cycle import AttitudeSetpoint, Correction, Snapshot, UavStateEstimate

# A step answer further off than this many times a limit is a broken step (switched off),
# not a correction to clamp: the project's methods shape their own output within the limits.
IMPLAUSIBLE_FACTOR = 10.0
# The arm's rated payload (README: up to 0.5 kg): the mass parameter's band always holds it.
PAYLOAD_MAX_KG = 0.5
# The band around the configured masses: -20 % of the vehicle without payload, +20 % of it
# with the largest payload. The configured masses and the static-force estimate differ by a
# few per cent; a factor off (a sign, a unit, a NaN-poisoned filter) is far outside.
MASS_MARGIN = 0.2
# Without configured masses the daemon can only refuse the absurd: no vehicle that carries
# this arm weighs 100 kg.
FALLBACK_MASS_BAND_KG = (0.0, 100.0)


# The thrust addition feeds a payload's weight forward; up to this tilt it still holds it.
THRUST_TILT_RAD = math.radians(45.0)
G_MPS2 = 9.81


@dataclass(frozen=True)
class Limits:
    """The safety limits on a published correction (rad, m, kg, N)."""

    max_tilt_rad: float
    max_yaw_rad: float
    max_offset_m: float
    mass_band_kg: tuple[float, float] = FALLBACK_MASS_BAND_KG
    max_thrust_n: float = math.inf


def thrust_limit_n(mass_band: tuple[float, float]) -> float:
    """Return the largest plausible thrust addition: the weight across the mass band, tilted.

    A thrust addition carries a payload's weight (``uavarm.host.correct.mass``): more than
    the whole band of plausible masses weighs, at :data:`THRUST_TILT_RAD`, is no payload.
    """
    lo, hi = mass_band
    return G_MPS2 * (hi - lo) / math.cos(THRUST_TILT_RAD)


def mass_band_kg(uav_kg: float, arm_kg: float, payload_kg: float) -> tuple[float, float]:
    """Return the plausible mass parameter for a UAV of ``uav_kg`` with the arm and a payload.

    From (1 - :data:`MASS_MARGIN`) of the vehicle without payload to (1 + MASS_MARGIN) of it
    with the larger of ``payload_kg`` and :data:`PAYLOAD_MAX_KG`.
    """
    empty = uav_kg + arm_kg
    full = empty + max(payload_kg, PAYLOAD_MAX_KG)
    return ((1.0 - MASS_MARGIN) * empty, (1.0 + MASS_MARGIN) * full)


def _bad_fields(value: Any, prefix: str) -> list[str]:
    bad: list[str] = []
    for f in fields(value):
        v = getattr(value, f.name)
        items = v if isinstance(v, tuple) else (v,)
        if any(isinstance(x, float) and not math.isfinite(x) for x in items):
            bad.append(f"{prefix}.{f.name}")
    return bad


def nonfinite_setpoint(sp: AttitudeSetpoint | None) -> list[str]:
    """Name the non-finite fields of a setpoint (none for None)."""
    return [] if sp is None else _bad_fields(sp, "setpoint")


def nonfinite_state(state: UavStateEstimate | None) -> list[str]:
    """Name the non-finite fields of a UAV state estimate (none for None)."""
    return [] if state is None else _bad_fields(state, "state")


def nonfinite_inputs(snap: Snapshot) -> list[str]:
    """Name every non-finite number the step would see in ``snap`` (the flight stack's inputs).

    The firmware's telemetry reaches the snapshot only when finite (the telemetry store checks
    each frame as it arrives); it is checked again here all the same.
    """
    bad = nonfinite_setpoint(snap.setpoint) + nonfinite_state(snap.state)
    for name in ("measured", "planned"):
        sample = getattr(snap, name)
        if sample is not None:
            bad += _bad_fields(sample, name)
    if snap.inertia is not None and not bool(
        math.isfinite(float(snap.inertia.combined_c_kgm2.sum()))
    ):
        bad.append("inertia")
    if snap.preview is not None and not math.isfinite(float(snap.preview.wrench_b.sum())):
        bad.append("preview")
    if snap.joint is not None:
        bad += _bad_fields(snap.joint, "joint")
    return bad


def without_nonfinite(snap: Snapshot) -> Snapshot:
    """Return ``snap`` without its non-finite inputs, marked stale (the step ramps to zero)."""
    bad = {name.split(".")[0] for name in nonfinite_inputs(snap)}
    dropped: dict[str, Any] = {name: None for name in bad}
    if "setpoint" in bad:
        dropped["setpoint_rx_us"] = None
    if "state" in bad:
        dropped["state_rx_us"] = None
    return replace(snap, stale=True, **dropped)


def _magnitudes(c: Correction) -> tuple[float, float, float]:
    tilt = math.hypot(c.roll_rad, c.pitch_rad)
    return tilt, abs(c.yaw_rad), max(abs(v) for v in c.offset_w_m)


def output_problem(c: object, limits: Limits) -> str:
    """Say what makes a step's answer unusable ("" when it is usable; it may still be clamped).

    Not a :class:`~uavarm.host.cycle.Correction`; a NaN or an infinity in an addition, the
    offset or the mass parameter (NaN is the mass parameter's "none"); an addition or offset
    more than :data:`IMPLAUSIBLE_FACTOR` times its limit.
    """
    if not isinstance(c, Correction):
        return f"step returned {type(c).__name__}, not a Correction"
    values = {
        "roll_rad": c.roll_rad,
        "pitch_rad": c.pitch_rad,
        "yaw_rad": c.yaw_rad,
        **{f"offset_w_m[{i}]": v for i, v in enumerate(c.offset_w_m)},
        "thrust_n": c.thrust_n,
    }
    for name, v in values.items():
        if not isinstance(v, int | float) or not math.isfinite(v):
            return f"step returned a non-finite correction: {name} = {v!r}"
    if not isinstance(c.mass_kg, int | float) or math.isinf(c.mass_kg):
        return f"step returned a non-finite mass parameter: {c.mass_kg!r}"
    tilt, yaw, offset = _magnitudes(c)
    k = IMPLAUSIBLE_FACTOR
    for what, value, limit, unit in (
        ("tilt", tilt, limits.max_tilt_rad, "rad"),
        ("yaw", yaw, limits.max_yaw_rad, "rad"),
        ("offset", offset, limits.max_offset_m, "m"),
        ("thrust", abs(c.thrust_n), limits.max_thrust_n, "N"),
    ):
        if value > k * limit and value > 0.0:
            return (
                f"step returned an implausible correction: {what} {value:g} {unit}, "
                f"more than {k:g} times the limit {limit:g} {unit}"
            )
    return ""


def _clip(x: float, limit: float) -> float:
    if math.isnan(x):
        return 0.0
    return max(-limit, min(limit, x))


@dataclass(frozen=True)
class Clamped:
    """The correction as published, and what the clamp changed."""

    correction: Correction
    clamped: bool  # an addition or the offset was limited
    mass_refused: bool  # a mass parameter outside the band was replaced by NaN


def final_clamp(c: Correction, limits: Limits) -> Clamped:
    """Limit every published number (finite-or-zero: a NaN addition or offset becomes 0).

    Roll and pitch are scaled together so that the tilt magnitude is at most
    ``max_tilt_rad`` (direction kept), yaw is clipped to ``max_yaw_rad``, each offset axis to
    ``max_offset_m``, the thrust addition to ``max_thrust_n``; a mass parameter outside
    ``mass_band_kg`` (or not finite) becomes NaN.
    """
    roll, pitch = c.roll_rad, c.pitch_rad
    if not (math.isfinite(roll) and math.isfinite(pitch)):
        roll = pitch = 0.0
    tilt = math.hypot(roll, pitch)
    if tilt > limits.max_tilt_rad:
        k = limits.max_tilt_rad / tilt
        roll, pitch = roll * k, pitch * k
    yaw = _clip(c.yaw_rad, limits.max_yaw_rad)
    off = tuple(_clip(v, limits.max_offset_m) for v in c.offset_w_m)
    offset = (off[0], off[1], off[2])
    thrust = _clip(c.thrust_n, limits.max_thrust_n)
    mass = c.mass_kg
    lo, hi = limits.mass_band_kg
    mass_refused = not math.isnan(mass) and not (math.isfinite(mass) and lo < mass <= hi)
    if mass_refused:
        mass = math.nan
    changed = (roll, pitch, yaw, offset, thrust) != (
        c.roll_rad, c.pitch_rad, c.yaw_rad, c.offset_w_m, c.thrust_n
    )
    if not changed and not mass_refused:
        return Clamped(c, False, False)
    out = replace(
        c, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw, offset_w_m=offset, mass_kg=mass,
        thrust_n=thrust,
    )  # fmt: skip
    return Clamped(out, changed, mass_refused)


class SwitchOff:
    """A latched switch-off: on at the first problem, off once none has come for ``recover_us``.

    Parameters
    ----------
    recover_us
        How long every input and the step's answers must have been usable before the
        correction resumes.
    """

    def __init__(self, recover_us: int) -> None:
        self.recover_us = recover_us
        self.reason: str | None = None
        self._clean_since_us: int | None = None

    def update(self, now_us: int, problem: str) -> str | None:
        """Feed this cycle's problem ("" for none); returns the reason while switched off."""
        if problem:
            if self.reason is None:
                self.reason = problem
            self._clean_since_us = None
            return self.reason
        if self.reason is None:
            return None
        if self._clean_since_us is None:
            self._clean_since_us = now_us
        if now_us - self._clean_since_us >= self.recover_us:
            self.reason = None
            self._clean_since_us = None
        return self.reason
