"""The loopback's command mix and the firmware behaviour it expects (pure).

:class:`CommandMix` draws random commands from a seeded generator: parameter writes and reads,
torque on/off, joint targets within the limits, STOP, and commands built to be refused
(unknown parameters, values over their limits, NaN, bad enum values, motion with torque off,
servo parameters with torque on, a wrong bootloader magic). Each comes with the answer the
firmware must give (ACK, or NACK with its code), computed from :class:`FirmwareModel`, the
host's picture of the firmware's mode, torque and parameters.

A command's answer depends on the firmware state when it executes, so commands declare what
they read and write (``"mode"``, ``"param:<id>"``); the runner keeps two conflicting commands
from being in flight together, and the expectation is computed when the command is sent, from
the model as every earlier answer left it. Torque changes take effect on the servo bus a few
milliseconds after their ACK, so mode-dependent commands also wait until a STATUS shows the
torque as requested (:meth:`CommandMix.observe_torque`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from uavarm.protocol.messages import (
    BOOTLOADER_MAGIC,
    PARAMS,
    PARAMS_BY_ID,
    PARAMS_BY_NAME,
    ClearFaults,
    EnterBootloader,
    FaultBit,
    GetParam,
    IkBranch,
    Message,
    Mode,
    NackCode,
    ParamId,
    ParamType,
    SetCartesianTarget,
    SetJointTarget,
    SetParam,
    Stop,
    StopKind,
    Torque,
)

MODE = "mode"

# The firmware's kSevereFaults (core/app/app.hpp): latched, they block torque and motion.
SEVERE_FAULTS = (
    FaultBit.HEARTBEAT_TIMEOUT | FaultBit.SERVO1_NO_REPLY | FaultBit.SERVO2_NO_REPLY
    | FaultBit.SERVO1_HW_ERROR | FaultBit.SERVO2_HW_ERROR | FaultBit.JOINT1_LIMIT
    | FaultBit.JOINT2_LIMIT | FaultBit.TRACKING_ERROR | FaultBit.STOP_BUTTON
)  # fmt: skip
SERVO_FAULTS = (
    FaultBit.SERVO1_NO_REPLY | FaultBit.SERVO2_NO_REPLY | FaultBit.SERVO1_HW_ERROR
    | FaultBit.SERVO2_HW_ERROR
)  # fmt: skip

# Parameters the mix writes: none of them changes what a later command's answer is. The
# arm's and the UAV's model (the schema's struct "arm" outside the joints, and "uav"), the
# wrench model and the LOG rate; not the joint limits, rates, servo settings, heartbeat
# timeout or fault policy.
SAFE_PARAMS = (
    *(p.id for p in PARAMS
      if (p.struct == "arm" and not p.field.startswith("joint")) or p.struct == "uav"),
    int(ParamId.WRENCH_MODEL), int(ParamId.LOG_MAX_PER_S),
)  # fmt: skip
# Servo parameters: refused (WRONG_MODE) while torque is on (the schema's policy
# "torque_off_only"); written with their own value.
SERVO_PARAMS = tuple(p.id for p in PARAMS if p.policy == "torque_off_only")
INTEGER_TYPES = (ParamType.U8, ParamType.I8, ParamType.U16, ParamType.U32)
_UNKNOWN_PARAM_IDS = tuple(i for i in range(0x0000, 0x0100) if i not in PARAMS_BY_ID)
# Fraction of a joint's range kept clear of each limit by the random targets.
_LIMIT_MARGIN = 0.15


def param_resource(param_id: int) -> str:
    """Return the resource name of one parameter."""
    return f"param:{param_id}"


def f32(value: float) -> float:
    """``value`` as the firmware stores it (float32)."""
    return float(np.float32(value))


@dataclass(frozen=True)
class Expect:
    """The answer a command must get."""

    ack: bool
    nack_code: int | None = None
    nack_detail: int | None = None  # None: any detail

    def matches(self, nack_code: int | None, nack_detail: int | None) -> bool:
        """Tell whether an answer (``nack_code`` None for an ACK) is the expected one."""
        if self.ack:
            return nack_code is None
        if nack_code != self.nack_code:
            return False
        return self.nack_detail is None or nack_detail == self.nack_detail

    def describe(self) -> str:
        """``ACK`` or ``NACK <code>``."""
        if self.ack:
            return "ACK"
        name = NackCode(self.nack_code).name if self.nack_code is not None else "?"
        return f"NACK {name}"


@dataclass(frozen=True)
class CommandSpec:
    """One drawn command, before it is sent."""

    kind: str
    message: Message
    deliberate_nack: bool  # built to be refused
    reads: frozenset[str]
    writes: frozenset[str]

    @property
    def needs_settled_mode(self) -> bool:
        """Its answer depends on the mode: it waits until the model is sure of the mode."""
        return MODE in self.reads


@dataclass(frozen=True)
class Planned:
    """A command as sent: what it is, what must come back, what it should leave behind."""

    index: int
    spec: CommandSpec
    expect: Expect
    param_value: tuple[int, float] | None  # the PARAM_VALUE (id, f32 value) its ACK follows
    moves_trajectory: bool  # if accepted, it increments the firmware's trajectory_id
    previous_value: float | None = None  # a SET_PARAM's old value (to undo on a refusal)

    def conflicts(self, other: CommandSpec) -> bool:
        """Tell whether ``other`` must wait for this command's answer."""
        mine = self.spec
        return bool(other.writes & (mine.reads | mine.writes) or other.reads & mine.writes)


@dataclass
class FirmwareModel:
    """What the host believes about the firmware (updated as commands are sent and answered)."""

    params: dict[int, float]
    torque_on: bool
    moving: bool = False  # "moving or finished": a trajectory may still be running
    switching: bool = False  # a torque change was ACKed but no STATUS has confirmed it yet
    motion_ok: bool = True  # False once the firmware refused torque for its servos
    torque_unknown: bool = False  # a torque command was lost: the next STATUS says which
    mode_unknown: bool = False  # a motion command was lost: the next JOINT_STATE says
    faults_latched: int = 0  # severe fault bits, as the latest STATUS reported them
    fault_mode: bool = False  # the firmware is in mode FAULT
    booting: bool = False  # mode BOOT: the servos are being pinged (not ready)

    @property
    def settled(self) -> bool:
        """Tell whether mode-dependent answers can be predicted now."""
        return not (self.switching or self.torque_unknown or self.mode_unknown)

    @property
    def faulted(self) -> bool:
        """Tell whether a latched fault (or FAULT mode) blocks torque and motion."""
        return bool(self.faults_latched & SEVERE_FAULTS) or self.fault_mode

    def motion_refusal(self) -> int | None:
        """Return the NACK code motion gets now (None: allowed), as motion_allowed() does."""
        if self.faulted:
            servo = self.faults_latched & SERVO_FAULTS
            return NackCode.SERVO_FAULT if servo else NackCode.WRONG_MODE
        if not self.motion_ok or self.booting:
            return NackCode.SERVO_FAULT
        if not self.torque_on:
            return NackCode.WRONG_MODE
        return None

    def joint_limits(self, joint: int) -> tuple[float, float]:
        """Lower and upper limit of joint 0 or 1 (rad)."""
        prefix = "j1" if joint == 0 else "j2"
        lo = self.params[PARAMS_BY_NAME[f"{prefix}_min_rad"].id]
        hi = self.params[PARAMS_BY_NAME[f"{prefix}_max_rad"].id]
        return lo, hi


Weights = Mapping[str, float]

# Commands refused whatever the mode (checked before anything else in the firmware).
_ANY_MODE_INVALID: dict[str, float] = {
    "get_param_unknown": 1.0,
    "set_param_unknown": 1.0,
    "joint_target_nan": 1.0,
    "joint_target_negative_duration": 1.0,
    "stop_bad_kind": 1.0,
    "torque_bad_value": 1.0,
    "cartesian_bad_branch": 1.0,
    "cartesian_nan": 1.0,
    "bootloader_bad_magic": 1.0,
}
MENU_TORQUE_OFF: dict[str, float] = {
    "set_param": 30.0, "get_param": 25.0, "stop": 5.0, "torque_on": 6.0,
    "set_param_over_limit": 2.0, "set_param_non_integer": 1.0, "set_param_nan": 1.0,
    "joint_target_torque_off": 3.0, **_ANY_MODE_INVALID,
}  # fmt: skip
MENU_HOLDING: dict[str, float] = {
    "set_param": 25.0, "get_param": 20.0, "joint_target": 15.0, "stop": 4.0, "torque_off": 1.0,
    "set_param_over_limit": 2.0, "set_param_non_integer": 1.0, "set_param_nan": 1.0,
    "set_param_servo_torque_on": 2.0, "joint_target_over_limit": 2.0, **_ANY_MODE_INVALID,
}  # fmt: skip
MENU_MOVING: dict[str, float] = {
    "get_param": 25.0, "joint_target": 15.0, "stop": 10.0, "joint_target_over_limit": 2.0,
    **_ANY_MODE_INVALID,
}  # fmt: skip
DELIBERATE_KINDS = frozenset(
    k for menu in (MENU_TORQUE_OFF, MENU_HOLDING, MENU_MOVING) for k in menu
    if k not in ("set_param", "get_param", "joint_target", "stop", "torque_on", "torque_off")
)  # fmt: skip


class CommandMix:
    """Random commands and their expected answers.

    Parameters
    ----------
    model
        The firmware's parameters and torque as read at the start (GET_PARAM all, STATUS).
    rng
        Seeded generator: the same seed draws the same commands.
    """

    def __init__(self, model: FirmwareModel, rng: np.random.Generator) -> None:
        self.model = model
        self._rng = rng
        self._index = 0
        self._makers: dict[str, Callable[[], CommandSpec]] = {
            name.removeprefix("_make_"): getattr(self, name)
            for name in dir(self)
            if name.startswith("_make_")
        }

    # ------------------------------------------------------------------ drawing
    def menu(self) -> Weights:
        """Return the kinds on offer now (during a torque change: its target's menu)."""
        m = self.model
        if m.faulted or not m.motion_ok or m.booting:  # no torque-on while it must fail
            return {k: w for k, w in MENU_TORQUE_OFF.items() if k != "torque_on"}
        if not m.torque_on:
            return MENU_TORQUE_OFF
        return MENU_MOVING if m.moving else MENU_HOLDING

    def draw(self) -> CommandSpec:
        """Draw the next command from the current menu."""
        menu = self.menu()
        kinds = sorted(menu)
        weights = np.array([menu[k] for k in kinds], dtype=np.float64)
        kind = kinds[int(self._rng.choice(len(kinds), p=weights / weights.sum()))]
        return self._makers[kind]()

    # ------------------------------------------------------------------ sending and answers
    def expect(self, spec: CommandSpec) -> Expect:
        """Return the answer ``spec`` must get if it executes now (with the model as it is)."""
        msg = spec.message
        m = self.model
        if isinstance(msg, SetParam):
            return self._expect_set_param(msg)
        if isinstance(msg, GetParam):
            if msg.param_id not in PARAMS_BY_ID:
                return Expect(False, NackCode.UNKNOWN_PARAM, msg.param_id)
            return Expect(True)
        if isinstance(msg, SetJointTarget):
            return self._expect_joint_target(msg)
        if isinstance(msg, SetCartesianTarget):
            if not all(math.isfinite(v) for v in msg.point_m_m):
                return Expect(False, NackCode.NOT_FINITE, 0)
            if msg.ik_branch not in set(IkBranch):
                return Expect(False, NackCode.BAD_VALUE, 0)
            raise ValueError("valid Cartesian targets are not part of the mix")
        if isinstance(msg, Stop):
            ok = msg.kind in set(StopKind)
            return Expect(True) if ok else Expect(False, NackCode.BAD_VALUE, 0)
        if isinstance(msg, Torque):
            if msg.enable > 1:
                return Expect(False, NackCode.BAD_VALUE, 0)
            if msg.enable == 1 and m.faulted:
                return Expect(False, NackCode.WRONG_MODE, 0)
            if msg.enable == 1 and (not m.motion_ok or m.booting):
                return Expect(False, NackCode.SERVO_FAULT, 0)
            return Expect(True)
        if isinstance(msg, ClearFaults):
            return Expect(True)
        if isinstance(msg, EnterBootloader):
            if msg.magic == BOOTLOADER_MAGIC:
                raise ValueError("the mix never sends the real bootloader magic")
            return Expect(False, NackCode.BAD_VALUE, 0)
        raise ValueError(f"{msg.NAME} is not part of the mix")

    def _expect_set_param(self, msg: SetParam) -> Expect:
        info = PARAMS_BY_ID.get(msg.param_id)
        pid = msg.param_id
        if info is None:
            return Expect(False, NackCode.UNKNOWN_PARAM, pid)
        m = self.model
        if m.moving:
            return Expect(False, NackCode.BUSY, pid)
        if pid in SERVO_PARAMS and m.torque_on:
            return Expect(False, NackCode.WRONG_MODE, pid)
        value = f32(msg.value)
        if not math.isfinite(value):
            return Expect(False, NackCode.NOT_FINITE, pid)
        if value < f32(info.min) or value > f32(info.max):
            return Expect(False, NackCode.OVER_LIMIT, pid)
        if info.type in INTEGER_TYPES and math.floor(value) != value:
            return Expect(False, NackCode.BAD_VALUE, pid)
        return Expect(True)

    def _expect_joint_target(self, msg: SetJointTarget) -> Expect:
        values = (*msg.joint_angle_rad, msg.duration_s, msg.max_speed_rad_s)
        if not all(math.isfinite(v) for v in values):
            bad = next(i for i, v in enumerate(values) if not math.isfinite(v))
            # The firmware names the field: both angles are field 0.
            return Expect(False, NackCode.NOT_FINITE, 0 if bad < 2 else bad - 1)
        if msg.duration_s < 0.0 or msg.max_speed_rad_s < 0.0:
            return Expect(False, NackCode.BAD_VALUE, 0)
        m = self.model
        refusal = m.motion_refusal()
        if refusal is not None:
            return Expect(False, refusal, 0)
        for joint in (0, 1):
            lo, hi = m.joint_limits(joint)
            angle = f32(msg.joint_angle_rad[joint])
            if angle < lo or angle > hi:
                return Expect(False, NackCode.OVER_LIMIT, joint)
        return Expect(True)

    def commit(self, spec: CommandSpec) -> Planned:
        """Record that ``spec`` is being sent; update the model as if it got its answer."""
        expect = self.expect(spec)
        msg = spec.message
        m = self.model
        param_value: tuple[int, float] | None = None
        previous: float | None = None
        # What increments the firmware's trajectory_id when it is accepted.
        moves = isinstance(msg, SetJointTarget | SetCartesianTarget | Stop) or (
            isinstance(msg, Torque) and msg.enable == 1
        )
        if isinstance(msg, SetParam) and expect.ack:
            previous = m.params.get(msg.param_id)
            m.params[msg.param_id] = f32(msg.value)
            param_value = (msg.param_id, f32(msg.value))
        elif isinstance(msg, GetParam) and expect.ack and msg.param_id in m.params:
            param_value = (msg.param_id, m.params[msg.param_id])
        elif isinstance(msg, SetJointTarget) and expect.ack:
            m.moving = True
        elif isinstance(msg, Stop) and expect.ack:
            m.moving = False
        elif isinstance(msg, Torque) and expect.ack:
            on = msg.enable == 1
            if on != m.torque_on:
                m.switching = True
            m.torque_on = on
            m.moving = False
        planned = Planned(self._index, spec, expect, param_value, moves, previous)
        self._index += 1
        return planned

    def observe_answer(self, planned: Planned, nack_code: int | None) -> None:
        """Correct the model when the firmware accepted what it should have refused, or back."""
        acked = nack_code is None
        if planned.expect.ack == acked:
            return  # the model's update (or its absence) was right
        msg = planned.spec.message
        m = self.model
        if isinstance(msg, SetParam):
            if acked and math.isfinite(msg.value):
                m.params[msg.param_id] = f32(msg.value)
            elif not acked and planned.previous_value is not None:
                m.params[msg.param_id] = planned.previous_value
        elif isinstance(msg, SetJointTarget) and acked:
            m.moving = True
        elif isinstance(msg, Torque) and msg.enable <= 1 and not acked:
            m.torque_on = msg.enable == 0  # the change did not happen
            m.switching = False
            if msg.enable == 1:
                m.motion_ok = False
        elif isinstance(msg, Torque) and msg.enable == 1 and acked:
            m.torque_on = True
            m.switching = True
            m.motion_ok = True

    def observe_lost(self, planned: Planned) -> None:
        """Forget what a command without an answer may or may not have changed."""
        msg = planned.spec.message
        m = self.model
        if not planned.expect.ack:
            return  # refused whether it ran or not
        if isinstance(msg, SetParam | GetParam):
            # A write of the value already in force leaves it known whether it ran or not
            # (the servo parameters are only ever written with their own value).
            if isinstance(msg, SetParam) and planned.previous_value != f32(msg.value):
                m.params.pop(msg.param_id, None)  # unknown until written again
        elif isinstance(msg, SetJointTarget | Stop):
            m.mode_unknown = True
        elif isinstance(msg, Torque):
            m.switching = True
            m.torque_unknown = True

    def observe_mode(self, mode: int) -> None:
        """Take the mode a JOINT_STATE reports (one sent after every motion command's answer)."""
        m = self.model
        if m.mode_unknown:
            m.moving = mode == Mode.MOVING
            m.mode_unknown = False

    def observe_faults(self, latched: int, mode: int) -> None:
        """Take the latched faults and mode of a STATUS (faults latch at any time)."""
        self.model.faults_latched = latched & SEVERE_FAULTS
        self.model.fault_mode = mode == Mode.FAULT
        self.model.booting = mode == Mode.BOOT
        if self.model.faulted:
            self.model.moving = False  # the fault policy stopped the motion

    def observe_torque(self, torque_on: bool) -> None:
        """Take the torque a STATUS reports (one received after every torque command's answer)."""
        m = self.model
        if m.torque_unknown:
            m.torque_on = torque_on
            m.torque_unknown = False
            m.switching = False
        elif m.switching and torque_on == m.torque_on:
            m.switching = False

    # ------------------------------------------------------------------ makers
    def _spec(
        self,
        kind: str,
        message: Message,
        reads: frozenset[str] = frozenset(),
        writes: frozenset[str] = frozenset(),
    ) -> CommandSpec:
        return CommandSpec(kind, message, kind in DELIBERATE_KINDS, reads, writes)

    def _uniform(self, lo: float, hi: float) -> float:
        return float(self._rng.uniform(lo, hi))

    def _pick(self, items: tuple[int, ...]) -> int:
        return int(items[int(self._rng.integers(len(items)))])

    def _joint_angles(self) -> tuple[float, float]:
        out = []
        for joint in (0, 1):
            lo, hi = self.model.joint_limits(joint)
            margin = _LIMIT_MARGIN * (hi - lo)
            out.append(f32(self._uniform(lo + margin, hi - margin)))
        return out[0], out[1]

    def _make_set_param(self) -> CommandSpec:
        pid = self._pick(SAFE_PARAMS)
        info = PARAMS_BY_ID[pid]
        if info.type in INTEGER_TYPES:
            value = float(self._rng.integers(int(info.min), int(info.max) + 1))
        else:
            value = f32(self._uniform(info.min, info.max))
        return self._spec(
            "set_param", SetParam(pid, value), frozenset({MODE}), frozenset({param_resource(pid)})
        )

    def _make_set_param_over_limit(self) -> CommandSpec:
        pid = self._pick(SAFE_PARAMS)
        info = PARAMS_BY_ID[pid]
        span = info.max - info.min + 1.0
        above = bool(self._rng.integers(2))
        value = (
            info.max + span * self._uniform(0.1, 2.0)
            if above
            else (info.min - span * self._uniform(0.1, 2.0))
        )
        return self._spec("set_param_over_limit", SetParam(pid, f32(value)), frozenset({MODE}))

    def _make_set_param_non_integer(self) -> CommandSpec:
        pid = self._pick(tuple(p for p in SAFE_PARAMS if PARAMS_BY_ID[p].type in INTEGER_TYPES))
        info = PARAMS_BY_ID[pid]
        value = float(self._rng.integers(int(info.min), int(info.max))) + 0.5
        return self._spec("set_param_non_integer", SetParam(pid, value), frozenset({MODE}))

    def _make_set_param_nan(self) -> CommandSpec:
        pid = self._pick(SAFE_PARAMS)
        return self._spec("set_param_nan", SetParam(pid, math.nan), frozenset({MODE}))

    def _make_set_param_servo_torque_on(self) -> CommandSpec:
        known = tuple(p for p in SERVO_PARAMS if p in self.model.params)
        if not known:  # every servo parameter's value unknown (lost writes): read one instead
            return self._make_get_param()
        pid = self._pick(known)
        value = self.model.params[pid]  # its own value: harmless should it ever be accepted
        return self._spec("set_param_servo_torque_on", SetParam(pid, value), frozenset({MODE}))

    def _make_set_param_unknown(self) -> CommandSpec:
        pid = self._pick(_UNKNOWN_PARAM_IDS)
        return self._spec("set_param_unknown", SetParam(pid, 1.0))

    def _make_get_param(self) -> CommandSpec:
        pid = self._pick(tuple(sorted(self.model.params)))
        return self._spec("get_param", GetParam(pid), frozenset({param_resource(pid)}))

    def _make_get_param_unknown(self) -> CommandSpec:
        return self._spec("get_param_unknown", GetParam(self._pick(_UNKNOWN_PARAM_IDS)))

    def _make_joint_target(self) -> CommandSpec:
        duration = 0.0 if self._rng.random() < 0.5 else f32(self._uniform(0.05, 1.0))
        speed = 0.0 if self._rng.random() < 0.5 else f32(self._uniform(0.2, 2.0))
        msg = SetJointTarget(self._joint_angles(), duration, speed)
        return self._spec("joint_target", msg, frozenset({MODE}), frozenset({MODE}))

    def _make_joint_target_over_limit(self) -> CommandSpec:
        angles = list(self._joint_angles())
        joint = int(self._rng.integers(2))
        lo, hi = self.model.joint_limits(joint)
        beyond = self._uniform(0.05, 1.0)
        angles[joint] = f32(hi + beyond if self._rng.random() < 0.5 else lo - beyond)
        msg = SetJointTarget((angles[0], angles[1]), 0.0, 0.0)
        return self._spec("joint_target_over_limit", msg, frozenset({MODE}))

    def _make_joint_target_torque_off(self) -> CommandSpec:
        msg = SetJointTarget(self._joint_angles(), 0.5, 0.0)
        return self._spec("joint_target_torque_off", msg, frozenset({MODE}))

    def _make_joint_target_nan(self) -> CommandSpec:
        angles = list(self._joint_angles())
        angles[int(self._rng.integers(2))] = math.nan
        return self._spec("joint_target_nan", SetJointTarget((angles[0], angles[1]), 0.5, 0.0))

    def _make_joint_target_negative_duration(self) -> CommandSpec:
        msg = SetJointTarget(self._joint_angles(), -f32(self._uniform(0.01, 5.0)), 0.0)
        return self._spec("joint_target_negative_duration", msg)

    def _make_stop(self) -> CommandSpec:
        kind = StopKind.FREEZE if self._rng.random() < 0.3 else StopKind.DECELERATE
        return self._spec("stop", Stop(kind), writes=frozenset({MODE}))

    def _make_stop_bad_kind(self) -> CommandSpec:
        kind = StopKind(int(self._rng.integers(len(StopKind), 256)))  # UNKNOWN_<n>
        return self._spec("stop_bad_kind", Stop(kind))

    def _make_torque_on(self) -> CommandSpec:
        return self._spec("torque_on", Torque(1), frozenset({MODE}), frozenset({MODE}))

    def _make_torque_off(self) -> CommandSpec:
        return self._spec("torque_off", Torque(0), frozenset({MODE}), frozenset({MODE}))

    def _make_torque_bad_value(self) -> CommandSpec:
        return self._spec("torque_bad_value", Torque(int(self._rng.integers(2, 256))))

    def _make_cartesian_bad_branch(self) -> CommandSpec:
        branch = IkBranch(int(self._rng.integers(len(IkBranch), 256)))  # UNKNOWN_<n>
        msg = SetCartesianTarget((0.1, 0.0, -0.2), branch, 0.5, 0.0)
        return self._spec("cartesian_bad_branch", msg)

    def _make_cartesian_nan(self) -> CommandSpec:
        point = [0.1, 0.0, -0.2]
        point[int(self._rng.integers(3))] = math.nan
        msg = SetCartesianTarget((point[0], point[1], point[2]), IkBranch.NEAREST, 0.5, 0.0)
        return self._spec("cartesian_nan", msg)

    def _make_bootloader_bad_magic(self) -> CommandSpec:
        magic = int(self._rng.integers(0, 1 << 32, dtype=np.uint64))
        if magic == BOOTLOADER_MAGIC:
            magic ^= 1
        return self._spec("bootloader_bad_magic", EnterBootloader(magic))
