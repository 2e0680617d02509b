"""The MAVLink adapter against a minimal pymavlink vehicle and application written here.

Not the project's simulator: a UDP socket with pymavlink's MAVLink object on each side. The
tests check message ids, type masks, frames and the sign of the feed-forward, pass-through
both ways, the stale behaviour, user timeout, hold mode, signing, ids, heartbeats, time sync,
the mass mapping and that nothing switches modes or arms unless asked. The SITL command of
docs/flight-stack.md (``mavlink://udpin:127.0.0.1:14540?user=udpout:...``) is the adapter these
tests open (on port 0).
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from uavarm.host.cycle import CorrectionFlags
from uavarm.host.flightstack import FlightStackSpecError, open_flight_stack
from uavarm.host.flightstack.mavlink import MavlinkFlightStack
from uavarm.host.flightstack.mavlink_frames import euler_enu_to_quat_ned, quat_ned_to_euler_enu
from uavarm.host.flightstack.mavlink_spec import parse_mavlink_spec
from uavarm.host.flightstack.types import CorrectionOutput

PX4 = mav2.MAV_AUTOPILOT_PX4
POS_ONLY = 0b110111111000  # ArduPilot's "use position" mask (3576)
POS_VEL_ACC = 0b110000000000  # 3072: position + velocity + acceleration, no yaw, no yaw rate


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


class Peer:
    """A MAVLink endpoint on a loopback UDP socket: pymavlink does the framing."""

    def __init__(self, sysid: int, compid: int, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.sink = _Sink()
        self.mav = mav2.MAVLink(self.sink, sysid, compid)
        self.mav.robust_parsing = True
        self.to: tuple[str, int] | None = None
        self.raw: list[bytes] = []
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 7
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def send(self, msg: object) -> bytes:
        self.mav.send(msg)
        data = self.sink.frames.pop()
        assert self.to is not None
        self.sock.sendto(data, self.to)
        return data

    def receive(self, until: Callable[[list[object]], bool], timeout_s: float = 2.0) -> list:
        got: list = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not until(got):
            try:
                data, sender = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.to = self.to or sender
            self.raw.append(data)
            got.extend(m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")
        return got

    def drain(self, settle_s: float = 0.05) -> list:
        end = time.monotonic() + settle_s
        got: list = []
        self.sock.settimeout(0.01)
        while time.monotonic() < end:
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.raw.append(data)
            got.extend(m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")
        self.sock.settimeout(0.5)
        return got

    def close(self) -> None:
        self.sock.close()


def _types(msgs: list) -> list[str]:
    return [m.get_type() for m in msgs]


def _out(t_us: int, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0,
         flags: CorrectionFlags = CorrectionFlags.ACTIVE, mass: float = math.nan,
         offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> CorrectionOutput:  # fmt: skip
    return CorrectionOutput(t_us, roll, pitch, yaw, offset, mass, flags)


class Rig:
    """Adapter + vehicle (PX4 unless told) + application, with explicit daemon time."""

    def __init__(self, options: str = "", autopilot: int = PX4, user: bool = True,
                 vehicle_key: bytes | None = None) -> None:  # fmt: skip
        self.vehicle = Peer(1, 1, vehicle_key)
        self.app = Peer(245, 190) if user else None
        query = f"user=udpout:127.0.0.1:{self.app.port}" if self.app else "hold=1"
        spec = f"mavlink://udpin:127.0.0.1:0?{query}" + (f"&{options}" if options else "")
        stack = open_flight_stack(spec)
        assert isinstance(stack, MavlinkFlightStack)
        self.stack = stack
        self.vehicle.to = stack.ap.address  # type: ignore[attr-defined]
        self.autopilot = autopilot
        self.now_us = 1_000_000

    def heartbeat(self, custom_mode: int = 0, armed: bool = True) -> None:
        base = mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
        self.vehicle.send(
            self.vehicle.mav.heartbeat_encode(
                mav2.MAV_TYPE_QUADROTOR, self.autopilot, base, custom_mode, mav2.MAV_STATE_ACTIVE
            )
        )

    def state(self, yaw_ned: float = 0.0, pos_ned: tuple[float, float, float] = (1.0, 2.0, -3.0),
              vel_ned: tuple[float, float, float] = (0.1, 0.2, -0.3)) -> None:  # fmt: skip
        q = euler_enu_to_quat_ned(0.0, 0.0, math.pi / 2 - yaw_ned)
        v = self.vehicle.mav
        self.vehicle.send(v.attitude_quaternion_encode(1000, *q, 0.0, 0.0, 0.0))
        self.vehicle.send(v.local_position_ned_encode(1000, *pos_ned, *vel_ned))

    def poll(self, frames: int) -> None:
        """Poll until the adapter has taken ``frames`` more frames (loopback: at once)."""
        want = self.stack.frames_from_autopilot + self.stack.frames_from_user + frames
        for _ in range(200):
            self.stack.poll(self.now_us)
            if self.stack.frames_from_autopilot + self.stack.frames_from_user >= want:
                return
            time.sleep(0.005)
        raise AssertionError("the adapter did not receive the frames")

    def publish(self, out: CorrectionOutput) -> None:
        self.stack.publish(out)

    def app_setpoint(self, mask: int = POS_ONLY, yaw: float = 0.3, yaw_rate: float = 0.0) -> None:
        assert self.app is not None
        self.app.to = self.app.to or ("127.0.0.1", self.stack.user.address[1])  # type: ignore[union-attr]
        self.app.send(self.app.mav.set_position_target_local_ned_encode(
            1234, 1, 1, mav2.MAV_FRAME_LOCAL_NED, mask, 5.0, 6.0, -2.0,
            0.5, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, yaw_rate))  # fmt: skip

    def setpoints(self) -> list:
        got = self.vehicle.drain()
        return [m for m in got if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]

    def close(self) -> None:
        self.stack.close()
        self.vehicle.close()
        if self.app is not None:
            self.app.close()


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    yield r
    r.close()


def _up(r: Rig) -> None:
    r.heartbeat()
    r.state()
    r.poll(3)


def test_spec_refuses_what_it_cannot_use() -> None:
    for bad, words in (
        ("mavlink://udpin:127.0.0.1:14540", "user=CONNECTION"),
        ("mavlink://udpin:127.0.0.1:14540?hold=1&user=udpout:127.0.0.1:1", "one of them"),
        ("mavlink://udpin:127.0.0.1:14540?hold=1&sysid=300", "sysid=300"),
        ("mavlink://udpin:127.0.0.1:14540?hold=1&colour=red", "unknown option"),
        ("mavlink://bogus:1?hold=1", "expected udpin"),
        ("mavlink://udpin:0.0.0.0:14540?hold=1", "not a loopback"),
    ):
        with pytest.raises(FlightStackSpecError, match=words):
            open_flight_stack(bad)
    spec = parse_mavlink_spec("mavlink:///dev/ttyACM0:921600?hold=1&sysid=3&compid=194")
    assert spec.autopilot_link.device == "/dev/ttyACM0" and spec.autopilot_link.baud == 921600
    assert (spec.sysid, spec.compid) == (3, 194)


def test_state_in_is_converted_to_enu_flu(rig: Rig) -> None:
    _up(rig)
    got = rig.stack.poll(rig.now_us)
    assert got.state is not None
    assert got.state.pos_w_m == pytest.approx((2.0, 1.0, 3.0))  # NED (1, 2, -3)
    assert got.state.vel_w_mps == pytest.approx((0.2, 0.1, 0.3))
    assert got.state.yaw_rad == pytest.approx(math.pi / 2)  # nose north
    assert rig.stack.v.target == (1, 1) and rig.stack.v.autopilot == "px4"


def test_an_arm_pushing_north_gives_a_southward_feedforward(rig: Rig) -> None:
    _up(rig)  # nose north: body x is north
    rig.app_setpoint(mask=POS_ONLY)
    rig.poll(1)
    # The feed-forward's answer to a +x_B (north) arm force: pitch down (negative), 1 deg.
    rig.publish(_out(rig.now_us, pitch=math.radians(-1.0), yaw=math.radians(2.0)))
    sps = rig.setpoints()
    assert len(sps) == 1
    sp = sps[0]
    assert sp.get_msgId() == mav2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED == 84
    assert sp.coordinate_frame == mav2.MAV_FRAME_LOCAL_NED
    assert sp.type_mask == POS_VEL_ACC  # acceleration given, a zero velocity with the position
    assert sp.afx == pytest.approx(-9.80665 * math.tan(math.radians(1.0)), rel=1e-5)  # south
    assert abs(sp.afy) < 1e-6 and sp.afz == 0.0
    assert (sp.x, sp.y, sp.z) == pytest.approx((5.0, 6.0, -2.0))  # position passes through
    assert (sp.vx, sp.vy, sp.vz) == (0.0, 0.0, 0.0)
    assert sp.yaw == pytest.approx(0.3)  # the app's mask ignores yaw: not touched
    assert (sp.target_system, sp.target_component) == (1, 1)


def test_yaw_and_roll_signs_and_the_heading(rig: Rig) -> None:
    rig.heartbeat()
    rig.state(yaw_ned=math.pi / 2)  # nose east: body y (left) is north
    rig.poll(3)
    rig.app_setpoint(mask=POS_ONLY & ~1024, yaw=0.3)  # position and yaw
    rig.poll(1)
    # Positive roll tilts the thrust toward -y_B, here south; a +2 deg ENU yaw addition
    # (counter-clockwise seen from above) is -2 deg in NED.
    rig.publish(_out(rig.now_us, roll=math.radians(1.0), yaw=math.radians(2.0)))
    sp = rig.setpoints()[0]
    assert sp.afx == pytest.approx(-9.80665 * math.tan(math.radians(1.0)), rel=1e-5)
    assert abs(sp.afy) < 1e-6
    assert sp.yaw == pytest.approx(0.3 - math.radians(2.0))
    assert not sp.type_mask & 1024


def test_unrelated_messages_pass_both_ways_unchanged(rig: Rig) -> None:
    _up(rig)
    rig.app_setpoint()
    rig.poll(1)
    assert rig.app is not None
    app_got = rig.app.drain()
    assert {"HEARTBEAT", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"} <= set(_types(app_got))
    text = rig.vehicle.send(rig.vehicle.mav.statustext_encode(6, b"hello from the autopilot"))
    cmd = rig.app.send(rig.app.mav.command_long_encode(1, 1, mav2.MAV_CMD_DO_SET_MODE, 0,
                                                       1, 6, 0, 0, 0, 0, 0))  # fmt: skip
    params = rig.app.send(rig.app.mav.param_request_list_encode(1, 1))
    rig.poll(3)
    assert text in rig.app.drain() or text in rig.app.raw  # byte for byte
    before_publish = rig.vehicle.drain()
    assert cmd in rig.vehicle.raw and params in rig.vehicle.raw  # byte for byte
    # The application's setpoint itself is not forwarded as it came: once per cycle, corrected.
    assert "SET_POSITION_TARGET_LOCAL_NED" not in _types(before_publish)


def test_stale_corrections_send_the_setpoint_uncorrected(rig: Rig) -> None:
    _up(rig)
    rig.app_setpoint(mask=POS_ONLY)
    rig.poll(1)
    for flags in (CorrectionFlags.STALE, CorrectionFlags.SWITCHED_OFF,
                  CorrectionFlags.LINK_DOWN | CorrectionFlags.STALE):  # fmt: skip
        rig.now_us += 10_000
        rig.publish(_out(rig.now_us, pitch=-0.05, flags=flags))
        sp = rig.setpoints()
        assert len(sp) == 1, flags  # never nothing
        assert sp[0].type_mask == POS_ONLY and sp[0].afx == 0.0  # the application's own
        assert (sp[0].vx, sp[0].x) == (0.5, 5.0)


def test_a_silent_application_is_not_kept_alive(rig: Rig) -> None:
    _up(rig)
    rig.app_setpoint()
    rig.poll(1)
    rig.publish(_out(rig.now_us + 400_000))
    assert len(rig.setpoints()) == 1  # re-sent with the fresh correction
    rig.publish(_out(rig.now_us + 600_000))
    assert rig.setpoints() == []  # the autopilot's offboard-loss failsafe applies
    notices = rig.stack.stats.take_notices()
    assert any("offboard-loss failsafe" in n for n in notices)


def test_attitude_setpoints_get_eq55_on_the_quaternion(rig: Rig) -> None:
    _up(rig)
    assert rig.app is not None
    q = euler_enu_to_quat_ned(0.01, -0.02, 0.5)
    rig.app.to = ("127.0.0.1", rig.stack.user.address[1])  # type: ignore[union-attr]
    rig.app.send(rig.app.mav.set_attitude_target_encode(77, 1, 1, 7, q, 0, 0, 0, 0.55))
    rig.poll(1)
    got = rig.stack.poll(rig.now_us)
    assert got.setpoint is not None and got.setpoint.yaw_rad == pytest.approx(0.5)
    rig.publish(_out(rig.now_us, roll=0.03, pitch=0.04, yaw=-0.1))
    msgs = [m for m in rig.vehicle.drain() if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(msgs) == 1 and msgs[0].get_msgId() == 82
    assert quat_ned_to_euler_enu(tuple(msgs[0].q)) == pytest.approx((0.04, 0.02, 0.4), abs=1e-6)
    assert msgs[0].thrust == pytest.approx(0.55) and msgs[0].type_mask == 7


def test_hold_mode_streams_the_current_position_with_the_feedforward() -> None:
    r = Rig(user=False)
    try:
        _up(r)
        r.publish(_out(r.now_us, pitch=math.radians(-1.0)))
        sp = r.setpoints()
        assert len(sp) == 1
        assert sp[0].type_mask == 2048 and sp[0].coordinate_frame == 1
        assert (sp[0].x, sp[0].y, sp[0].z) == pytest.approx((1.0, 2.0, -3.0))
        assert sp[0].afx < 0.0 and sp[0].time_boot_ms == r.now_us // 1000
        r.publish(_out(r.now_us + 10_000, pitch=-0.1, flags=CorrectionFlags.STALE))
        stale = r.setpoints()
        assert len(stale) == 1 and stale[0].afx == 0.0  # the same hold, no feed-forward
    finally:
        r.close()


def test_ids_heartbeat_rates_timesync_and_no_mode_switch_unless_asked(rig: Rig) -> None:
    _up(rig)
    rig.app_setpoint()
    sent: list = []
    for k in range(300):  # 3 s of daemon cycles
        rig.now_us += 10_000
        if k % 20 == 0:
            rig.app_setpoint()
            rig.poll(1)
        rig.publish(_out(rig.now_us))
        if k % 50 == 0:
            sent += rig.vehicle.drain(0.01)
    sent += rig.vehicle.drain()
    own = [m for m in sent if m.get_srcSystem() == 1 and m.get_srcComponent() == 191]
    beats = [m for m in own if m.get_type() == "HEARTBEAT"]
    assert len(beats) >= 3 and beats[0].type == mav2.MAV_TYPE_ONBOARD_CONTROLLER
    commands = [m.command for m in own if m.get_type() == "COMMAND_LONG"]
    assert mav2.MAV_CMD_SET_MESSAGE_INTERVAL in commands
    assert mav2.MAV_CMD_DO_SET_MODE not in commands
    assert mav2.MAV_CMD_COMPONENT_ARM_DISARM not in commands
    requests = [m for m in own if m.get_type() == "TIMESYNC" and m.tc1 == 0]
    assert requests
    # Answer one as an autopilot does: its own clock in tc1, the request's ts1 back.
    rig.vehicle.send(rig.vehicle.mav.timesync_encode(123_456_000_000, requests[-1].ts1))
    rig.poll(1)
    samples = rig.stack.take_clock_samples()
    assert [s.source for s in samples] == ["timesync"] and samples[0].autopilot_us == 123_456_000


def test_mode_switch_and_arming_when_asked() -> None:
    r = Rig(options="offboard=1&arm=1&sysid=7&compid=194")
    try:
        r.heartbeat(armed=False)
        r.state()
        r.poll(3)
        commands: list = []
        for k in range(250):
            r.now_us += 10_000
            if k % 20 == 0:
                r.app_setpoint()
                r.poll(1)
            r.publish(_out(r.now_us))
            if k == 200:
                r.heartbeat(armed=True)  # armed now: the mode comes next
                r.poll(1)
            commands += [m for m in r.vehicle.drain(0.002) if m.get_type() == "COMMAND_LONG"]
        ids = [(m.command, m.get_srcSystem(), m.get_srcComponent()) for m in commands]
        assert (mav2.MAV_CMD_COMPONENT_ARM_DISARM, 7, 194) in ids
        modes = [m for m in commands if m.command == mav2.MAV_CMD_DO_SET_MODE]
        assert modes and modes[0].param2 == 6  # PX4 main mode OFFBOARD
    finally:
        r.close()


def test_mass_is_sent_only_where_the_autopilot_does_not_learn_it() -> None:
    for learns, expect in ((1.0, False), (0.0, True)):
        r = Rig()
        try:
            _up(r)
            r.app_setpoint()
            r.poll(1)
            r.publish(_out(r.now_us, mass=3.0))
            asked = [m for m in r.vehicle.drain() if m.get_type() == "PARAM_REQUEST_READ"]
            assert {m.param_id for m in asked} == {"MPC_THR_HOVER", "MPC_USE_HTE"}
            v = r.vehicle.mav
            r.vehicle.send(v.param_value_encode(b"MPC_THR_HOVER", 0.5, 9, 2, 0))
            r.vehicle.send(v.param_value_encode(b"MPC_USE_HTE", learns, 6, 2, 1))
            r.poll(2)
            for mass in (3.0, 3.0, 3.5):
                r.now_us += 1_100_000
                r.app_setpoint()
                r.poll(1)
                r.publish(_out(r.now_us, mass=mass))
            sets = [m for m in r.vehicle.drain() if m.get_type() == "PARAM_SET"]
            if expect:
                assert len(sets) == 1 and sets[0].param_id == "MPC_THR_HOVER"
                assert sets[0].param_value == pytest.approx(0.5 * 3.5 / 3.0)
            else:
                assert sets == []
        finally:
            r.close()


def test_signing(tmp_path: Path) -> None:
    key = os.urandom(32)
    key_file = tmp_path / "mav.key"
    key_file.write_text(key.hex())
    key_file.chmod(0o600)
    r = Rig(options=f"key={key_file}", vehicle_key=key)
    try:
        _up(r)  # signed by the vehicle: taken
        assert r.stack.poll(r.now_us).state is not None
        r.app_setpoint()
        r.poll(1)
        r.publish(_out(r.now_us, pitch=-0.01))
        got = r.vehicle.drain()
        assert got and all(m.get_signed() for m in got)  # checked by the vehicle's parser
        # An unsigned or wrongly signed autopilot message is refused.
        plain = Peer(1, 1)
        plain.to = r.stack.ap.address  # type: ignore[attr-defined]
        r.stack.ap._peers.peer = None  # type: ignore[attr-defined]  (let this socket be heard)
        plain.send(plain.mav.local_position_ned_encode(2000, 9.0, 9.0, 9.0, 0, 0, 0))
        wrong = Peer(1, 1, os.urandom(32))
        wrong.to = plain.to
        for _ in range(100):
            r.stack.poll(r.now_us)
            if r.stack.stats.rejects.get("autopilot_unsigned"):
                break
            time.sleep(0.005)
        assert r.stack.stats.rejects.get("autopilot_unsigned", 0) >= 1
        assert r.stack.v.pos_enu == pytest.approx((2.0, 1.0, 3.0))  # not moved to (9, 9, -9)
        plain.close()
        wrong.close()
    finally:
        r.close()
    bad = tmp_path / "short.key"
    bad.write_text(os.urandom(16).hex())
    bad.chmod(0o600)
    with pytest.raises(FlightStackSpecError, match="32-byte"):
        open_flight_stack(f"mavlink://udpin:127.0.0.1:0?hold=1&key={bad}")


def test_a_foreign_sender_is_not_heard(rig: Rig) -> None:
    _up(rig)
    intruder = Peer(1, 1)
    intruder.to = rig.stack.ap.address  # type: ignore[attr-defined]
    intruder.send(intruder.mav.local_position_ned_encode(3000, 50.0, 50.0, 50.0, 0, 0, 0))
    for _ in range(50):
        rig.stack.poll(rig.now_us)
        if rig.stack.ap.rejected_foreign:  # type: ignore[attr-defined]
            break
        time.sleep(0.005)
    assert rig.stack.ap.rejected_foreign == 1  # type: ignore[attr-defined]
    assert rig.stack.v.pos_enu == pytest.approx((2.0, 1.0, 3.0))
    intruder.close()
