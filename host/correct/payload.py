"""The payload from the thrust that holds the vehicle in hover (the altitude loop's answer).

The firmware's online estimate reads joint 2's holding torque, which says nothing while the
link hangs straight down (docs/payload.md). The flight stack's thrust does: in a still hover
with the arm at rest, the collective thrust's vertical part carries the whole vehicle, so

    payload = mean((T_desired + T_added) cos(roll) cos(pitch)) / (g + a_z) - uav_kg - arm_kg

whatever the autopilot's own mass parameter says (its integrator has made up the rest); a_z
is the window's mean vertical acceleration (its change of vertical velocity over its length).
Its accuracy is that of the configured UAV and arm masses: 1 % of a 2.6 kg UAV is 26 g of
payload.

:class:`HoverPayload` averages it over ``payload_from_thrust_s`` of still hover (the UAV's
velocity below 5 cm/s vertically and 10 cm/s horizontally, the arm's plan at rest and its
joints still, the payload unchanged for as long), and when it differs from the payload the
firmware uses by more than ``payload_from_thrust_min_kg`` while the firmware has no confident
estimate of its own, asks for a PAYLOAD_EVENT ``CORRECT``: the payload was that all along
(knowledge, not new weight), announced ``NOTICE_S`` ahead so that the previews hold it. Only
with the firmware's ``payload_source`` set to an estimate: a payload the user told and wants
used is left alone.
"""

from __future__ import annotations

import math

from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.cycle import Snapshot
from uavarm.protocol import messages as m

# The correction takes effect this long after the command (previews then hold it: they come
# every 20 ms, and the corrections lead by at most 0.15 s).
NOTICE_S = 0.2
# After a command, or a change of the firmware's payload, the thrust settles this long.
SETTLE_S = 2.0
_MAX_VZ_MPS = 0.05
_MAX_VXY_MPS = 0.1
_MAX_JOINT_RATE_RAD_S = 0.05


class HoverPayload:
    """Payload from the hover thrust; proposes a CORRECT when the firmware's is off."""

    def __init__(self, config: CorrectionConfig) -> None:
        self.config = config
        self.enabled = config.payload_from_thrust and math.isfinite(config.uav_mass_kg)
        self.estimate_kg = math.nan  # the latest whole window's mean
        self._sum = 0.0
        self._n = 0
        self._since_us: int | None = None
        self._vz0 = 0.0  # vertical velocity at the window's start
        self._quiet_from_us = 0  # no window before this (a command, a payload change)
        self._changes: int | None = None
        self._outbox: list[m.PayloadEvent] = []
        self.commands_sent = 0

    def _restart(self, not_before_us: int) -> None:
        self._sum, self._n, self._since_us = 0.0, 0, None
        self._quiet_from_us = max(self._quiet_from_us, not_before_us)

    def _still(self, snapshot: Snapshot) -> bool:
        st, j = snapshot.state, snapshot.joint
        if st is None or j is None or snapshot.setpoint is None:
            return False
        v = st.vel_w_mps
        if abs(v[2]) > _MAX_VZ_MPS or math.hypot(v[0], v[1]) > _MAX_VXY_MPS:
            return False
        planned_still = all(r == 0.0 for r in j.planned_rate_rad_s)
        return planned_still and all(abs(r) < _MAX_JOINT_RATE_RAD_S for r in j.measured_rate_rad_s)

    def update(self, snapshot: Snapshot, thrust_added_n: float) -> None:
        """Take one cycle: ``thrust_added_n`` is the thrust addition published last cycle."""
        info = snapshot.payload
        if not self.enabled or info is None:
            return
        now = snapshot.now_us
        if self._changes is not None and info.changes != self._changes:
            self._restart(now + round(SETTLE_S * 1e6))
        self._changes = info.changes
        estimating = info.source != int(m.PayloadSource.CONFIGURED)
        if not estimating or info.events_pending or now < self._quiet_from_us:
            self._restart(0)
            return
        if not self._still(snapshot):
            self._restart(0)
            return
        st, sp = snapshot.state, snapshot.setpoint
        assert st is not None and sp is not None
        c = self.config
        arm = c.arm_mass_kg if math.isfinite(c.arm_mass_kg) else 0.0
        up = (sp.thrust_n + thrust_added_n) * math.cos(st.roll_rad) * math.cos(st.pitch_rad)
        self._sum += up
        self._n += 1
        if self._since_us is None:
            self._since_us, self._vz0 = now, st.vel_w_mps[2]
        span_s = (now - self._since_us) * 1e-6
        if span_s < c.payload_from_thrust_s:
            return
        a_z = (st.vel_w_mps[2] - self._vz0) / span_s
        total_kg = self._sum / self._n / (G_MPS2 + a_z)
        self.estimate_kg = max(total_kg - c.uav_mass_kg - arm, 0.0)
        self._restart(0)
        if info.estimate_confident:
            return  # the firmware's own estimate is better where it has one
        if abs(self.estimate_kg - info.in_use_kg) <= c.payload_from_thrust_min_kg:
            return
        self._outbox.append(
            m.PayloadEvent(
                t_us=round(NOTICE_S * 1e6), timing=m.PayloadTiming.AFTER_DELAY,
                kind=m.PayloadEventKind.CORRECT, mass_kg=self.estimate_kg,
                radius_m=info.in_use_radius_m,
            )
        )  # fmt: skip
        self.commands_sent += 1
        self._restart(now + round((NOTICE_S + SETTLE_S) * 1e6))

    def take_commands(self) -> list[m.PayloadEvent]:
        """Return the PAYLOAD_EVENTs to send (each once)."""
        out, self._outbox = self._outbox, []
        return out
