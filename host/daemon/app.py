"""Putting a daemon together from its config: link, flight stack, step, log; and running it."""

from __future__ import annotations

import dataclasses
import json
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavarm.config import ConfigError, arm_params_from_table
from uavarm.exitcodes import EXIT_FAILED, EXIT_REFUSED, EXIT_USAGE
from uavarm.host.cycle import CorrectionStep
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.control import ControlServer, default_control_socket
from uavarm.host.daemon.loop import DaemonLoop, EventSink
from uavarm.host.daemon.plugin import build_step, describe_step
from uavarm.host.daemon.runner import monotonic_us, run_realtime, stop_on_signals
from uavarm.host.daemon.safety import mass_band_kg
from uavarm.host.daemon.sdnotify import SystemdNotifier
from uavarm.host.flightstack import FlightStackAdapter, FlightStackSpecError, open_flight_stack
from uavarm.host.link.ports import serial_opener
from uavarm.host.link.session import (
    Link,
    LinkConfig,
    LinkEvent,
    SchemaMismatchError,
    printable,
)
from uavarm.host.link.transport import TransportOpener
from uavarm.host.log.writer import FlightLogWriter, new_flight_dir
from uavarm.protocol.messages import SCHEMA_HASH


def link_config(config: DaemonConfig) -> LinkConfig:
    """Derive the link timing from the daemon config."""
    return LinkConfig(
        heartbeat_hz=config.heartbeat_hz,
        command_timeout_us=round(config.command_timeout_ms * 1000.0),
        command_retries=config.command_retries,
    )


def _config_json(config: DaemonConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out[f.name] = value.value if hasattr(value, "value") else value
    out["correction"] = dict(config.correction)
    out["arm"] = dict(config.arm)
    return json.loads(json.dumps(out, default=str))  # type: ignore[no-any-return]


def _mass_band(config: DaemonConfig, step: CorrectionStep) -> tuple[float, float] | None:
    """Return the mass band from the config, else from the masses the step was configured with."""
    band = config.mass_band_kg()
    if band is not None:
        return band
    masses = getattr(step, "configured_masses_kg", None)
    got = masses() if callable(masses) else None
    if isinstance(got, tuple) and len(got) == 3:
        return mass_band_kg(*(float(v) for v in got))
    return None


def print_event(ev: LinkEvent) -> None:
    """Event printer for the command line (stderr, one line each; journald keeps them)."""
    print(f"uavarm daemon: [{ev.kind}] {printable(ev.text)}", file=sys.stderr, flush=True)


def build_loop(
    config: DaemonConfig,
    *,
    opener: TransportOpener | None = None,
    flight_stack: FlightStackAdapter | None = None,
    step: CorrectionStep | None = None,
    log_dir: Path | None = None,
    on_event: EventSink | None = None,
    clock: Callable[[], int] = monotonic_us,
    write_log: bool = True,
) -> DaemonLoop:
    """Make the loop with a new flight log (pieces may be passed in, as the simulator does).

    Without ``step`` the configured factory makes it (the project's own by default, which
    reads and checks the model file whatever the method). ``flight_stack`` is required for
    the ``sim`` adapter: only the simulator can feed it.

    Raises
    ------
    ConfigError
        Unusable model file, flight stack or correction settings.
    """
    if config.model is not None and not Path(config.model).is_file():
        raise ConfigError(f"--model {config.model}: no such file")
    if step is not None:
        chosen_step = step
    else:
        arm = arm_params_from_table(dict(config.arm)) if config.arm else None
        chosen_step = build_step(config.correction, config.model, arm)
    try:
        stack = (
            flight_stack
            if flight_stack is not None
            else open_flight_stack(config.flight_stack, allow_remote=config.allow_remote)
        )
    except FlightStackSpecError as exc:
        raise ConfigError(f"--flight-stack {config.flight_stack}: {exc}") from exc
    link = Link(opener or serial_opener(config.port, config.baudrate), link_config(config))
    log = None
    if write_log:  # False only for simulated flights whose log nobody reads
        directory = log_dir if log_dir is not None else new_flight_dir(config.log_dir)
        log = FlightLogWriter(
            directory,
            meta={
                "program": "uavarm daemon",
                "host_schema_hash": f"0x{SCHEMA_HASH:08X}",
                "flight_stack": stack.name,
                "model": config.model,
                "config": _config_json(config),
            },
        )
    band = _mass_band(config, chosen_step)
    loop = DaemonLoop(link, stack, chosen_step, log, config, on_event, mass_band_kg=band)
    loop.event(clock(), "start", f"daemon started: port {config.port}, flight stack {stack.name}")
    for line in describe_step(chosen_step):
        loop.event(clock(), "start", line)
    return loop


def close_loop(loop: DaemonLoop, reason: str, clock: Callable[[], int] = monotonic_us) -> None:
    """Record the end, close the log, the flight stack and the link (once)."""
    if loop.closed:
        return
    loop.closed = True
    loop.event(clock(), "stop", f"daemon stopped: {reason}")
    if loop.log is not None:
        fw = loop.link.firmware
        loop.log.update_meta(
            firmware=dataclasses.asdict(fw) if fw is not None else None,
            link_stats=json.loads(json.dumps(dataclasses.asdict(loop.link.stats()), default=str)),
            loop_stats=dataclasses.asdict(loop.stats()),
        )
        loop.log.close(reason)
    loop.flight_stack.close()
    loop.link.close()


def run_daemon(config: DaemonConfig, stop: threading.Event | None = None) -> int:
    """Run until SIGINT/SIGTERM (or ``stop``); the exit code of ``uavarm daemon``."""
    control: ControlServer | None = None  # the control socket: a live one is a ConfigError
    try:
        control = ControlServer(config.control_socket or default_control_socket())
        loop = build_loop(config, on_event=print_event)
    except (ConfigError, OSError) as exc:
        if control is not None:
            control.close()
        print(f"uavarm daemon: {exc}", file=sys.stderr)
        # Bad settings are refused for good (2); an I/O failure may pass on a restart (1).
        return EXIT_USAGE if isinstance(exc, ConfigError) else EXIT_FAILED
    stop_event = stop or threading.Event()
    assert loop.log is not None
    print(f"uavarm daemon: logging to {loop.log.directory}", file=sys.stderr, flush=True)
    assert control is not None
    ctl = control  # (a name the closures below see as set)
    print(f"uavarm daemon: control socket {ctl.path}", file=sys.stderr, flush=True)
    notifier = SystemdNotifier.from_env()  # READY=1, WATCHDOG=1 while cycling, STOPPING=1

    def after_cycle(now_us: int) -> None:
        ctl.poll(loop, now_us)
        notifier.cycle(now_us, "running")

    def stopping() -> None:
        notifier.stopping("stopping: applying the stop policy")
        ctl.close()

    try:
        with stop_on_signals(stop_event):
            summary = run_realtime(loop, stop_event, after_cycle=after_cycle, stopping=stopping)
    except SchemaMismatchError as exc:
        stopping()
        close_loop(loop, "schema mismatch")
        print(f"uavarm daemon: refusing to operate: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    close_loop(loop, f"signal (stop policy: {summary.stop_outcome})")
    return 0
