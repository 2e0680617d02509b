"""The whole stack through real sockets: daemon <-> simulated vehicle over MAVLink UDP.

``fly(..., flight_stack="mavlink")`` replaces the in-process adder with
:class:`MavlinkRig`: the world becomes a MAVLink vehicle
(:mod:`uavarm.sim.wholestack.mavlink_vehicle`), the daemon runs the real MAVLink adapter
(``mavlink://udpin:127.0.0.1:0?...``, as a user would start it), and either the simulated
offboard application streams the scenario's reference to the daemon's proxy port
(``proxy``) or the daemon holds position itself (``hold``). Per 10 ms the runner

1. advances the world (its control cycle sends the vehicle's state messages) and lets the
   application send the setpoint for the next control cycle,
2. waits until the adapter has taken every frame both sent, then runs the daemon's cycle,
3. waits until the vehicle (and the application) have taken every frame the daemon sent,

so each control cycle flies the daemon's setpoint of the cycle before it, as the in-process
adder does, and a lost datagram fails the run (:class:`VehicleLockstepError`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from uavarm.host.flightstack.mavlink import MavlinkFlightStack
from uavarm.host.flightstack.mavlink_spec import parse_mavlink_spec
from uavarm.host.flightstack.types import CorrectionOutput
from uavarm.sim.wholestack.mavlink_vehicle import (
    RECEIVE_TIMEOUT_S,
    MavlinkVehicle,
    OffboardApplication,
    TlogRecorder,
    VehicleLockstepError,
)

MAVLINK_MODES = ("proxy", "hold")


def autopilot_of(profile: str) -> str:
    """Return the MAVLink semantics a profile's vehicle speaks (stiff: PX4's)."""
    return "ardupilot" if profile == "ardupilot" else "px4"


class _RecordingStack:
    """The adapter with every published correction kept (for a test vector)."""

    def __init__(self, inner: MavlinkFlightStack, out: list[dict[str, Any]]) -> None:
        self.inner = inner
        self.out = out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def publish(self, c: CorrectionOutput) -> None:
        self.out.append({
            "t_us": c.t_us, "roll_rad": c.roll_rad, "pitch_rad": c.pitch_rad,
            "yaw_rad": c.yaw_rad, "offset_w_m": list(c.offset_w_m), "mass_kg": c.mass_kg,
            "flags": int(c.flags),
        })  # fmt: skip
        self.inner.publish(c)


class MavlinkRig:
    """Vehicle, application and the daemon's adapter of one simulated flight.

    Parameters
    ----------
    world
        The world (wrapped as the vehicle).
    mode
        ``proxy`` (the simulated application's setpoints, corrected) or ``hold``.
    tlog
        Record the vehicle's link as a telemetry log here (and the published corrections
        beside it, ``.corrections.json``).
    """

    def __init__(self, world: Any, mode: str = "proxy", tlog: Path | None = None) -> None:
        if mode not in MAVLINK_MODES:
            raise ValueError(f"MAVLink mode must be one of {', '.join(MAVLINK_MODES)}")
        self.mode = mode
        kind = autopilot_of(world.scenario.controller.profile)
        self.vehicle = MavlinkVehicle(world, kind)
        self.app = OffboardApplication(world, kind) if mode == "proxy" else None
        query = f"user=udpout:127.0.0.1:{self.app.address[1]}" if self.app else "hold=1"
        spec = parse_mavlink_spec(
            f"mavlink://udpin:127.0.0.1:0?{query}&thrust_n={self.vehicle.thrust_unit_n:g}"
        )
        self.adapter = MavlinkFlightStack(spec)
        self.vehicle.connect(self.adapter.ap.address)  # type: ignore[attr-defined]
        if self.app is not None:
            assert self.adapter.user is not None
            self.app.link.to = ("127.0.0.1", self.adapter.user.address[1])  # type: ignore[attr-defined]
        self._tlog = TlogRecorder(tlog) if tlog is not None else None
        self.tlog_path = tlog
        self.corrections: list[dict[str, Any]] = []
        self.flight_stack: Any = self.adapter
        if self._tlog is not None:
            rec = self._tlog
            self.vehicle.link.log = rec
            if self.app is not None:
                self.app.link.log = lambda t, d, frame: rec(t, d + 2, frame)
            self.flight_stack = _RecordingStack(self.adapter, self.corrections)

    def before_cycle(self, t_us: int) -> None:
        """Let the application send, then wait until the adapter has taken everything."""
        if self.app is not None:
            self.app.step()
        a = self.adapter
        want_ap = self.vehicle.link.sent
        want_user = self.app.link.sent if self.app is not None else 0
        deadline = time.monotonic() + RECEIVE_TIMEOUT_S
        while a.frames_from_autopilot < want_ap or a.frames_from_user < want_user:
            if time.monotonic() > deadline:
                raise VehicleLockstepError(
                    f"t = {t_us * 1e-6:.2f} s: the daemon took {a.frames_from_autopilot} of "
                    f"{want_ap} vehicle frames and {a.frames_from_user} of {want_user} "
                    "application frames"
                )
            a.poll(t_us)

    def after_cycle(self) -> None:
        """Wait until the vehicle and the application have what the daemon sent them."""
        self.vehicle.receive(self.adapter.datagrams_to_autopilot)
        if self.app is not None:
            self.app.receive(self.adapter.datagrams_to_user)

    def close(self) -> None:
        """Close the vehicle's and the application's sockets (the daemon closes its own)."""
        self.vehicle.close()
        if self.app is not None:
            self.app.close()
        if self._tlog is not None and self.tlog_path is not None:
            self._tlog.close()
            side = self.tlog_path.with_suffix(".corrections.json")
            side.write_text(json.dumps(self.corrections, allow_nan=True) + "\n")
