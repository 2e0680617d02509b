"""Method ``feedforward``: tilt and yaw that cancel the arm's wrench, led through the preview.

Tilt: :func:`uavarm.host.correct.frames.tilt_for_force` turns the thrust so that its horizontal
part cancels the arm's horizontal force (exact for the desired thrust vector, not a small-angle
formula), read from WRENCH_PREVIEW at now + attitude_tau + latency: the attitude loop follows
its reference with that time constant, and the command reaches it after that latency.

Yaw: a yaw-reference offset δ enters the identified yaw model exactly as a yaw error of -δ
does, through its ``c_ang`` term. Cancelling the torque term of the model then asks for

    c_ang δ(k) = sum_i b_i M_z(k - delay - i),   i.e.  δ(t) = sum_i (b_i / c_ang) M_z(t - lag_i ts)

(the model inverted; for eq. 46 the static δ = p7/p6 M_z). A yaw loop with integral action has
sum b ≈ 0 and the offset becomes a transient around torque changes, as it must. The yaw
path's own dynamics are in the model, so only the latency leads it (``yaw_lead_s``). The torque
at each needed time comes from the preview where it covers it, else from the measured wrench
(no lead; the reason says so).

Payload changes: a pick-up or release announced ahead is in the preview before it happens,
and is fed forward like any other change of the arm's wrench. A change that is knowledge only
(the firmware adopted its online payload estimate, or ``m3_kg`` was set: WRENCH counts a
change that was no PAYLOAD_EVENT) steps the wrench while the vehicle, which carried that
payload all along, does not move: the autopilot's integrator has been gathering the torque
the feed-forward did not know of. So once the preview shows the corrected payload, the torque
feed-forward counts the correction as held by the integrator as far as the loop's integrator
would have gathered it since the payload last changed (the announced event the correction
corrects: ``TorqueFeedforward.absorb``; all of it when none was announced), the model's
residual check starts over from the new wrench, and the plan's anchor ignores the previews of
the payload before.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from uavarm.host.correct.attitude_loop import (
    OffsetTorque,
    TorqueFeedforward,
    attitude_loop_from_config,
)
from uavarm.host.correct.base import Corrector, RawCorrection
from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.coupling import AttitudeResponse, yaw_torque_of_base_acceleration
from uavarm.host.correct.frames import (
    G_MPS2,
    euler_additions_for_body_offset,
    tilt_for_force,
    yaw_torque_of_effective_gravity,
)
from uavarm.host.correct.mass import MassState
from uavarm.host.correct.payload import HoverPayload
from uavarm.host.correct.plan import PlanHistory
from uavarm.host.correct.tracking import ModelTracker
from uavarm.host.cycle import (
    Snapshot,
    UavStateEstimate,
    Vec3,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.model import DisturbanceModel
from uavarm.protocol.messages import Message


@dataclass(frozen=True)
class YawInversion:
    """δ(t) = sum_i gains[i] M_z(t - lags_s[i]): the yaw offset cancelling the arm's yaw torque."""

    lags_s: tuple[float, ...]
    gains_rad_per_nm: tuple[float, ...]
    source: str

    @property
    def static_gain_rad_per_nm(self) -> float:
        """Offset per N m of a constant torque."""
        return sum(self.gains_rad_per_nm)


def yaw_inversion(model: DisturbanceModel, thesis: bool = False) -> YawInversion | None:
    """Invert the yaw model's torque path (None without a yaw model with a yaw-error term)."""
    yaw = model.thesis_axis("yaw") if thesis else model.axes.get("yaw")
    if yaw is None or "ang_err" not in yaw.structure.feedback:
        return None
    s = yaw.structure
    named = yaw.named()
    c = named["c_ang_err"]
    if abs(c) < 1e-9:
        return None
    lags = tuple((s.delay + i) * model.ts_s for i in range(s.input_lags))
    gains = tuple(named[f"b_torque_b_z_lag{s.delay + i}"] / c for i in range(s.input_lags))
    return YawInversion(lags, gains, "thesis eq. 46" if thesis else "selected yaw model")


def yaw_gain_from_model(model: DisturbanceModel) -> float | None:
    """Return the static yaw offset per N m of constant arm yaw torque (selected model)."""
    inv = yaw_inversion(model)
    return None if inv is None else inv.static_gain_rad_per_nm


class FeedforwardCorrector(Corrector):
    """Cancel the predicted arm force and torque, led by the attitude loop's delay."""

    method = "feedforward"

    def __init__(self, config: CorrectionConfig, model: DisturbanceModel | None = None) -> None:
        super().__init__(config)
        loop = attitude_loop_from_config(config)
        self.yaw: YawInversion | None = None
        self.yaw_from_loop = False
        if config.yaw_gain_rad_per_nm is not None:
            self.yaw = YawInversion((0.0,), (config.yaw_gain_rad_per_nm,), "configured gain")
        elif config.yaw_method == "loop" and loop is not None:
            self.yaw_from_loop = True
        elif model is not None:
            self.yaw = yaw_inversion(model, thesis=config.yaw_model == "thesis")
        self.tilt_from_loop = config.torque_feedforward and loop is not None
        self.torque_ff: TorqueFeedforward | None = (
            TorqueFeedforward(loop)
            if loop is not None and (self.tilt_from_loop or self.yaw_from_loop)
            else None
        )
        self._torque_gap = False
        self._response = (
            AttitudeResponse(loop, config.motor_time_constant_s)
            if loop is not None and self.torque_ff is not None and config.inertial_coupling
            else None
        )
        self._offset_torque = (
            OffsetTorque(loop) if loop is not None and self.torque_ff is not None else None
        )
        self._mz_history: deque[tuple[int, float]] = deque(maxlen=64)
        self._plans = PlanHistory()
        self._anchor: FloatArray | None = None
        c = config
        self._anchor_tau_s: FloatArray | None = (
            None
            if c.anchor_tau_s is None and c.yaw_anchor_tau_s is None
            else np.array(
                [math.inf if c.anchor_tau_s is None else c.anchor_tau_s] * 5
                + [math.inf if c.yaw_anchor_tau_s is None else c.yaw_anchor_tau_s]
            )
        )
        self._anchor_t_us: int | None = None
        # Payload knowledge changes (WRENCH: changes that were not events) and the payload
        # schedule whose preview the torque feed-forward waits for to start over.
        self._knowledge: int | None = None
        self._rebase_rev: int | None = None
        self._events: int | None = None  # WRENCH payload events seen
        self._event_us: int | None = None  # when the latest of them took effect (about)
        self._last_torque_target: Vec3 | None = None
        self.hover_payload = HoverPayload(config)
        if model is not None and not self.oracle:
            axes = tuple(a for a in ("x", "y", "yaw") if a in model.axes)
            self.tracker = ModelTracker(model, config, thesis=False, axes=axes)

    def _describe(self) -> str:
        if self.yaw_from_loop:
            yaw = "yaw through the configured attitude loop"
        elif self.yaw is not None:
            yaw = f"yaw from the {self.yaw.source}"
        else:
            yaw = "yaw not corrected (no yaw model, no attitude loop configured)"
        torque = (
            "torque fed forward"
            if self.torque_ff is not None
            else "torque not fed forward (no attitude loop: [correction] uav_j*_kgm2)"
        )
        model = (
            "residuals checked against the identified model"
            if self.tracker is not None
            else "no identified model to check residuals against"
        )
        return f"tilt from WRENCH_PREVIEW; {yaw}; {torque}; {model}"

    def _preview(self, snapshot: Snapshot) -> WrenchPreview | None:
        return snapshot.preview

    def _usable_preview(self, snapshot: Snapshot) -> WrenchPreview | None:
        p = self._preview(snapshot)
        if p is not None and snapshot.now_us - p.received_us <= self.config.preview_max_age_s * 1e6:
            return p
        return None

    def _follow_plan(self, snapshot: Snapshot, now_wrench: WrenchSample) -> None:
        """Keep the previews, and the plan's offset from the wrench the arm really exerts.

        The offset (measured minus planned at the measurement's time: servo sag under load,
        the arm model's error) is smoothed over ``anchor_tau_s`` and added to the plan ahead.
        """
        p = self._usable_preview(snapshot)
        if p is None:
            self._plans.clear()
            self._anchor = None
            return
        self._plans.add(p)
        taus = self._anchor_tau_s
        if taus is None or now_wrench.t_us == self._anchor_t_us:
            return
        mp = now_wrench.payload
        if mp is not None and p.payload_rev is not None and p.payload_rev != mp.rev:
            return  # the plan of another payload: no offset to learn from it
        planned = self._plans.at(now_wrench.t_us)
        if planned is None:
            return
        offset = now_wrench.as_array() - planned
        if self._anchor is None or self._anchor_t_us is None:
            self._anchor = np.where(np.isfinite(taus), offset, 0.0)
        else:
            dt = max(now_wrench.t_us - self._anchor_t_us, 0) * 1e-6
            gain = np.minimum(1.0, dt / taus)  # 0 where the channel is not anchored (inf)
            self._anchor = self._anchor + gain * (offset - self._anchor)
        self._anchor_t_us = now_wrench.t_us

    def _plan_at(self, snapshot: Snapshot, lead_s: float) -> tuple[FloatArray | None, str]:
        """Return the plan ``lead_s`` ahead, as the arm will follow it (``arm_lag_s`` later)."""
        p = self._usable_preview(snapshot)
        if p is None:
            return None, "no preview: measured wrench, no lead"
        t = snapshot.now_us + (lead_s - self.config.arm_lag_s) * 1e6
        w = self._plans.at(t)
        note = "" if t <= p.end_us else "preview shorter than the lead: its last sample used"
        if w is None:
            w, note = p.at(t), "preview history too short for the arm's lag"
        if self._anchor is not None:
            w = w + self._anchor
        return w, note

    def _target(
        self, snapshot: Snapshot, now_wrench: WrenchSample
    ) -> tuple[FloatArray, str]:
        w, note = self._plan_at(snapshot, self.config.lead_s)
        return (now_wrench.as_array(), note) if w is None else (w, note)

    def _torque_target(
        self,
        snapshot: Snapshot,
        now_wrench: WrenchSample,
        mass_kg: float,
        command_rad: tuple[float, float],
    ) -> tuple[Vec3, str]:
        """Arm torque the loop's output must meet: the plan torque_lead_s ahead.

        The yaw part adds what the firmware's level, non-rotating UAV leaves out: the arm's
        weight tilted by its own force (:func:`yaw_torque_of_effective_gravity`, for the total
        mass ``mass_kg``) and the arm's reaction to the UAV's roll and pitch accelerations
        (:func:`yaw_torque_of_base_acceleration`, predicted from ``command_rad``, the roll and
        pitch the position controller commands).
        """
        leads = self._torque_leads_s()
        plans = {lead: self._plan_at(snapshot, lead) for lead in dict.fromkeys(leads)}
        w, note = plans[leads[2]]
        if w is None:
            f, t = now_wrench.force_b_n, now_wrench.torque_b_nm
            note = "no preview: measured torque, no lead"
        else:
            # Each axis's torque from the plan its own lead ahead (the loop's lag on that axis).
            wx, wy = plans[leads[0]][0], plans[leads[1]][0]
            assert wx is not None and wy is not None
            f = (float(w[0]), float(w[1]), float(w[2]))
            t = (float(wx[3]), float(wy[4]), float(w[5]))
        extra = 0.0
        if self._level_model(snapshot, from_preview=w is not None):
            extra = yaw_torque_of_effective_gravity(f, t, mass_kg) + self._coupling_nm(
                snapshot, command_rad
            )
        return (t[0], t[1], t[2] + extra), note

    def _torque_leads_s(self) -> tuple[float, float, float]:
        """How far ahead each axis reads the plan: the rotors' lead plus the loop's torque lag."""
        base = self.config.torque_lead_s
        loop = None if self.torque_ff is None else self.torque_ff.loop
        if loop is None:
            return (base, base, base)
        return (
            base + loop.torque_lag_s(0),
            base + loop.torque_lag_s(1),
            base + loop.torque_lag_s(2),
        )

    def _coupling_nm(self, snapshot: Snapshot, command_rad: tuple[float, float]) -> float:
        """Return the yaw torque the roll/pitch acceleration torque_lead_s ahead asks for."""
        response, inertia = self._response, snapshot.inertia
        if response is None:
            return 0.0
        if inertia is None:
            response.reset()
            return 0.0
        j = inertia.combined_c_kgm2
        j_xy = (float(j[0, 0]), float(j[1, 1]))
        response.advance(snapshot.now_us, command_rad, j_xy)
        alpha = response.acceleration_ahead(max(self._torque_leads_s()[2], 0.0), j_xy)
        return yaw_torque_of_base_acceleration(j, alpha)

    def _level_model(self, snapshot: Snapshot, from_preview: bool) -> bool:
        """Tell whether the wrench used is the firmware's level-UAV model (not the truth)."""
        return True

    def _torque_offsets(
        self,
        snapshot: Snapshot,
        now_wrench: WrenchSample,
        mass_kg: float,
        command_rad: tuple[float, float],
    ) -> tuple[Vec3, str]:
        """Angle offsets of the torque feed-forward (zeros when it is off)."""
        ff = self.torque_ff
        if ff is None:
            return (0.0, 0.0, 0.0), ""
        target, note = self._torque_target(snapshot, now_wrench, mass_kg, command_rad)
        # After a telemetry gap the real integrator has absorbed whatever changed meanwhile;
        # after a payload correction it had held the torque all along.
        p = self._usable_preview(snapshot)
        corrected = (
            self._rebase_rev is not None and p is not None and p.payload_rev == self._rebase_rev
        )
        if (snapshot.now_us - now_wrench.t_us) * 1e-6 >= self.config.stale_after_s:
            self._torque_gap = True
        elif self._torque_gap:
            self._torque_gap = False
            self._rebase_rev = None
            ff.reset(target)
            if self._offset_torque is not None:
                self._offset_torque.reset()
        elif corrected and self._last_torque_target is not None:
            self._rebase_rev = None
            last = self._last_torque_target
            since = (
                math.inf if self._event_us is None else (snapshot.now_us - self._event_us) * 1e-6
            )
            ff.absorb((target[0] - last[0], target[1] - last[1], target[2] - last[2]), since)
        self._last_torque_target = target
        return ff.step(snapshot.now_us, target).offset_rad, note

    def take_commands(self) -> list[Message]:
        """Return the firmware commands this method asks for (the daemon sends them once).

        A PAYLOAD_EVENT CORRECT when the payload from the hover thrust says the firmware's is
        off (:class:`~uavarm.host.correct.payload.HoverPayload`).
        """
        return list(self.hover_payload.take_commands())

    def _follow_payload(self, now_wrench: WrenchSample) -> None:
        """Notice a payload correction (a change that was no event): start the checks over."""
        mp = now_wrench.payload
        if mp is None:
            return
        if self._events is not None and mp.events != self._events:
            self._event_us = now_wrench.t_us
        self._events = mp.events
        knowledge = mp.changes - mp.events
        if self._knowledge is not None and knowledge != self._knowledge:
            self._rebase_rev = mp.rev
            if self.tracker is not None:
                self.tracker.rebaseline(now_wrench.as_array())
        self._knowledge = knowledge

    def _torque_equivalent(self, offsets_rad: Vec3, dt_s: float) -> Vec3:
        ot = self._offset_torque
        return (0.0, 0.0, 0.0) if ot is None else ot.step(offsets_rad, dt_s)

    def _measured_mz(self, t_us: float) -> float:
        """Measured yaw torque at or just before ``t_us`` (the oldest kept if earlier)."""
        hist = self._mz_history
        for t, mz in reversed(hist):
            if t <= t_us:
                return mz
        return hist[0][1]

    def _yaw_offset(self, snapshot: Snapshot, now_wrench: WrenchSample) -> float:
        inv = self.yaw
        assert inv is not None
        c = self.config
        if not self._mz_history or self._mz_history[-1][0] != now_wrench.t_us:
            self._mz_history.append((now_wrench.t_us, now_wrench.torque_b_nm[2]))
        p = self._usable_preview(snapshot)
        # Without a preview there is no future torque: the taps sit on the measured past.
        lead_s = 0.0 if p is None else (c.yaw_lead_s if c.yaw_lead_s is not None else c.latency_s)
        total = 0.0
        for lag_s, gain in zip(inv.lags_s, inv.gains_rad_per_nm, strict=True):
            t = snapshot.now_us + (lead_s - lag_s) * 1e6
            covered = p is not None and p.covers(int(t))
            mz = float(p.at(t)[5]) if covered and p is not None else self._measured_mz(t)
            total += gain * mz
        return total

    def _compute(
        self, snapshot: Snapshot, state: UavStateEstimate, mass: MassState
    ) -> RawCorrection:
        now_wrench = self._wrench(snapshot)
        if now_wrench is None:
            return RawCorrection(ok=False, note="no wrench")
        self._follow_payload(now_wrench)
        self.hover_payload.update(snapshot, mass.thrust_n)
        if self.tracker is not None:
            self.tracker.advance(snapshot, state, now_wrench.as_array())
        self._follow_plan(snapshot, now_wrench)
        w, note = self._target(snapshot, now_wrench)
        desired = snapshot.setpoint
        if desired is not None and desired.thrust_n > 0.0:
            thrust, roll0, pitch0 = desired.thrust_n, desired.roll_rad, desired.pitch_rad
        elif math.isfinite(mass.mass_kg):
            roll0, pitch0 = state.roll_rad, state.pitch_rad
            thrust = mass.mass_kg * G_MPS2 / max(math.cos(roll0) * math.cos(pitch0), 0.5)
        else:
            return RawCorrection(ok=False, note="no mass parameter and no desired thrust")
        droll, dpitch = tilt_for_force(float(w[0]), float(w[1]), thrust, roll0, pitch0)
        # The roll and pitch the position controller commands (see coupling.py: adding the
        # correction's own tilt made the prediction worse).
        command = (roll0, pitch0)
        offsets, torque_note = self._torque_offsets(snapshot, now_wrench, mass.mass_kg, command)
        body = (
            offsets[0] if self.tilt_from_loop else 0.0,
            offsets[1] if self.tilt_from_loop else 0.0,
            offsets[2] if self.yaw_from_loop else 0.0,
        )
        # The torque offsets are a body-frame turn of the tilted setpoint, not Euler sums
        # (see euler_additions_for_body_offset: the sums leak roll x pitch into yaw).
        t_roll, t_pitch, t_yaw = (
            euler_additions_for_body_offset(roll0 + droll, pitch0 + dpitch, body)
            if any(body)
            else (0.0, 0.0, 0.0)
        )
        droll += t_roll
        dpitch += t_pitch
        if self.yaw_from_loop:
            dyaw = t_yaw
        elif self.yaw is None:
            dyaw = t_yaw
            note = "; ".join(n for n in (note, "no yaw model: yaw not corrected") if n)
        else:
            dyaw = self._yaw_offset(snapshot, now_wrench) + t_yaw
        if self.torque_ff is None:
            torque_note = "no attitude loop configured: torque not fed forward"
        note = "; ".join(n for n in (note, torque_note) if n)
        return RawCorrection(
            droll,
            dpitch,
            dyaw,
            note=note,
            torque_roll_rad=t_roll,
            torque_pitch_rad=t_pitch,
            torque_yaw_rad=dyaw if self.yaw_from_loop else 0.0,
        )
