"""The simulated UAV as a MAVLink vehicle, and the offboard application that flies it.

:class:`MavlinkVehicle` wraps a :class:`~uavarm.sim.flight.world.World` behind a MAVLink endpoint on
a loopback UDP socket (pymavlink does the framing), with PX4 offboard semantics or
ArduPilot Guided semantics:

- it sends HEARTBEAT (1 Hz; the autopilot, its mode in PX4's or ArduPilot's custom-mode
  encoding, armed), SYSTEM_TIME (1 Hz) and, at the rates asked for with
  MAV_CMD_SET_MESSAGE_INTERVAL (else its own defaults), ATTITUDE_QUATERNION and
  LOCAL_POSITION_NED (the 100 Hz state estimate the in-process path gives the daemon),
  ATTITUDE_TARGET (the position stage's attitude and thrust, normalized) and
  POSITION_TARGET_LOCAL_NED (the setpoint it follows), all NED / FRD;
- it takes SET_POSITION_TARGET_LOCAL_NED (type mask honoured field by field, as PX4 does:
  an ignored position or velocity leaves that part of the position stage without an error,
  an ignored acceleration is no feed-forward) and SET_ATTITUDE_TARGET (straight to the
  attitude stage), arming and mode commands (PX4: offboard only after the setpoint stream
  has run for more than 1 s), TIMESYNC requests (its boot clock: simulated time),
  PARAM_REQUEST_READ / PARAM_SET of the hover thrust and whether it learns it;
- PX4's offboard-loss failsafe: no setpoint for COM_OF_LOSS_T (1 s, PX4's default) in
  offboard and it holds where it is (Hold mode); ArduPilot's Guided keeps its last position
  target, its velocity and acceleration dropped after GUID_TIMEOUT (3 s).

The setpoints drive the profile's own stages (:class:`OffboardController` stands in front of
the world's flight controller): a position setpoint becomes the reference of the position
stage (velocity and acceleration as its feed-forwards: PX4 adds an acceleration setpoint to
its velocity controller's output), an attitude setpoint replaces the position stage's output.
Outside offboard / Guided the vehicle holds the reference it had when it left.

:class:`OffboardApplication` plays the user's offboard application (MAVSDK's role): it flies
the scenario's UAV goals through a copy of the world's tracker and streams the reference as
position + velocity + acceleration + yaw setpoints at 100 Hz, and switches the vehicle into
offboard / Guided after 1 s of streaming.

Lockstep: everything is counted. The whole-stack runner waits until the daemon's adapter has
taken every frame the vehicle and the application sent, and until the vehicle has taken every
frame the daemon sent (:meth:`MavlinkVehicle.receive`), with a timeout that fails the run.
Loopback UDP does not lose datagrams in practice; the counts make the order deterministic.
"""

from __future__ import annotations

import copy
import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mav2

from uavarm.host.flightstack.mavlink_frames import (
    euler_enu_to_quat_ned,
    euler_ned_to_enu,
    ned_to_enu,
    quat_to_euler,
    wrap_pi,
)
from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3
from uavarm.sim.scenario.maneuvers import UavGoal
from uavarm.sim.scenario.params import G_MPS2

COM_OF_LOSS_T_S = 1.0  # PX4 commander_params: offboard connection loss timeout, default
OFFBOARD_STREAM_S = 1.0  # PX4 takes offboard only after the setpoint stream ran this long
GUID_TIMEOUT_S = 3.0  # ArduPilot Copter: Guided velocity/acceleration target timeout
RECEIVE_TIMEOUT_S = 10.0  # the lockstep's wait: a missing datagram fails the run loudly
PX4_MAIN_AUTO, PX4_SUB_LOITER, PX4_MAIN_OFFBOARD = 4, 3, 6
COPTER_GUIDED, COPTER_LOITER = 4, 5
# The messages streamed by default and their rates (Hz) before the daemon asks for others.
DEFAULT_RATES_HZ = {
    "ATTITUDE_QUATERNION": 50.0,
    "LOCAL_POSITION_NED": 30.0,
    "ATTITUDE_TARGET": 10.0,
    "POSITION_TARGET_LOCAL_NED": 10.0,
}
MESSAGE_IDS = {
    31: "ATTITUDE_QUATERNION",
    32: "LOCAL_POSITION_NED",
    83: "ATTITUDE_TARGET",
    85: "POSITION_TARGET_LOCAL_NED",
}


class VehicleLockstepError(RuntimeError):
    """The MAVLink exchange of a simulated flight broke (a datagram did not arrive)."""


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


class _Endpoint:
    """A loopback UDP socket with pymavlink's MAVLink object; frames counted both ways."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sink = _Sink()
        self.mav = mav2.MAVLink(self.sink, sysid, compid)
        self.mav.robust_parsing = True
        self.to: tuple[str, int] | None = None
        self.sent = 0
        self.received = 0
        self.log: Callable[[int, int, bytes], None] | None = None  # (t_us, direction, frame)
        self.now_us = 0

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return (str(host), int(port))

    def send(self, msg: Any) -> None:
        self.mav.send(msg)
        frame = self.sink.frames.pop()
        if self.to is None:
            raise VehicleLockstepError("nobody to send to")
        self.sock.sendto(frame, self.to)
        self.sent += 1
        if self.log is not None:
            self.log(self.now_us, 0, frame)

    def receive(self, count: int, handle: Callable[[Any], None], timeout_s: float) -> None:
        """Take frames until ``count`` in all have arrived (blocking, bounded)."""
        deadline = time.monotonic() + timeout_s
        while self.received < count:
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise VehicleLockstepError(
                    f"MAVLink lockstep: {self.received} of {count} frames arrived within "
                    f"{timeout_s:g} s"
                )
            self.sock.settimeout(left)
            try:
                data, sender = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.to = self.to or (str(sender[0]), int(sender[1]))
            for m in self.mav.parse_buffer(data) or []:
                self.received += 1
                if self.log is not None:
                    self.log(self.now_us, 1, bytes(m.get_msgbuf()))
                if m.get_type() != "BAD_DATA":
                    handle(m)

    def close(self) -> None:
        self.sock.close()


@dataclass(frozen=True)
class _Setpoint:
    """An offboard setpoint as the vehicle holds it (ENU / FLU)."""

    t_us: int
    kind: str  # "position" or "attitude"
    pos_w_m: Vec3 | None = None
    vel_w_mps: Vec3 | None = None
    acc_w_mps2: Vec3 | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    attitude_rad: Vec3 | None = None
    thrust: float = 0.0


def _position_setpoint(msg: Any, t_us: int) -> _Setpoint | None:
    mask = int(msg.type_mask)
    if msg.coordinate_frame != mav2.MAV_FRAME_LOCAL_NED or mask & 512:
        return None  # not supported here (as PX4 refuses a force setpoint)

    def part(bits: int, v: tuple[float, float, float]) -> Vec3 | None:
        return ned_to_enu(v) if mask & bits != bits else None

    yaw = None if mask & 1024 else wrap_pi(math.pi / 2.0 - float(msg.yaw))
    rate = None if mask & 2048 else -float(msg.yaw_rate)
    return _Setpoint(
        t_us, "position", part(7, (msg.x, msg.y, msg.z)), part(56, (msg.vx, msg.vy, msg.vz)),
        part(448, (msg.afx, msg.afy, msg.afz)), yaw, rate,
    )  # fmt: skip


class OffboardController:
    """The world's flight controller behind the vehicle's offboard input (module docstring)."""

    def __init__(self, inner: Any, vehicle: MavlinkVehicle) -> None:
        self.inner = inner
        self.vehicle = vehicle
        self.profile = inner.profile

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def attitude_update(self, dt_s: float, cmd: AttitudeCommand, attitude_rad: Vec3) -> None:
        """Run the inner angle loop."""
        self.inner.attitude_update(dt_s, cmd, attitude_rad)

    def rate_update(self, dt_s: float, rate_b: Vec3) -> tuple[float, Vec3]:
        """Run the inner rate loop."""
        out: tuple[float, Vec3] = self.inner.rate_update(dt_s, rate_b)
        return out

    def set_mass(self, mass_kg: float) -> None:
        """Set the inner controller's mass parameter."""
        self.inner.set_mass(mass_kg)

    def position_update(
        self, dt_s: float, ref: Reference, pos_w_m: Vec3, vel_w_mps: Vec3, attitude_rad: Vec3
    ) -> AttitudeCommand:
        """Run the inner position stage on the offboard setpoint (or the hold reference)."""
        v = self.vehicle
        sp = v.active_setpoint(ref, pos_w_m)
        if sp is not None and sp.kind == "attitude":
            assert sp.attitude_rad is not None
            r, p, y = sp.attitude_rad
            v.target = Reference(pos_w_m, vel_w_mps, (0.0, 0.0, 0.0), y)
            return AttitudeCommand(r, p, y, sp.thrust * v.thrust_unit_n)
        if sp is None:
            target = v.hold_reference(ref, pos_w_m, attitude_rad)
        else:
            target = v.reference_of(sp, pos_w_m, vel_w_mps, dt_s)
        v.target = target
        cmd: AttitudeCommand = self.inner.position_update(
            dt_s, target, pos_w_m, vel_w_mps, attitude_rad
        )
        return cmd


class MavlinkVehicle:
    """The simulated UAV behind a MAVLink endpoint (module docstring).

    Parameters
    ----------
    world
        The world to wrap (its flight controller gets the offboard input in front).
    autopilot
        ``px4`` (offboard semantics) or ``ardupilot`` (Guided semantics).
    offboard
        Start in offboard / Guided already (else in Hold / Loiter, until asked).
    """

    def __init__(self, world: Any, autopilot: str = "px4", offboard: bool = False) -> None:
        if autopilot not in ("px4", "ardupilot"):
            raise ValueError(f"autopilot must be px4 or ardupilot, not {autopilot!r}")
        self.world = world
        self.autopilot = autopilot
        self.link = _Endpoint(1, 1)
        inner = world.flight_controller
        self.thrust_unit_n = float(inner.thrust_unit_n)
        world.flight_controller = OffboardController(inner, self)
        self.offboard = offboard
        self.armed = True
        self.setpoint: _Setpoint | None = None
        self.stream_start_us: int | None = None
        self.target: Reference | None = None
        self._hold: Reference | None = None
        self._yaw_sp: float | None = None
        self.failsafes = 0
        self.rates_hz = dict(DEFAULT_RATES_HZ)
        self._next_us: dict[str, int] = {}
        self._next_heartbeat_us = 0
        world.on_control(self._control)

    @property
    def address(self) -> tuple[str, int]:
        """The vehicle's own UDP address."""
        return self.link.address

    def connect(self, daemon: tuple[str, int]) -> None:
        """Send to the daemon's autopilot port (it listens: ``udpin``)."""
        self.link.to = daemon

    # ------------------------------------------------------------------ modes
    def custom_mode(self) -> int:
        """Return the HEARTBEAT's custom mode in the autopilot's own encoding."""
        if self.autopilot == "ardupilot":
            return COPTER_GUIDED if self.offboard else COPTER_LOITER
        if self.offboard:
            return PX4_MAIN_OFFBOARD << 16
        return (PX4_MAIN_AUTO << 16) | (PX4_SUB_LOITER << 24)

    def active_setpoint(self, ref: Reference, pos_w_m: Vec3) -> _Setpoint | None:
        """Return the setpoint to fly now (None: hold), applying the loss failsafes."""
        sp = self.setpoint
        if not self.offboard or sp is None:
            return None
        age_s = (self.world.t_us - sp.t_us) * 1e-6
        if self.autopilot == "px4" and age_s > COM_OF_LOSS_T_S:
            self.offboard = False  # COM_OFBL: leave offboard, hold here
            self.failsafes += 1
            self._hold = None
            return None
        if self.autopilot == "ardupilot" and age_s > GUID_TIMEOUT_S and sp.kind == "position":
            return _Setpoint(sp.t_us, "position", sp.pos_w_m, None, None, sp.yaw_rad)
        return sp

    def hold_reference(self, ref: Reference, pos_w_m: Vec3, attitude_rad: Vec3) -> Reference:
        """Hold: the reference when it began (the world's tracker before any offboard)."""
        if self._hold is None:
            if self.target is None:
                self._hold = Reference(ref.pos_w_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ref.yaw_rad)
            else:
                self._hold = Reference(pos_w_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                       self.target.yaw_rad)  # fmt: skip
        return self._hold

    def reference_of(
        self, sp: _Setpoint, pos_w_m: Vec3, vel_w_mps: Vec3, dt_s: float
    ) -> Reference:
        """Return the position stage's reference for a setpoint (ignored parts: no error)."""
        self._hold = None
        pos = sp.pos_w_m if sp.pos_w_m is not None else pos_w_m
        vel = sp.vel_w_mps if sp.vel_w_mps is not None else (
            (0.0, 0.0, 0.0) if sp.pos_w_m is not None else vel_w_mps)  # fmt: skip
        acc = sp.acc_w_mps2 if sp.acc_w_mps2 is not None else (0.0, 0.0, 0.0)
        if sp.yaw_rad is not None:
            self._yaw_sp = sp.yaw_rad
        else:
            base = self._yaw_sp if self._yaw_sp is not None else (
                self.target.yaw_rad if self.target is not None else 0.0)  # fmt: skip
            rate = sp.yaw_rate_rad_s or 0.0
            self._yaw_sp = wrap_pi(base + rate * dt_s)
        return Reference(pos, vel, acc, self._yaw_sp)

    # ------------------------------------------------------------------ out
    def _control(self, world: Any) -> None:
        """At each control cycle: the state messages that are due."""
        t = world.t_us
        self.link.now_us = t
        if self.link.to is None:
            return
        mav = self.link.mav
        boot_ms = t // 1000
        if t >= self._next_heartbeat_us:
            self._next_heartbeat_us = t + 1_000_000
            base = mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mav2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)  # fmt: skip
            kind = mav2.MAV_AUTOPILOT_PX4 if self.autopilot == "px4" else (
                mav2.MAV_AUTOPILOT_ARDUPILOTMEGA)  # fmt: skip
            mode = self.custom_mode()
            beat = mav.heartbeat_encode(mav2.MAV_TYPE_HEXAROTOR, kind, base, mode, 4)
            self.link.send(beat)
            self.link.send(mav.system_time_encode(0, boot_ms))
        est = world.latest_estimate
        for name, hz in self.rates_hz.items():
            if hz <= 0.0 or t < self._next_us.get(name, 0):
                continue
            self._next_us[name] = t + round(1e6 / hz) - 1
            msg = self._state_message(name, boot_ms, est)
            if msg is not None:
                self.link.send(msg)

    def _state_message(self, name: str, boot_ms: int, est: Any) -> Any:
        mav = self.link.mav
        if name == "ATTITUDE_QUATERNION":
            q = euler_enu_to_quat_ned(est.roll_rad, est.pitch_rad, est.yaw_rad)
            return mav.attitude_quaternion_encode(boot_ms, *q, 0.0, 0.0, 0.0)
        if name == "LOCAL_POSITION_NED":
            p, v = est.pos_w_m, est.vel_w_mps
            return mav.local_position_ned_encode(boot_ms, p[1], p[0], -p[2], v[1], v[0], -v[2])
        if name == "ATTITUDE_TARGET":
            c = self.world.latest_command
            q = euler_enu_to_quat_ned(c.roll_rad, c.pitch_rad, c.yaw_rad)
            return mav.attitude_target_encode(boot_ms, 7, q, 0.0, 0.0, 0.0,
                                              c.thrust_n / self.thrust_unit_n)  # fmt: skip
        if name == "POSITION_TARGET_LOCAL_NED" and self.target is not None:
            r = self.target
            return mav.position_target_local_ned_encode(
                boot_ms, mav2.MAV_FRAME_LOCAL_NED, 2048,
                r.pos_w_m[1], r.pos_w_m[0], -r.pos_w_m[2],
                r.vel_w_mps[1], r.vel_w_mps[0], -r.vel_w_mps[2],
                r.acc_w_mps2[1], r.acc_w_mps2[0], -r.acc_w_mps2[2],
                wrap_pi(math.pi / 2.0 - r.yaw_rad), 0.0,
            )  # fmt: skip
        return None

    # ------------------------------------------------------------------ in
    def receive(self, count: int, timeout_s: float = RECEIVE_TIMEOUT_S) -> None:
        """Take every frame the daemon sent until ``count`` have arrived (the lockstep)."""
        self.link.now_us = self.world.t_us
        self.link.receive(count, self._handle, timeout_s)

    def _ack(self, command: int, result: int) -> None:
        self.link.send(self.link.mav.command_ack_encode(command, result))

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        t = self.world.t_us
        mav = self.link.mav
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            sp = _position_setpoint(msg, t)
            if sp is not None:
                self._take(sp, t)
        elif kind == "SET_ATTITUDE_TARGET":
            if not msg.type_mask & 128:
                q = [float(x) for x in msg.q]
                att = euler_ned_to_enu(*quat_to_euler((q[0], q[1], q[2], q[3])))
                self._take(_Setpoint(t, "attitude", attitude_rad=att, thrust=float(msg.thrust)), t)
        elif kind == "COMMAND_LONG":
            self._command(msg, t)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            self.link.send(mav.timesync_encode(t * 1000, msg.ts1))
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            value = self._param(name.rstrip("\x00"))
            if value is not None:
                self.link.send(mav.param_value_encode(name.encode(), value, 9, 2, 0))
        elif kind == "PARAM_SET":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            self._set_param(name.rstrip("\x00"), float(msg.param_value))

    def _take(self, sp: _Setpoint, t: int) -> None:
        prev = self.setpoint
        if prev is None or t - prev.t_us > 500_000:
            self.stream_start_us = t  # a stream needs setpoints at more than 2 Hz
        self.setpoint = sp

    def _command(self, msg: Any, t: int) -> None:
        cmd = int(msg.command)
        accepted, denied = mav2.MAV_RESULT_ACCEPTED, mav2.MAV_RESULT_DENIED
        if cmd == mav2.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = MESSAGE_IDS.get(int(msg.param1))
            if name is not None:
                interval = float(msg.param2)
                self.rates_hz[name] = 1e6 / interval if interval > 0 else 0.0
                self._next_us.pop(name, None)
            self._ack(cmd, accepted if name is not None else mav2.MAV_RESULT_UNSUPPORTED)
        elif cmd == mav2.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = msg.param1 == 1.0
            self._ack(cmd, accepted)
        elif cmd == mav2.MAV_CMD_DO_SET_MODE:
            wants = int(msg.param2)
            offboard = PX4_MAIN_OFFBOARD if self.autopilot == "px4" else COPTER_GUIDED
            if wants != offboard:
                self.offboard = False
                self._ack(cmd, accepted)
                return
            streaming = (
                self.setpoint is not None and self.stream_start_us is not None
                and t - self.setpoint.t_us <= 500_000
                and (t - self.stream_start_us) * 1e-6 >= OFFBOARD_STREAM_S
            )  # fmt: skip
            ok = self.armed and (self.autopilot == "ardupilot" or streaming)
            self.offboard = self.offboard or ok
            self._ack(cmd, accepted if ok else denied)
        else:
            self._ack(cmd, mav2.MAV_RESULT_UNSUPPORTED)

    def _param(self, name: str) -> float | None:
        fc = self.world.flight_controller.inner
        if self.autopilot == "px4":
            if name == "MPC_THR_HOVER":
                return float(fc.hover_thrust)
            if name == "MPC_USE_HTE":
                return 1.0 if fc.p.mpc_use_hte else 0.0
        else:
            if name == "MOT_THST_HOVER":
                return float(fc.throttle_hover)
            if name == "MOT_HOVER_LEARN":
                return float(fc.p.mot_hover_learn)
        return None

    def _set_param(self, name: str, value: float) -> None:
        if name in ("MPC_THR_HOVER", "MOT_THST_HOVER") and value > 0.0:
            self.world.flight_controller.inner.set_mass(value * self.thrust_unit_n / G_MPS2)
        current = self._param(name)
        if current is not None:
            self.link.send(self.link.mav.param_value_encode(name.encode(), current, 9, 2, 0))

    def close(self) -> None:
        """Close the socket."""
        self.link.close()


class OffboardApplication:
    """The user's offboard application (module docstring): the scenario's goals as setpoints.

    Parameters
    ----------
    world
        The world (its tracker is copied before the first control cycle; goals come from the
        scenario and are applied at the world's own times).
    autopilot
        Which mode to ask for (PX4 offboard or ArduPilot Guided).
    switch_after_s
        Ask for offboard / Guided after streaming this long.
    """

    def __init__(self, world: Any, autopilot: str = "px4", switch_after_s: float = 1.2) -> None:
        self.world = world
        self.autopilot = autopilot
        self.link = _Endpoint(245, 190)
        self.tracker = copy.deepcopy(world.tracker)
        self.goals = sorted(
            (m for m in world.scenario.maneuvers if isinstance(m, UavGoal)), key=lambda m: m.t_s
        )
        self._next_goal = 0
        self.switch_after_s = switch_after_s
        self._switched = False
        self.target: tuple[int, int] = (1, 1)

    @property
    def address(self) -> tuple[str, int]:
        """The application's UDP address (the daemon's ``user=udpout:...``)."""
        return self.link.address

    def step(self) -> None:
        """Stream the reference for the world's next control cycle (call after advancing)."""
        world = self.world
        t_s = world.t_s
        t_us = world.t_us
        self.link.now_us = t_us
        while self._next_goal < len(self.goals) and self.goals[self._next_goal].t_s <= t_s:
            g = self.goals[self._next_goal]
            self._next_goal += 1
            self.tracker.set_goal(g.pos_w_m, g.yaw_rad)
        ref = self.tracker.update(world.control_dt_s)
        if self.link.to is None:
            return
        p, v, a = ref.pos_w_m, ref.vel_w_mps, ref.acc_w_mps2
        mav = self.link.mav
        self.link.send(mav.set_position_target_local_ned_encode(
            t_us // 1000, *self.target, mav2.MAV_FRAME_LOCAL_NED, 2048,
            p[1], p[0], -p[2], v[1], v[0], -v[2], a[1], a[0], -a[2],
            wrap_pi(math.pi / 2.0 - ref.yaw_rad), 0.0,
        ))  # fmt: skip
        if not self._switched and t_s >= self.switch_after_s:
            self._switched = True
            mode = PX4_MAIN_OFFBOARD if self.autopilot == "px4" else COPTER_GUIDED
            self.link.send(mav.command_long_encode(
                *self.target, mav2.MAV_CMD_DO_SET_MODE, 0,
                mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, 0, 0, 0, 0, 0,
            ))  # fmt: skip

    def receive(self, count: int, timeout_s: float = RECEIVE_TIMEOUT_S) -> None:
        """Take what the daemon forwarded (the application ignores it but must drain it)."""
        self.link.receive(count, lambda m: None, timeout_s)

    def close(self) -> None:
        """Close the socket."""
        self.link.close()


class TlogRecorder:
    """Writes a telemetry log (pymavlink's tlog: each frame after its 8-byte µs timestamp).

    The timestamp is simulated time, big-endian, its two low bits the direction as a link
    number (as pymavlink's ``mavlogfile`` reads them back in ``_link``): 0 from the vehicle,
    1 to the vehicle, 2 from the offboard application, 3 to it.
    """

    def __init__(self, path: Path) -> None:
        self.file = path.open("wb")

    def __call__(self, t_us: int, direction: int, frame: bytes) -> None:
        """Append one frame."""
        self.file.write(((t_us & ~3) | direction).to_bytes(8, "big") + frame)

    def close(self) -> None:
        """Close the file."""
        self.file.close()

