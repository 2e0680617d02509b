"""A recorded MAVLink exchange (tests/vectors/mavlink_x_swing.tlog) replayed through the adapter.

Recorded with ``uavarm sim --config configs/thesis_x_swing.toml --compensation feedforward
--flight-stack mavlink --duration 2.5 --seed 1 --tlog tests/vectors/mavlink_x_swing.tlog``
(2.5 s: the arm's first swing starts at 2 s). pymavlink's tlog: links 0 vehicle -> daemon,
1 daemon -> vehicle, 2 application -> daemon, 3 daemon -> application; the corrections the
daemon published are beside it (``.corrections.json``). The replay feeds links 0 and 2 to a
fresh adapter at the recorded times, publishes the recorded corrections, and must send the
vehicle exactly the recorded frames.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from pymavlink import mavutil

from uavarm.host.cycle import CorrectionFlags
from uavarm.host.flightstack.mavlink import MavlinkFlightStack
from uavarm.host.flightstack.mavlink_spec import parse_mavlink_spec
from uavarm.host.flightstack.types import CorrectionOutput

VECTOR = Path(__file__).resolve().parents[1] / "vectors" / "mavlink_x_swing.tlog"


def _frames() -> list[tuple[int, int, object]]:
    log = mavutil.mavlink_connection(str(VECTOR), dialect="ardupilotmega")
    out = []
    while True:
        m = log.recv_msg()
        if m is None:
            break
        assert m.get_type() != "BAD_DATA"
        out.append((round(m._timestamp * 1e6) & ~3, m._link, m))
    return out


class _Fake:
    """A transport the test fills and reads."""

    name = "replay"

    def __init__(self) -> None:
        self.inbox: list[bytes] = []
        self.sent: list[bytes] = []

    def read(self, now_us: int) -> list[bytes]:
        out, self.inbox = self.inbox, []
        return out

    def write(self, data: bytes) -> bool:
        self.sent.append(bytes(data))
        return True

    def fileno(self) -> int:
        return -1

    def close(self) -> None:
        pass


def test_the_recorded_exchange_decodes_with_the_expected_messages() -> None:
    frames = _frames()
    by_link: dict[int, set[str]] = defaultdict(set)
    for _, link, m in frames:
        by_link[link].add(m.get_type())
    assert {"HEARTBEAT", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET",
            "POSITION_TARGET_LOCAL_NED", "TIMESYNC", "COMMAND_ACK"} <= by_link[0]  # fmt: skip
    assert {"SET_POSITION_TARGET_LOCAL_NED", "HEARTBEAT", "TIMESYNC", "COMMAND_LONG"} <= by_link[1]
    assert by_link[2] == {"SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG"}
    sps = [m for _, link, m in frames if link == 1 and m.get_type() ==
           "SET_POSITION_TARGET_LOCAL_NED"]  # fmt: skip
    assert len(sps) > 200 and all(m.coordinate_frame == 1 and m.type_mask == 2048 for m in sps)
    # The first swing (+x at yaw 0, east) is answered with a westward feed-forward: NED y < 0.
    assert min(m.afy for m in sps) < -0.05


def test_replaying_it_through_the_adapter_gives_the_recorded_frames() -> None:
    frames = _frames()
    corrections = json.loads(VECTOR.with_suffix(".corrections.json").read_text())
    ap, user = _Fake(), _Fake()
    spec = parse_mavlink_spec("mavlink://udpin:127.0.0.1:0?user=udpout:127.0.0.1:9&thrust_n=60")
    stack = MavlinkFlightStack(spec, autopilot_transport=ap, user_transport=user)
    sent_by_cycle: dict[int, list[bytes]] = defaultdict(list)
    for t, link, m in frames:
        if link == 1:
            sent_by_cycle[t].append(bytes(m.get_msgbuf()))
    i = 0
    for c in corrections:
        t = c["t_us"]
        while i < len(frames) and (
            frames[i][0] < t or (frames[i][1] == 2 and frames[i][0] <= t)
        ):
            _, link, m = frames[i]
            i += 1
            if link in (0, 2):
                (ap if link == 0 else user).inbox.append(bytes(m.get_msgbuf()))
        stack.poll(t)
        stack.publish(CorrectionOutput(
            t, c["roll_rad"], c["pitch_rad"], c["yaw_rad"], tuple(c["offset_w_m"]),
            c["mass_kg"], CorrectionFlags(c["flags"]),
        ))  # fmt: skip
        assert ap.sent == sent_by_cycle.get(t, []), f"cycle at {t} us"
        ap.sent.clear()
    assert i > 0.9 * len(frames)
