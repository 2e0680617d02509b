"""The part every correction method shares: mass update, gating, clamping, rate limit, fade.

A method supplies :meth:`Corrector._compute` (the raw additions it wants this cycle) and says
which telemetry it relies on. :meth:`Corrector.step` then, in this order: updates the mass
parameter; zeroes the target when there is no data, the gate is off (residuals) or telemetry is
stale; clamps it (tilt magnitude, yaw, offset); rate-limits it; and scales it by the staleness
fade, so that at ``stale_after_s`` the output is exactly zero and it ramps back up from zero
when telemetry returns.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.gate import GateState, PreviewCheck, ResidualGate
from uavarm.host.correct.mass import MassState, MassUpdater
from uavarm.host.correct.shaping import RateLimiter, clamp, clamp_tilt, staleness_fade
from uavarm.host.correct.tracking import ModelTracker
from uavarm.host.cycle import (
    ZERO3,
    Correction,
    CorrectionStatus,
    Snapshot,
    UavStateEstimate,
    Vec3,
    WrenchSample,
)
from uavarm.host.ident.model import DisturbanceModel


@dataclass(frozen=True)
class RawCorrection:
    """What a method wants before any shaping; ``ok`` False means it has nothing to go on."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    offset_w_m: Vec3 = ZERO3
    ok: bool = True
    note: str = ""
    # The part of roll/pitch/yaw that meets an arm torque: the attitude loop turns it into
    # torque, not into a tilt, so the model's residual check must count it as torque.
    torque_roll_rad: float = 0.0
    torque_pitch_rad: float = 0.0
    torque_yaw_rad: float = 0.0
    fault: bool = False  # the model's output was not finite: switched off (note says why)

    def nonfinite(self) -> list[str]:
        """Name the fields that are not finite numbers."""
        values = {
            "roll_rad": self.roll_rad,
            "pitch_rad": self.pitch_rad,
            "yaw_rad": self.yaw_rad,
            "offset_w_m": math.fsum(abs(v) for v in self.offset_w_m),
            "torque_roll_rad": self.torque_roll_rad,
            "torque_pitch_rad": self.torque_pitch_rad,
            "torque_yaw_rad": self.torque_yaw_rad,
        }
        return [name for name, v in values.items() if not math.isfinite(v)]


class Corrector(ABC):
    """One correction method; call :meth:`step` once per daemon cycle (100 Hz).

    A corrector is itself the daemon's correction step (``corrector(snapshot)`` is
    :meth:`step`).
    """

    method: ClassVar[str] = ""
    oracle: ClassVar[bool] = False
    uses_gate: ClassVar[bool] = True
    # False: the mass parameter is never published (NaN), whatever the configuration says.
    publishes_mass: ClassVar[bool] = True

    def __init__(self, config: CorrectionConfig) -> None:
        self.config = config
        self._mass = MassUpdater(config)
        self._roll = RateLimiter(config.tilt_rate_rad_s)
        self._pitch = RateLimiter(config.tilt_rate_rad_s)
        self._yaw = RateLimiter(config.yaw_rate_rad_s)
        self._offset = [RateLimiter(config.offset_rate_mps) for _ in range(3)]
        self._gate = ResidualGate(config.residual_recover_s)
        self._preview_check = PreviewCheck(
            config.lead_s,
            config.residual_tau_s,
            offset_tau_s=config.preview_offset_tau_s,
            bounds=(config.preview_force_bound_n, config.preview_torque_bound_nm),
        )
        self._last_now_us: int | None = None
        self._last_checked_us: int | None = None
        self.tracker: ModelTracker | None = None
        self._model_fault = ""
        self._model_ok_since_us: int | None = None

    def _attach_tracker(
        self, model: DisturbanceModel, form: str, wanted: tuple[str, ...]
    ) -> None:
        """Track the model's axes among ``wanted`` (``form``: "thesis" or "selected").

        Raises
        ------
        ValueError
            When the model has neither an x nor a y axis in that form.
        """
        thesis_forms = form == "thesis"
        axes = tuple(
            a
            for a in wanted
            if (model.thesis_axis(a) if thesis_forms else model.axes.get(a)) is not None
        )
        if "x" not in axes and "y" not in axes:
            raise ValueError(f"{self.method} method needs an x or y model ({form} form)")
        self.tracker = ModelTracker(model, self.config, thesis=thesis_forms, axes=axes)

    # ---- what a method provides ----------------------------------------------------------
    def _wrench(self, snapshot: Snapshot) -> WrenchSample | None:
        """Return the wrench this method relies on (the oracle: the true one)."""
        return snapshot.measured

    def _torque_equivalent(self, offsets_rad: Vec3, dt_s: float) -> Vec3:
        """Return the torque the attitude loop adds for these applied torque offsets (N m)."""
        return ZERO3

    @abstractmethod
    def _compute(
        self, snapshot: Snapshot, state: UavStateEstimate, mass: MassState
    ) -> RawCorrection:
        """Compute the raw additions for this cycle."""

    # ---- shared ----------------------------------------------------------------------------
    def _gate_state(self, snapshot: Snapshot) -> GateState:
        c = self.config
        ratios: dict[str, float] = {}
        self._preview_check.add(snapshot.preview)
        m = snapshot.measured
        if m is not None and m.t_us != self._last_checked_us:
            self._last_checked_us = m.t_us
            self._preview_check.update(m, snapshot.payload)
        ratios["preview force"] = self._preview_check.force_rms_n / c.preview_force_bound_n
        ratios["preview torque"] = self._preview_check.torque_rms_nm / c.preview_torque_bound_nm
        if self.tracker is not None:
            ratios.update(self.tracker.ratios)
        return self._gate.update(snapshot.now_us * 1e-6, ratios)

    def __call__(self, snapshot: Snapshot) -> Correction:
        """Run :meth:`step` (the daemon's correction step)."""
        return self.step(snapshot)

    def describe(self) -> tuple[str, ...]:
        """Return what this corrector will do, one line per fact (logged at the daemon's start)."""
        c = self.config
        details = self._describe()
        lines = [f"correction method {self.method}" + (f": {details}" if details else "")]
        if not self.publishes_mass:
            lines.append(
                f"method {self.method} publishes no mass parameter (NaN: the flight stack keeps "
                "its own); mass_only updates it without any other correction"
            )
        elif not math.isfinite(c.uav_mass_kg):
            what = (
                "no mass parameter is published (NaN: the flight stack keeps its own)"
                if self.method == "mass_only"
                else "no mass parameter is published (NaN: the flight stack keeps its own); "
                "the tilt is computed from the flight stack's desired thrust"
            )
            lines.append(f"[correction] uav_mass_kg is not configured: {what}")
        return tuple(lines)

    def _describe(self) -> str:
        """Return the method's own details for :meth:`describe` (empty: none)."""
        return ""

    def _latch_model_fault(self, now_us: int, fault: str) -> str:
        """Keep a model fault until the output has been usable for ``residual_recover_s``."""
        if fault:
            self._model_fault = self._model_fault or fault
            self._model_ok_since_us = None
        elif self._model_fault:
            if self._model_ok_since_us is None:
                self._model_ok_since_us = now_us
            if (now_us - self._model_ok_since_us) * 1e-6 >= self.config.residual_recover_s:
                self._model_fault = ""
        return self._model_fault

    def configured_masses_kg(self) -> tuple[float, float, float] | None:
        """Return the UAV, arm and payload masses configured (None without a UAV mass).

        The daemon's shell bounds the published mass parameter around them.
        """
        c = self.config
        if not (math.isfinite(c.uav_mass_kg) and c.uav_mass_kg > 0.0):
            return None
        arm = c.arm_mass_kg if math.isfinite(c.arm_mass_kg) else 0.0
        payload = c.payload_kg if math.isfinite(c.payload_kg) else 0.0
        return (c.uav_mass_kg, arm, payload)

    def step(self, snapshot: Snapshot) -> Correction:
        """Compute this cycle's correction.

        Nothing is computed (and no filter advances) until the flight stack has reported a
        UAV state: the answer is then ``NO_DATA``.
        """
        state = snapshot.state
        if state is None:
            return Correction(
                method=self.method, status=CorrectionStatus.NO_DATA, oracle=self.oracle
            )
        c = self.config
        now = snapshot.now_us
        dt = (
            0.0
            if self._last_now_us is None
            else min(max((now - self._last_now_us) * 1e-6, 0.0), 0.1)
        )
        self._last_now_us = now
        mass = self._mass.update(snapshot)
        source = self._wrench(snapshot)
        wrench_age = math.inf if source is None else (now - source.t_us) * 1e-6
        state_t = snapshot.state_rx_us if snapshot.state_rx_us is not None else state.t_us
        state_age = (now - state_t) * 1e-6
        fade = min(
            staleness_fade(wrench_age, c.fade_start_s, c.stale_after_s),
            staleness_fade(state_age, c.fade_start_s, c.stale_after_s),
        )
        raw = (
            self._compute(snapshot, state, mass)
            if source is not None
            else RawCorrection(ok=False, note="no wrench telemetry yet")
        )
        fault = self._latch_model_fault(now, _model_fault(raw) if raw.ok else "")
        if fault:  # a model that diverged (or NaN that got in): nothing of it is shaped
            raw = RawCorrection(ok=False, fault=True, note=fault)
        gate = (
            self._gate_state(snapshot)
            if c.residual_switch and self.uses_gate
            else GateState(True, "")
        )
        live = raw.ok and gate.on and fade > 0.0
        roll_t, pitch_t = (
            clamp_tilt(raw.roll_rad, raw.pitch_rad, c.max_tilt_rad) if live else (0.0, 0.0)
        )
        yaw_t = clamp(raw.yaw_rad, c.max_yaw_rad) if live else 0.0
        off_t = [clamp(v, c.max_offset_m) if live else 0.0 for v in raw.offset_w_m]
        roll = self._roll.step(roll_t, dt) * fade
        pitch = self._pitch.step(pitch_t, dt) * fade
        yaw = self._yaw.step(yaw_t, dt) * fade
        offset = tuple(lim.step(t, dt) * fade for lim, t in zip(self._offset, off_t, strict=True))
        # Clamps and rate limits rarely touch the torque part; the fade scales everything.
        k = fade if live else 0.0
        tr, tp, ty = raw.torque_roll_rad * k, raw.torque_pitch_rad * k, raw.torque_yaw_rad * k
        torque_eq = self._torque_equivalent((tr, tp, ty), dt)
        if self.tracker is not None:
            tilted_kg = _tilted_mass_kg(snapshot, mass)
            self.tracker.record_applied(roll - tr, pitch - tp, tilted_kg, torque_eq)
        status, reason = self._status(source, raw, gate, fade, wrench_age, state_age)
        return Correction(
            method=self.method,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            offset_w_m=(offset[0], offset[1], offset[2]),
            mass_kg=mass.mass_kg if self.publishes_mass else math.nan,
            thrust_n=mass.thrust_n if self.publishes_mass else 0.0,
            status=status,
            reason=reason,
            oracle=self.oracle,
        )

    def _status(
        self,
        source: WrenchSample | None,
        raw: RawCorrection,
        gate: GateState,
        fade: float,
        wrench_age_s: float,
        state_age_s: float,
    ) -> tuple[CorrectionStatus, str]:
        note = raw.note
        if raw.fault:
            return CorrectionStatus.OFF, note
        if source is None or not raw.ok:
            return CorrectionStatus.NO_DATA, note or "no data"
        if fade == 0.0:
            which = "wrench" if wrench_age_s >= state_age_s else "UAV state"
            age = max(wrench_age_s, state_age_s)
            return CorrectionStatus.STALE, f"{which} telemetry {age * 1e3:.0f} ms old"
        if not gate.on:
            return CorrectionStatus.OFF_RESIDUAL, gate.reason
        if fade < 1.0:
            age = max(wrench_age_s, state_age_s)
            return CorrectionStatus.FADING, f"telemetry {age * 1e3:.0f} ms old; {note}".rstrip("; ")
        return CorrectionStatus.ACTIVE, note


# A raw correction beyond these is no correction but a model that went wrong (a diverging
# prediction, absurd coefficients): a tilt or yaw of more than 90 degrees is no attitude
# correction at all, and the arm cannot push the UAV 10 m off its reference.
IMPLAUSIBLE_ANGLE_RAD = math.pi / 2.0
IMPLAUSIBLE_OFFSET_M = 10.0


def _model_fault(raw: RawCorrection) -> str:
    """Say why ``raw`` cannot be a correction ("" when it can): not finite, or absurdly large."""
    bad = raw.nonfinite()
    if bad:
        return f"model output not finite: {', '.join(bad)}"
    tilt = math.hypot(raw.roll_rad, raw.pitch_rad)
    offset = max(abs(v) for v in raw.offset_w_m)
    for what, value, bound, unit in (
        ("tilt", tilt, IMPLAUSIBLE_ANGLE_RAD, "rad"),
        ("yaw", abs(raw.yaw_rad), IMPLAUSIBLE_ANGLE_RAD, "rad"),
        ("offset", offset, IMPLAUSIBLE_OFFSET_M, "m"),
    ):
        if value > bound:
            return f"model output implausible ({what} over {bound:.3g} {unit})"
    return ""


def _tilted_mass_kg(snapshot: Snapshot, mass: MassState) -> float:
    """Return the mass whose thrust the applied tilt turns (for the model's residual check).

    The mass parameter when known; without one, the flight stack's desired thrust over g
    (what the tilt really turns), so that an unconfigured UAV mass does not make the check
    count the correction's own force as a model error. NaN when neither is known.
    """
    if math.isfinite(mass.mass_kg):
        return mass.mass_kg
    sp = snapshot.setpoint
    if sp is not None and sp.thrust_n > 0.0:
        return sp.thrust_n / G_MPS2
    return math.nan
