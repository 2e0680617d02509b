"""The host daemon: the 100 Hz loop from firmware telemetry to flight-stack corrections.

What a cycle sees and answers (snapshot, correction) is the shared vocabulary of
:mod:`uavarm.host.cycle`; the correction step is made by the configured factory
(:mod:`.plugin`), the project's own by default.
"""

from uavarm.host.daemon.config import DaemonConfig, StopPolicy, load_daemon_config
from uavarm.host.daemon.loop import CycleResult, DaemonLoop, LoopStats
from uavarm.host.daemon.plugin import DEFAULT_FACTORY, build_step, load_step_factory
from uavarm.host.daemon.telemetry import TelemetryStore

__all__ = [
    "DEFAULT_FACTORY",
    "CycleResult",
    "DaemonConfig",
    "DaemonLoop",
    "LoopStats",
    "StopPolicy",
    "TelemetryStore",
    "build_step",
    "load_daemon_config",
    "load_step_factory",
]
