"""The flight-stack adapter for PX4 and ArduPilot: ``--flight-stack mavlink://...``.

Neither autopilot has an input that adds to its attitude setpoint, so the daemon becomes the
companion-side source of setpoints, the way offboard applications already work:

- **proxy** (``user=``): between the autopilot and the user's offboard application or ground
  station, every message is forwarded both ways as it came (signed again with the daemon's
  key toward a signing autopilot), except the setpoints: the application's latest
  SET_POSITION_TARGET_LOCAL_NED or SET_ATTITUDE_TARGET goes to the autopilot once per daemon
  cycle with the correction in it (:mod:`.mavlink_setpoint`), for ``user_timeout_ms`` after
  it arrived; after that nothing, so the autopilot's own offboard-loss failsafe (PX4
  COM_OF_LOSS_T) still runs when the application stops;
- **hold** (``hold=1``): the daemon streams a position hold at the autopilot's target when it
  started (else the position then) with the feed-forward.

When the corrections are stale or switched off (flags STALE, SWITCHED_OFF, LINK_DOWN) the
setpoint goes uncorrected: the application's message unchanged, the hold without the
feed-forward; never nothing. The daemon sends its own HEARTBEAT (1 Hz, MAV_TYPE_ONBOARD_
CONTROLLER), TIMESYNC requests (5 Hz; every answer is a clock sample for the flight log, see
:meth:`MavlinkFlightStack.take_clock_samples`), asks for its state messages at 100 Hz unless
told not to, and switches modes or arms only when the spec says ``offboard=1`` / ``arm=1``
(once: a pilot who takes over is not fought).

State in: ATTITUDE_QUATERNION (ATTITUDE where no quaternion comes), LOCAL_POSITION_NED,
POSITION_TARGET_LOCAL_NED (the reference), HIGHRES_IMU (its time only), ATTITUDE_TARGET (not the
desired attitude the methods take: it holds the daemon's own feed-forward; only the base of
PX4's heading term), all converted to ENU / FLU in :mod:`.mavlink_frames`. The desired attitude
is the application's SET_ATTITUDE_TARGET in attitude mode, else none (the methods then use the
mass parameter and the estimated attitude).

The mass update (thesis 8.4) maps to the autopilot's hover thrust: PX4 learns it when
MPC_USE_HTE = 1 (its default), ArduPilot when MOT_HOVER_LEARN is 1 or 2 (default 2); then
nothing is sent (``mass=auto``). Otherwise the hover-thrust parameter (MPC_THR_HOVER,
MOT_THST_HOVER) is set to its value at the first mass parameter scaled by the mass ratio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from uavarm.host.cycle import AttitudeSetpoint, CorrectionFlags, UavStateEstimate, Vec3
from uavarm.host.flightstack.adapter import AdapterStats
from uavarm.host.flightstack.mavlink_frames import (
    Feedforward,
    body_z_heading_rad,
    euler_ned_to_enu,
    feedforward_ned,
    ned_to_enu,
    quat_ned_to_euler_enu,
    wrap_pi,
)
from uavarm.host.flightstack.mavlink_link import (
    MavCodec,
    MavMessage,
    Transport,
    load_signing_key,
    open_transport,
)
from uavarm.host.flightstack.mavlink_setpoint import (
    IGNORE_POSITION,
    IGNORE_VELOCITY,
    IGNORE_YAW,
    AttitudeTarget,
    PositionTarget,
    correct_attitude_target,
    correct_position_target,
    hold_target,
)
from uavarm.host.flightstack.mavlink_spec import MavlinkSpec, parse_mavlink_spec
from uavarm.host.flightstack.types import CorrectionOutput, FlightStackInput

HEARTBEAT_PERIOD_US = 1_000_000
TIMESYNC_PERIOD_US = 200_000
RATE_RETRY_US = 3_000_000
STATE_RATE_HZ = 100.0
MODE_AFTER_STREAM_US = 1_500_000  # PX4 takes offboard only after a stream of over 1 s
COMMAND_RETRY_US = 1_000_000
COMMAND_TRIES = 5
MASS_PERIOD_US = 1_000_000
MASS_MIN_CHANGE = 0.02  # relative change of the mass parameter worth a parameter set
STALE_FLAGS = CorrectionFlags.STALE | CorrectionFlags.SWITCHED_OFF | CorrectionFlags.LINK_DOWN
# A state older than this is not used (the autopilot stopped streaming it).
STATE_MAX_AGE_US = 500_000

MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_STATE_ACTIVE = 4
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_PARAM_TYPE_REAL32 = 9
MAV_PARAM_TYPE_INT32 = 6
PX4_MAIN_MODE_OFFBOARD = 6
ARDUPILOT_COPTER_GUIDED = 4

# Messages the daemon asks for at STATE_RATE_HZ (ids from common.xml).
STATE_MESSAGES = {
    "ATTITUDE_QUATERNION": 31,
    "LOCAL_POSITION_NED": 32,
    "ATTITUDE_TARGET": 83,
    "POSITION_TARGET_LOCAL_NED": 85,
}
# The hover-thrust parameter and whether the autopilot learns it, per autopilot.
HOVER_PARAMS = {
    "px4": ("MPC_THR_HOVER", "MPC_USE_HTE"),
    "ardupilot": ("MOT_THST_HOVER", "MOT_HOVER_LEARN"),
}


@dataclass(frozen=True)
class ClockSample:
    """One time-sync sample between host time and the autopilot's boot clock (µs).

    ``source`` is ``timesync`` (a TIMESYNC round trip: ``rtt_us`` its duration, the
    autopilot's time taken to be at the midpoint) or ``system_time`` (SYSTEM_TIME's
    time_boot_ms at arrival: ms resolution, one-way delay unknown, ``rtt_us`` NaN).
    ``offset_us`` = autopilot time - host time.
    """

    t_us: int  # host time the sample was complete
    source: str
    autopilot_us: int
    rtt_us: float
    offset_us: float


@dataclass
class _Vehicle:
    """What the adapter knows about the autopilot (the shell's mutable record)."""

    target: tuple[int, int] | None = None
    autopilot: str | None = None
    armed: bool = False
    custom_mode: int = 0
    heartbeat_us: int | None = None
    attitude_enu: Vec3 | None = None
    attitude_us: int = 0
    attitude_t_us: int = 0
    quaternion_seen: bool = False
    pos_enu: Vec3 | None = None
    vel_enu: Vec3 = (0.0, 0.0, 0.0)
    pos_us: int = 0
    pos_t_us: int = 0
    setpoint: AttitudeSetpoint | None = None
    setpoint_us: int = 0
    ref_pos_enu: Vec3 | None = None
    ref_vel_enu: Vec3 = (0.0, 0.0, 0.0)
    ref_yaw_enu: float | None = None
    ref_pos_ned: Vec3 | None = None
    ref_yaw_ned: float | None = None
    ref_us: int = 0
    imu_time_us: int | None = None


class MavlinkFlightStack:
    """The daemon's MAVLink flight stack (module docstring).

    Parameters
    ----------
    spec
        The parsed ``mavlink://`` value.
    allow_remote
        Links to addresses other than the loopback are allowed.
    autopilot_transport, user_transport
        Already open links (tests, the simulator); None: opened from the spec.

    Raises
    ------
    MavlinkSpecError
        An address or key the adapter refuses.
    LinkError
        A serial device or TCP peer that cannot be opened.
    """

    def __init__(
        self,
        spec: MavlinkSpec,
        allow_remote: bool = False,
        autopilot_transport: Transport | None = None,
        user_transport: Transport | None = None,
    ) -> None:
        self.spec = spec
        self._stats = AdapterStats()
        key = load_signing_key(spec.key_file) if spec.key_file is not None else None
        self.ap = autopilot_transport or open_transport(
            spec.autopilot_link, allow_remote, self._stats.notice
        )
        self.user: Transport | None = None
        if spec.user_link is not None:
            self.user = user_transport or open_transport(
                spec.user_link, allow_remote, self._stats.notice
            )
        self.ap_codec = MavCodec(spec.sysid, spec.compid, key, link_id=1)
        self.user_codec = MavCodec(spec.sysid, spec.compid)
        self.v = _Vehicle(target=spec.target, autopilot=spec.autopilot)
        if spec.target is not None and spec.autopilot is None:
            self._stats.notice(f"autopilot {spec.target}: its kind comes with its HEARTBEAT")
        if key is not None:
            self._stats.notice("MAVLink 2 signing: sent signed, unsigned messages refused")
        self._user_position: tuple[PositionTarget, int] | None = None
        self._user_attitude: tuple[AttitudeTarget, int] | None = None
        self._hold: tuple[Vec3, float] | None = None
        self._last_out: CorrectionOutput | None = None
        self._prev_yaw_add: tuple[int, float] | None = None
        self._next_heartbeat_us = 0
        self._next_timesync_us = 0
        self._timesync_sent: dict[int, int] = {}  # ts1 (ns) -> host send time (µs)
        self._rates_asked_us: int | None = None
        self._seen_us: dict[str, int] = {}
        self._stream_start_us: int | None = None
        self._commands: dict[int, tuple[int, int]] = {}  # command -> (tries, next µs)
        self._mode_done = not spec.offboard
        self._arm_done = not spec.arm
        self._params: dict[str, float] = {}
        self._params_asked_us: int | None = None
        self._mass_ref: tuple[float, float] | None = None  # (mass kg, hover thrust) at start
        self._mass_sent: tuple[float, int] | None = None
        self._mass_told = False
        self._clock: list[ClockSample] = []
        self._told: set[str] = set()
        self._closed = False
        # Frames in and out per side (the simulator's lockstep counts them).
        self.frames_from_autopilot = 0
        self.frames_from_user = 0
        self.datagrams_to_autopilot = 0
        self.datagrams_to_user = 0
        self.setpoints_sent = 0

    # ------------------------------------------------------------------ the seam
    @property
    def name(self) -> str:
        """``mavlink://CONNECTION`` with the mode."""
        mode = "hold" if self.spec.hold else f"proxy to {self.user.name if self.user else '-'}"
        signed = ", signed" if self.ap_codec.signed else ""
        return f"mavlink://{self.ap.name} ({mode}{signed})"

    @property
    def stats(self) -> AdapterStats:
        """Traffic counters (rejects by reason: the codecs' and the adapter's)."""
        return self._stats

    def _once(self, key: str, text: str) -> None:
        if key not in self._told:
            self._told.add(key)
            self._stats.notice(text)

    def poll(self, now_us: int) -> FlightStackInput:
        """Take in both links (forwarding what is not a setpoint); return the latest inputs."""
        for chunk in self.ap.read(now_us):
            for msg in self.ap_codec.parse(chunk):
                self.frames_from_autopilot += 1
                self._from_autopilot(msg, now_us)
                if self.user is not None and self.user.write(bytes(msg.get_msgbuf())):
                    self.datagrams_to_user += 1
        if self.user is not None:
            for chunk in self.user.read(now_us):
                for msg in self.user_codec.parse(chunk):
                    self.frames_from_user += 1
                    self._from_user(msg, now_us)
        self._sync_rejects()
        return self._input(now_us)

    def _sync_rejects(self) -> None:
        for side, codec in (("autopilot", self.ap_codec), ("user", self.user_codec)):
            for reason, n in codec.rejects.items():
                self._stats.rejects[f"{side}_{reason}"] = n

    # ------------------------------------------------------------------ from the autopilot
    def _from_autopilot(self, msg: MavMessage, now_us: int) -> None:
        kind = msg.get_type()
        v = self.v
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT" and msg.autopilot != MAV_AUTOPILOT_INVALID:
            if v.target is None:
                v.target = src
                self._stats.notice(f"autopilot: system {src[0]} component {src[1]}")
            if src == v.target:
                if v.autopilot is None:
                    v.autopilot = {
                        MAV_AUTOPILOT_PX4: "px4",
                        MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot",
                    }.get(msg.autopilot)
                    self._stats.notice(f"autopilot kind: {v.autopilot or msg.autopilot}")
                v.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
                v.custom_mode = int(msg.custom_mode)
                v.heartbeat_us = now_us
        if v.target is None or src[0] != v.target[0]:
            return  # state only from the autopilot's system
        self._seen_us[kind] = now_us
        if kind == "ATTITUDE_QUATERNION":
            v.attitude_enu = quat_ned_to_euler_enu((msg.q1, msg.q2, msg.q3, msg.q4))
            v.attitude_us, v.attitude_t_us = now_us, int(msg.time_boot_ms) * 1000
            v.quaternion_seen = True
        elif kind == "ATTITUDE" and not v.quaternion_seen:
            v.attitude_enu = euler_ned_to_enu(msg.roll, msg.pitch, msg.yaw)
            v.attitude_us, v.attitude_t_us = now_us, int(msg.time_boot_ms) * 1000
        elif kind == "LOCAL_POSITION_NED":
            v.pos_enu = ned_to_enu((msg.x, msg.y, msg.z))
            v.vel_enu = ned_to_enu((msg.vx, msg.vy, msg.vz))
            v.pos_us, v.pos_t_us = now_us, int(msg.time_boot_ms) * 1000
        elif kind == "ATTITUDE_TARGET":
            self._attitude_target(msg, now_us)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self._position_target(msg, now_us)
        elif kind == "HIGHRES_IMU":
            v.imu_time_us = int(msg.time_usec)
        elif kind == "TIMESYNC":
            self._timesync(msg, now_us)
        elif kind == "SYSTEM_TIME":
            ap_us = int(msg.time_boot_ms) * 1000
            self._clock.append(ClockSample(now_us, "system_time", ap_us, math.nan,
                                           float(ap_us - now_us)))  # fmt: skip
        elif kind == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            self._params[name.rstrip("\x00")] = float(msg.param_value)
        elif kind == "COMMAND_ACK" and msg.command in self._commands:
            ok = msg.result == 0
            answer = "accepted" if ok else f"refused ({msg.result})"
            self._stats.notice(f"autopilot: command {msg.command} {answer}")
            if ok:
                self._commands.pop(msg.command, None)

    def _attitude_target(self, msg: MavMessage, now_us: int) -> None:
        if msg.type_mask & 128:  # attitude ignored: a rate setpoint
            return
        q = [float(x) for x in msg.q]
        roll, pitch, yaw = quat_ned_to_euler_enu((q[0], q[1], q[2], q[3]))
        thrust_n = float(msg.thrust) * self.spec.thrust_n if self.spec.thrust_n else 0.0
        self.v.setpoint = AttitudeSetpoint(int(msg.time_boot_ms) * 1000, roll, pitch, yaw,
                                           thrust_n)  # fmt: skip
        self.v.setpoint_us = now_us

    def _position_target(self, msg: MavMessage, now_us: int) -> None:
        v = self.v
        mask = int(msg.type_mask)
        if msg.coordinate_frame != 1:
            return
        if (mask & IGNORE_POSITION) == 0:
            v.ref_pos_ned = (msg.x, msg.y, msg.z)
            v.ref_pos_enu = ned_to_enu(v.ref_pos_ned)
        v.ref_vel_enu = (
            ned_to_enu((msg.vx, msg.vy, msg.vz)) if (mask & IGNORE_VELOCITY) == 0 else (0.0,) * 3
        )
        if not mask & IGNORE_YAW:
            v.ref_yaw_ned = float(msg.yaw)
            v.ref_yaw_enu = wrap_pi(math.pi / 2.0 - msg.yaw)
        v.ref_us = now_us

    def _timesync(self, msg: MavMessage, now_us: int) -> None:
        if msg.tc1 == 0:  # the autopilot asks: in proxy mode the application answers
            if self.user is None:
                reply = self.ap_codec.mav.timesync_encode(now_us * 1000, msg.ts1)
                self._send_ap(reply)
            return
        sent_us = self._timesync_sent.pop(int(msg.ts1), None)
        if sent_us is None:
            return  # an answer to someone else's request
        rtt = float(now_us - sent_us)
        ap_us = int(msg.tc1) // 1000
        offset = ap_us - (sent_us + now_us) / 2.0
        self._clock.append(ClockSample(now_us, "timesync", ap_us, rtt, offset))

    def take_clock_samples(self) -> list[ClockSample]:
        """Return the time-sync samples since the last call (the daemon logs them)."""
        out, self._clock = self._clock, []
        return out

    # ------------------------------------------------------------------ from the user
    def _from_user(self, msg: MavMessage, now_us: int) -> None:
        kind = msg.get_type()
        if kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET"):
            if self.spec.hold:
                self._stats.reject("user_setpoint_in_hold")
                return
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                self._user_position = (PositionTarget.of(msg), now_us)
                self._user_attitude = None
            else:
                self._user_attitude = (AttitudeTarget.of(msg), now_us)
                self._user_position = None
            self._stats.inputs += 1
            if self._stream_start_us is None:
                self._stream_start_us = now_us
            return
        data = self.ap_codec.reencode(msg) if self.ap_codec.signed else bytes(msg.get_msgbuf())
        if self.ap.write(data):
            self.datagrams_to_autopilot += 1

    # ------------------------------------------------------------------ the inputs
    def _input(self, now_us: int) -> FlightStackInput:
        v = self.v
        sp: AttitudeSetpoint | None = None
        sp_rx: int | None = None
        ua = self._user_attitude
        if ua is not None and now_us - ua[1] <= self.spec.user_timeout_ms * 1000:
            # A companion position controller: its attitude is the desired one (eq. 55's
            # input), as in the UDP adapter.
            target, rx = ua
            r, p, y = quat_ned_to_euler_enu(target.q)
            thrust = target.thrust * self.spec.thrust_n if self.spec.thrust_n else 0.0
            sp, sp_rx = AttitudeSetpoint(target.time_boot_ms * 1000, r, p, y, thrust), rx
        # With position setpoints the autopilot's ATTITUDE_TARGET already holds the daemon's
        # own feed-forward: it is not the position controller's desired attitude (eq. 55's
        # input), and fed back it made the yaw correction worse (-55 % instead of -80 % RMS
        # yaw in the simulator). The methods then take the tilt from the mass parameter and
        # the estimated attitude ([correction] uav_mass_kg is needed).
        state: UavStateEstimate | None = None
        state_rx: int | None = None
        fresh = now_us - max(v.pos_us, v.attitude_us) <= STATE_MAX_AGE_US
        if v.pos_enu is not None and v.attitude_enu is not None and fresh:
            ref_fresh = v.ref_pos_enu is not None and now_us - v.ref_us <= STATE_MAX_AGE_US
            ref_pos = v.ref_pos_enu if ref_fresh and v.ref_pos_enu is not None else v.pos_enu
            ref_vel = v.ref_vel_enu if ref_fresh else (0.0, 0.0, 0.0)
            ref_yaw = v.ref_yaw_enu if ref_fresh and v.ref_yaw_enu is not None else (
                v.attitude_enu[2])  # fmt: skip
            state = UavStateEstimate(
                v.pos_t_us, v.pos_enu, v.vel_enu, *v.attitude_enu, ref_pos, ref_yaw, ref_vel
            )
            state_rx = max(v.pos_us, v.attitude_us)
        return FlightStackInput(sp, sp_rx, state, state_rx)

    # ------------------------------------------------------------------ to the autopilot
    def _send_ap(self, msg: MavMessage) -> None:
        if self.ap.write(self.ap_codec.encode(msg)):
            self.datagrams_to_autopilot += 1
            self._stats.outputs += 1
        else:
            self._stats.send_errors += 1

    def publish(self, out: CorrectionOutput) -> None:
        """Send this cycle's heartbeat, time sync, requests, then the setpoint (last)."""
        if self._closed:
            return
        now = out.t_us
        mav = self.ap_codec.mav
        if now >= self._next_heartbeat_us:
            self._next_heartbeat_us = now + HEARTBEAT_PERIOD_US
            self._send_ap(mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID,
                                               0, 0, MAV_STATE_ACTIVE))  # fmt: skip
        target = self.v.target
        if target is not None:
            if now >= self._next_timesync_us:
                self._next_timesync_us = now + TIMESYNC_PERIOD_US
                ts1 = now * 1000
                self._timesync_sent[ts1] = now
                for stale in [k for k, t in self._timesync_sent.items() if now - t > 5_000_000]:
                    del self._timesync_sent[stale]
                self._send_ap(mav.timesync_encode(0, ts1))
            self._request_rates(now, target)
            self._mass(now, out.mass_kg, target)
        sp = self._setpoint(out, target)
        if sp is not None:
            self._commands_due(now, target)
            self._send_ap(sp)
            self.setpoints_sent += 1
        self._last_out = out

    def _request_rates(self, now: int, target: tuple[int, int]) -> None:
        if not self.spec.request_rates:
            return
        asked = self._rates_asked_us
        if asked is not None and now - asked < RATE_RETRY_US:
            return
        missing = [n for n in STATE_MESSAGES if now - self._seen_us.get(n, -(10**12)) > 100_000]
        if asked is not None and not missing:
            return
        self._rates_asked_us = now
        interval_us = 1e6 / STATE_RATE_HZ
        for name in missing if asked is not None else STATE_MESSAGES:
            self._send_ap(self.ap_codec.mav.command_long_encode(
                target[0], target[1], MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                STATE_MESSAGES[name], interval_us, 0, 0, 0, 0, 0))  # fmt: skip

    def _usable(self, out: CorrectionOutput) -> bool:
        return not (out.flags & STALE_FLAGS)

    def _yaw_rate_add(self, out: CorrectionOutput) -> float:
        prev = self._prev_yaw_add
        self._prev_yaw_add = (out.t_us, out.yaw_rad)
        if prev is None or out.t_us <= prev[0]:
            return 0.0
        return -(out.yaw_rad - prev[1]) / ((out.t_us - prev[0]) * 1e-6)  # NED: sign flipped

    def _feedforward(self, out: CorrectionOutput, yaw_enu: float) -> Feedforward:
        yaw_add = out.yaw_rad
        if self.v.autopilot != "ardupilot":
            # PX4 turns thrust direction + yaw setpoint into its attitude setpoint
            # (bodyzToAttitude): keep the heading the adder would have given.
            r0, p0 = self._desired_tilt()
            yaw_add += body_z_heading_rad(r0 + out.roll_rad, p0 + out.pitch_rad) - (
                body_z_heading_rad(r0, p0))  # fmt: skip
        return feedforward_ned(out.roll_rad, out.pitch_rad, yaw_add, yaw_enu, out.offset_w_m)

    def _desired_tilt(self) -> tuple[float, float]:
        """Return the autopilot's tilt without the feed-forward (ATTITUDE_TARGET less it)."""
        sp, last = self.v.setpoint, self._last_out
        if sp is None:
            return (0.0, 0.0)
        if last is None or not self._usable(last):
            return (sp.roll_rad, sp.pitch_rad)
        return (sp.roll_rad - last.roll_rad, sp.pitch_rad - last.pitch_rad)

    def _heading(self) -> float:
        v = self.v
        if v.attitude_enu is not None:
            return v.attitude_enu[2]
        return v.ref_yaw_enu or 0.0

    def _setpoint(self, out: CorrectionOutput, target: tuple[int, int] | None) -> Any:
        usable = self._usable(out)
        yaw_rate = self._yaw_rate_add(out) if usable else 0.0
        mav = self.ap_codec.mav
        now = out.t_us
        if self.spec.hold:
            hold = self._hold_point(now)
            if hold is None or target is None:
                return None
            ff = self._feedforward(out, self._heading()) if usable else None
            sp = hold_target(now // 1000, target, hold[0], hold[1], ff)
            return mav.set_position_target_local_ned_encode(*sp.values())
        limit_us = self.spec.user_timeout_ms * 1000
        up = self._user_position
        if up is not None and now - up[1] <= limit_us:
            sp_p = up[0]
            if usable:
                c = correct_position_target(sp_p, self._feedforward(out, self._heading()),
                                            yaw_rate)  # fmt: skip
                if not c.corrected:
                    self._once(f"uncorrected:{c.why}", f"setpoint passed uncorrected: {c.why}")
                assert isinstance(c.target, PositionTarget)
                sp_p = c.target
            return mav.set_position_target_local_ned_encode(*sp_p.values())
        ua = self._user_attitude
        if ua is not None and now - ua[1] <= limit_us:
            sp_a = ua[0]
            if usable:
                c = correct_attitude_target(sp_a, out.roll_rad, out.pitch_rad, out.yaw_rad)
                if not c.corrected:
                    self._once(f"uncorrected:{c.why}", f"setpoint passed uncorrected: {c.why}")
                assert isinstance(c.target, AttitudeTarget)
                sp_a = c.target
            return mav.set_attitude_target_encode(*sp_a.values())
        if up is not None or ua is not None:
            self._once("user_gone", "the offboard application's setpoints stopped: nothing "
                       "is sent (the autopilot's offboard-loss failsafe applies)")  # fmt: skip
        return None

    def _hold_point(self, now: int) -> tuple[Vec3, float] | None:
        if self._hold is not None:
            return self._hold
        v = self.v
        if v.pos_enu is None or v.attitude_enu is None:
            return None
        ref_fresh = v.ref_pos_ned is not None and now - v.ref_us <= STATE_MAX_AGE_US
        if ref_fresh and v.ref_pos_ned is not None:
            pos_ned: Vec3 = v.ref_pos_ned
        else:
            e = v.pos_enu
            pos_ned = (e[1], e[0], -e[2])
        yaw_ned = v.ref_yaw_ned if ref_fresh and v.ref_yaw_ned is not None else wrap_pi(
            math.pi / 2.0 - v.attitude_enu[2])  # fmt: skip
        self._hold = (pos_ned, yaw_ned)
        self._stream_start_us = now
        self._stats.notice(
            f"hold: position N {pos_ned[0]:.2f} E {pos_ned[1]:.2f} D {pos_ned[2]:.2f} m, "
            f"yaw {math.degrees(yaw_ned):.1f} deg (NED)"
        )
        return self._hold

    # ------------------------------------------------------------------ asked-for commands
    def _commands_due(self, now: int, target: tuple[int, int] | None) -> None:
        if target is None or self._stream_start_us is None:
            return
        if now - self._stream_start_us < MODE_AFTER_STREAM_US:
            return
        v = self.v
        if not self._arm_done:
            if v.armed:
                self._arm_done = True
            else:
                self._command(now, target, MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
                return
        if not self._mode_done:
            if self._in_offboard():
                self._mode_done = True
                self._stats.notice("autopilot in offboard / Guided")
            elif v.armed:
                main = PX4_MAIN_MODE_OFFBOARD if v.autopilot != "ardupilot" else (
                    ARDUPILOT_COPTER_GUIDED)  # fmt: skip
                self._command(now, target, MAV_CMD_DO_SET_MODE,
                              (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main)))  # fmt: skip

    def _in_offboard(self) -> bool:
        v = self.v
        if v.autopilot == "ardupilot":
            return v.custom_mode == ARDUPILOT_COPTER_GUIDED
        return (v.custom_mode >> 16) & 0xFF == PX4_MAIN_MODE_OFFBOARD

    def _command(self, now: int, target: tuple[int, int], command: int,
                 params: tuple[float, ...]) -> None:  # fmt: skip
        tries, due = self._commands.get(command, (0, 0))
        if now < due:
            return
        if tries >= COMMAND_TRIES:
            self._once(f"gave_up:{command}", f"autopilot: command {command} not taken after "
                       f"{COMMAND_TRIES} tries; given up")  # fmt: skip
            if command == MAV_CMD_COMPONENT_ARM_DISARM:
                self._arm_done = True
            else:
                self._mode_done = True
            return
        p = (*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[:7]
        self._send_ap(self.ap_codec.mav.command_long_encode(target[0], target[1], command,
                                                            0, *p))  # fmt: skip
        self._commands[command] = (tries + 1, now + COMMAND_RETRY_US)

    # ------------------------------------------------------------------ the mass parameter
    def _mass(self, now: int, mass_kg: float, target: tuple[int, int]) -> None:
        mode = self.spec.mass
        kind = self.v.autopilot
        if mode == "off" or kind not in HOVER_PARAMS or not math.isfinite(mass_kg):
            return
        hover_name, learn_name = HOVER_PARAMS[kind]
        mav = self.ap_codec.mav
        wanted = (hover_name,) if mode == "param" else (hover_name, learn_name)
        if any(n not in self._params for n in wanted):
            if self._params_asked_us is None or now - self._params_asked_us > RATE_RETRY_US:
                self._params_asked_us = now
                for n in wanted:
                    if n not in self._params:
                        self._send_ap(mav.param_request_read_encode(target[0], target[1],
                                                                    n.encode(), -1))  # fmt: skip
            return
        if mode == "auto" and self._params[learn_name] >= 1.0:
            if not self._mass_told:
                self._mass_told = True
                self._stats.notice(
                    f"{kind} learns its hover thrust itself ({learn_name} = "
                    f"{self._params[learn_name]:g}): no mass parameter is sent"
                )
            return
        if self._mass_ref is None:
            self._mass_ref = (mass_kg, self._params[hover_name])
            self._mass_sent = (mass_kg, now)
            h0 = self._params[hover_name]
            self._stats.notice(
                f"mass parameter {mass_kg:.3f} kg <-> {hover_name} {h0:.3f} (scaled with the mass)"
            )
            return
        last, when = self._mass_sent or (mass_kg, 0)
        if abs(mass_kg - last) <= MASS_MIN_CHANGE * last or now - when < MASS_PERIOD_US:
            return
        m0, h0 = self._mass_ref
        hover = min(max(h0 * mass_kg / m0, 0.1), 0.9)
        self._mass_sent = (mass_kg, now)
        self._send_ap(mav.param_set_encode(target[0], target[1], hover_name.encode(), hover,
                                           MAV_PARAM_TYPE_REAL32))  # fmt: skip
        self._stats.notice(f"{hover_name} = {hover:.3f} for {mass_kg:.3f} kg")

    def close(self) -> None:
        """Close both links."""
        if self._closed:
            return
        self._closed = True
        self.ap.close()
        if self.user is not None:
            self.user.close()


def open_mavlink(spec_text: str, allow_remote: bool = False) -> MavlinkFlightStack:
    """Parse ``mavlink://...`` and open the adapter."""
    return MavlinkFlightStack(parse_mavlink_spec(spec_text), allow_remote=allow_remote)
