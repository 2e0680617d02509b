"""Flight-stack adapters: ``sim`` (in-process), ``udp`` (datagrams), ``mavlink`` (PX4, ArduPilot).

The setpoint, state and flag types that cross the seam are the shared vocabulary of
:mod:`uavarm.host.cycle`; this package holds the adapters and what they publish.
"""

from __future__ import annotations

from uavarm.host.flightstack.adapter import AdapterStats, FlightStackAdapter
from uavarm.host.flightstack.sim import SimFlightStack
from uavarm.host.flightstack.types import CorrectionOutput, FlightStackInput, apply_correction
from uavarm.host.flightstack.udp import FlightStackSpecError, UdpFlightStack, parse_udp_spec


def open_flight_stack(
    spec: str, sim: SimFlightStack | None = None, allow_remote: bool = False
) -> FlightStackAdapter:
    """Open the adapter named by a ``--flight-stack`` value: ``sim``, ``udp://`` or ``mavlink://``.

    ``sim`` is the simulator's in-process object, which it passes in; without one nothing
    would ever feed the adapter, so ``sim`` alone is refused. ``allow_remote`` lets the UDP
    adapter bind an address other than the loopback.

    Raises
    ------
    FlightStackSpecError
        For an unknown value, ``sim`` without the simulator's object, or a UDP address or
        key the adapter refuses.
    """
    if spec == "sim":
        if sim is None:
            raise FlightStackSpecError(
                "'sim' is the simulator's in-process flight stack (uavarm sim hosts the daemon "
                "itself); on a UAV use mavlink://CONNECTION?... or udp://HOST:PORT"
            )
        return sim
    if spec.startswith("udp://"):
        return UdpFlightStack(parse_udp_spec(spec), allow_remote=allow_remote)
    if spec.startswith("mavlink://"):
        from uavarm.host.flightstack.mavlink import open_mavlink
        from uavarm.host.flightstack.mavlink_link import LinkError
        from uavarm.host.flightstack.mavlink_spec import MavlinkSpecError

        try:
            return open_mavlink(spec, allow_remote=allow_remote)
        except (MavlinkSpecError, LinkError) as exc:
            raise FlightStackSpecError(str(exc)) from None
    raise FlightStackSpecError(
        f"unknown flight stack {spec!r}: expected mavlink://CONNECTION?... (PX4, ArduPilot) "
        "or udp://HOST:PORT"
    )


__all__ = [
    "AdapterStats",
    "CorrectionOutput",
    "FlightStackAdapter",
    "FlightStackInput",
    "FlightStackSpecError",
    "SimFlightStack",
    "UdpFlightStack",
    "apply_correction",
    "open_flight_stack",
    "parse_udp_spec",
]
