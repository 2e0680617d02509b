"""The sawtooth weighting of the thesis's fig. 19.

The thesis multiplies the predicted acceleration by "a sawtooth signal that gradually weakens
the desired acceleration", with a gradient found by experiment, to stop the UAV oscillating
against its own position controller. Its figure is not reproduced in the text, so this is the
reading used here: at the onset of a disturbance episode the weight jumps to 1 and falls
linearly to 0 over ``duration_s``. The early part of an arm motion, where the prediction is
surest and the position loop has not reacted yet, gets full weight; later, when the position
controller has taken over, the feed-forward steps back.

An episode starts with every arm motion the firmware begins (:class:`MotionOnset`: its
JOINT_STATE's planned joint rates leave zero, or a new trajectory replaces a running one), as
the thesis's own node commanded the moves and knew when each began. Without JOINT_STATE the
predicted acceleration itself triggers a tooth (``Sawtooth.step``: above a threshold after it
has stayed below it for ``rearm_s``); that reading depends on the model's gain, and a model
that predicts small accelerations never triggers it.
"""

from __future__ import annotations

from uavarm.host.cycle import JointSample

#: Planned joint rate below which the firmware's plan counts as holding still (rad/s).
STILL_RATE_RAD_S = 1.0e-3


def sawtooth_weight(since_onset_s: float, duration_s: float) -> float:
    """One tooth: 1 at the onset, falling linearly to 0 at ``duration_s``, 0 outside."""
    if since_onset_s < 0.0 or since_onset_s >= duration_s:
        return 0.0
    return 1.0 - since_onset_s / duration_s


class MotionOnset:
    """Tells when the firmware begins an arm motion, from its JOINT_STATE."""

    def __init__(self, still_rad_s: float = STILL_RATE_RAD_S) -> None:
        self.still_rad_s = still_rad_s
        self._moving = False
        self._trajectory: int | None = None
        self._last_t_us: int | None = None

    def update(self, joint: JointSample | None) -> bool:
        """Return True when ``joint`` (the newest JOINT_STATE) shows a motion starting."""
        if joint is None or joint.t_us == self._last_t_us:
            return False
        self._last_t_us = joint.t_us
        moving = max(abs(r) for r in joint.planned_rate_rad_s) > self.still_rad_s
        onset = moving and (not self._moving or joint.trajectory_id != self._trajectory)
        self._moving = moving
        if moving:
            self._trajectory = joint.trajectory_id
        return onset


class Sawtooth:
    """Episode-triggered sawtooth weight."""

    def __init__(self, duration_s: float, trigger: float, rearm_s: float) -> None:
        if duration_s <= 0.0:
            raise ValueError("sawtooth duration must be positive")
        self.duration_s = duration_s
        self.trigger = trigger
        self.rearm_s = rearm_s
        self.reset()

    def reset(self) -> None:
        """Armed, no episode."""
        self._armed = True
        self._onset_s: float | None = None
        self._quiet_since_s: float | None = None

    @property
    def onset_s(self) -> float | None:
        """Start of the current (or last) tooth."""
        return self._onset_s

    def start(self, t_s: float) -> None:
        """Begin a tooth at ``t_s`` (an arm motion began)."""
        self._onset_s = t_s

    def weight(self, t_s: float) -> float:
        """Weight of the current tooth at ``t_s`` (0 before the first and after each)."""
        if self._onset_s is None:
            return 0.0
        return sawtooth_weight(t_s - self._onset_s, self.duration_s)

    def step(self, t_s: float, magnitude: float) -> float:
        """Weight at ``t_s`` when the weighted signal's ``magnitude`` triggers the teeth."""
        if abs(magnitude) >= self.trigger:
            if self._armed:
                self._onset_s = t_s
                self._armed = False
            self._quiet_since_s = None
        else:
            if self._quiet_since_s is None:
                self._quiet_since_s = t_s
            if t_s - self._quiet_since_s >= self.rearm_s:
                self._armed = True
        return self.weight(t_s)
