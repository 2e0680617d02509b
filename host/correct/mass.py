"""The mass parameter of the altitude controller (thesis section 8.4), and a pick-up's weight.

The thesis fixed a long altitude settling after attaching the arm by setting the controller's
mass parameter right. Here it follows the payload: from the configuration (UAV + arm + the
payload the firmware's wrench model uses, else the one the daemon is told about), and/or
estimated from the measured static vertical force of the arm (-F_z / g while the arm is still,
since the firmware's F_z holds the arm's weight; without the firmware's PAYLOAD only: with it,
the firmware's payload, its online estimate included, is the estimate). The parameter moves
only for changes above ``mass_min_change_kg`` and at most at ``mass_rate_kg_s`` so that the
thrust never steps.

A pick-up or release announced ahead (a PAYLOAD_EVENT pending in the firmware, which PAYLOAD
reports with its time) is the exception: the weight changes at once, so the parameter steps
to the new mass at the event's time (led by the rotors' lag, ``motor_time_constant_s``, and the
command's latency, ``latency_s``), not along the ramp. Where a change of the mass parameter
cannot change the thrust at once, the weight is also fed forward through the adder as a
collective-thrust addition (:attr:`MassState.thrust_n`): PX4 keeps its thrust continuous when
its hover thrust changes (``PositionControl::updateHoverThrust`` moves the velocity integrator
instead), so there the new hover thrust alone would leave the weight to the integrator.
``payload_thrust`` says where: ``auto`` (the default) for ``autopilot = "px4"``, ``on``,
``off``. There the mass parameter also steps for a change that was not announced (no ramp: the
autopilot keeps its thrust anyway, and every change restarts its hover-thrust estimator).
The addition sums the announced changes (the weight of what was picked up, less what
was released), held while the payload is: the autopilot never had to learn it. A change that
was not announced (``m3_kg`` set, the online estimate adopted) is knowledge, not weight: the
vehicle had carried that weight all along, its integrators hold it, and it adds no thrust;
except within ``payload_correction_s`` after an announced change, where it corrects what the
event was told (the firmware's estimate of what the gripper just took, some 0.5 s after a
still pick-up), which the altitude loop's slow integrator has hardly gathered yet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.shaping import RateLimiter
from uavarm.host.cycle import PayloadInfo, Snapshot
from uavarm.protocol import messages as m

# Tilts beyond this do not scale the thrust addition further (the tilt limit is far below).
_MIN_COS_TILT = 0.5


@dataclass(frozen=True)
class MassState:
    """The mass parameter now, what it moves toward, and where that came from.

    ``thrust_n`` is the collective-thrust addition feeding the announced payload changes'
    weight forward (0 where the mass parameter does it; see the module docstring), and
    ``events_kg`` their sum (kg picked up less released since the daemon started).
    """

    mass_kg: float  # NaN: unknown (the flight stack keeps its own)
    target_kg: float
    source: str  # "config", "estimate" or "unknown"
    arm_estimate_kg: float  # NaN until the arm has been still once
    thrust_n: float = 0.0
    events_kg: float = 0.0


@dataclass(frozen=True)
class _Announced:
    """A payload change the firmware has pending: when (host µs) and the payload after it."""

    t_us: int
    payload_kg: float


def payload_thrust_wanted(config: CorrectionConfig) -> bool:
    """Tell whether a pick-up's weight goes through the adder's thrust (``payload_thrust``)."""
    if config.payload_thrust == "auto":
        return config.autopilot == "px4"
    return config.payload_thrust == "on"


class StaticForceEstimator:
    """Mean vertical force over stretches where it stays within a band of its running mean."""

    def __init__(self, static_s: float, band_n: float) -> None:
        self.static_s = static_s
        self.band_n = band_n
        self._mean = math.nan
        self._still_since: float | None = None
        self._still_sum = 0.0
        self._still_n = 0
        self._last_t: float | None = None
        self.estimate_n = math.nan

    def update(self, t_s: float, fz_n: float) -> float:
        """Add one sample; returns the latest static estimate (NaN while none)."""
        if not math.isfinite(fz_n):
            return self.estimate_n
        dt = 0.0 if self._last_t is None else max(t_s - self._last_t, 0.0)
        self._last_t = t_s
        if math.isnan(self._mean):
            self._mean = fz_n
        alpha = min(1.0, dt / (self.static_s / 3.0)) if dt > 0.0 else 0.0
        self._mean += alpha * (fz_n - self._mean)
        if abs(fz_n - self._mean) <= self.band_n:
            if self._still_since is None:
                self._still_since = t_s
                self._still_sum = 0.0
                self._still_n = 0
            self._still_sum += fz_n
            self._still_n += 1
            if t_s - self._still_since >= self.static_s:
                self.estimate_n = self._still_sum / self._still_n
        else:
            self._still_since = None
        return self.estimate_n


class MassUpdater:
    """Mass parameter from configuration and/or the static arm force; announced changes at once."""

    def __init__(self, config: CorrectionConfig) -> None:
        self.config = config
        self._static = StaticForceEstimator(config.mass_static_s, config.mass_static_force_n)
        self._limiter = RateLimiter(config.mass_rate_kg_s)
        self._target = math.nan
        self._last_t: float | None = None
        self._thrust = payload_thrust_wanted(config)
        self._lead_us = round((config.motor_time_constant_s + config.latency_s) * 1e6)
        self._pending: _Announced | None = None
        self._applied_t_us: int | None = None  # time of the announced change last applied
        self._payload_kg = math.nan  # the firmware's payload, as the announced changes left it
        self._events_kg = 0.0
        self._events_seen: int | None = None  # PAYLOAD.events_applied last taken
        self._applied_since_seen = 0  # announced changes applied here since

    def _config_mass(self, payload_kg: float | None) -> float:
        c = self.config
        payload = payload_kg if payload_kg is not None else c.payload_kg
        return c.uav_mass_kg + c.arm_mass_kg + payload

    def _follow_announced(self, now_us: int, info: PayloadInfo | None) -> float | None:
        """Track the firmware's announced changes; return the payload after one that is due.

        A pending change is due ``lead`` before its time. One the daemon saw only after it
        took effect (announced too late for a PAYLOAD frame to show it pending) is due at
        once. Frames older than the change last applied are not taken: they still show the
        payload before it.
        """
        due: _Announced | None = None
        if info is not None and (self._applied_t_us is None or info.t_us >= self._applied_t_us):
            seen = self._events_seen
            self._events_seen = info.events_applied
            missed = seen is not None and info.events_applied > seen + self._applied_since_seen
            self._applied_since_seen = 0
            if missed and info.last_change_us is not None:
                due = _Announced(info.last_change_us, info.in_use_kg)
            else:
                if (
                    math.isfinite(self._payload_kg)
                    and info.in_use_kg != self._payload_kg
                    and self._applied_t_us is not None
                    and now_us - self._applied_t_us <= self.config.payload_correction_s * 1e6
                ):
                    # The told payload of the event corrected: that weight is new as well.
                    self._events_kg += info.in_use_kg - self._payload_kg
                self._payload_kg = info.in_use_kg
            correction = info.next_event_kind == int(m.PayloadEventKind.CORRECT)
            nxt = info.next_event_us if info.events_pending and not correction else None
            if nxt is None:
                self._pending = None  # none pending (a CORRECT is knowledge), or cancelled
            elif nxt != self._applied_t_us:
                self._pending = _Announced(nxt, info.next_event_kg)
        p = self._pending
        if due is None and p is not None and now_us >= p.t_us - self._lead_us:
            due, self._pending = p, None
            self._applied_since_seen += 1
        if due is None:
            return None
        self._applied_t_us = due.t_us
        before = self._payload_kg if math.isfinite(self._payload_kg) else due.payload_kg
        self._events_kg += due.payload_kg - before
        self._payload_kg = due.payload_kg
        return due.payload_kg

    def _thrust_n(self, snapshot: Snapshot) -> float:
        if not self._thrust or self._events_kg == 0.0:
            return 0.0
        st = snapshot.state
        cos_tilt = 1.0 if st is None else math.cos(st.roll_rad) * math.cos(st.pitch_rad)
        return self._events_kg * G_MPS2 / max(cos_tilt, _MIN_COS_TILT)

    def update(self, snapshot: Snapshot) -> MassState:
        """Advance to ``snapshot.now_us``."""
        c = self.config
        t_s = snapshot.now_us * 1e-6
        due_kg = self._follow_announced(snapshot.now_us, snapshot.payload)
        fz = snapshot.measured.force_b_n[2] if snapshot.measured is not None else math.nan
        static_fz = self._static.update(t_s, fz)
        arm_est = -static_fz / G_MPS2 if math.isfinite(static_fz) else math.nan
        told = snapshot.payload_kg
        if told is None and math.isfinite(self._payload_kg):
            told = self._payload_kg  # the firmware's, with an announced change already due
        from_config = self._config_mass(told if due_kg is None else due_kg)
        from_estimate = c.uav_mass_kg + arm_est
        if due_kg is not None or c.mass_source == "config" or (
            c.mass_source == "config+estimate"
            and (snapshot.payload is not None or not math.isfinite(from_estimate))
        ):
            # An announced change: the configured masses and the new payload, at once (the
            # static-force estimate still holds the old payload's weight). With PAYLOAD the
            # firmware's payload is the estimate (its own, or the host's CORRECT): the static
            # force is only that payload's modelled weight, half a second later.
            candidate, source = from_config, "config"
        else:
            candidate, source = from_estimate, "estimate"
        thrust = self._thrust_n(snapshot)
        if not math.isfinite(candidate):
            return MassState(math.nan, math.nan, "unknown", arm_est, thrust, self._events_kg)
        if not math.isfinite(self._target):
            self._target = candidate
            self._limiter.value = candidate  # first value: no ramp from zero
        elif due_kg is not None:
            self._target = candidate
            self._limiter.value = candidate  # the weight changed at once: so does the mass
            self._static = StaticForceEstimator(c.mass_static_s, c.mass_static_force_n)
        elif abs(candidate - self._target) > c.mass_min_change_kg:
            self._target = candidate
            if self._thrust:
                # The autopilot keeps its thrust across a change of its mass parameter: a
                # step costs nothing, a ramp would restart its hover-thrust estimate each cycle.
                self._limiter.value = candidate
        dt = 0.0 if self._last_t is None else t_s - self._last_t
        self._last_t = t_s
        mass = self._limiter.step(self._target, dt)
        return MassState(mass, self._target, source, arm_est, thrust, self._events_kg)
