"""``uavarm daemon``: the host daemon (serial link, correction loop, flight-stack adapter).

Every option can also come from ``--config daemon.toml`` (see configs/daemon.example.toml);
options given on the command line win.
"""

from __future__ import annotations

import argparse
import sys

from uavarm.cliutil import (
    add_config_option,
    add_log_dir_option,
    add_model_option,
    add_port_option,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the daemon's options (defaults come from the config file, then built-ins)."""
    # The daemon's settings are text, as a config file holds them (value_type=str).
    add_config_option(
        parser, "the daemon's settings ([daemon], [link], [correction]...; "
        "configs/daemon.example.toml)", value_type=str,
    )  # fmt: skip
    add_port_option(parser, "the firmware link (default: the config file's, else auto)")
    add_model_option(parser, "the correction's disturbance model", value_type=str)
    parser.add_argument(
        "--flight-stack",
        dest="flight_stack",
        default=None,
        help="mavlink://CONNECTION?user=CONNECTION|hold=1[&key=FILE&sysid=N&...] for PX4 and "
        "ArduPilot (docs/flight-stack.md), or udp://HOST:PORT[?reply=HOST:PORT&peer=HOST:PORT"
        "&key=FILE] for a custom shim (sim: only inside uavarm sim)",
    )
    parser.add_argument(
        "--allow-remote",
        dest="allow_remote",
        action="store_const",
        const=True,
        default=None,
        help="let --flight-stack bind an address other than the loopback (see docs)",
    )
    add_log_dir_option(
        parser, "where they go (default: the config file's, else flight-logs)", value_type=str
    )
    parser.add_argument("--rate-hz", dest="rate_hz", type=float, default=None, help="loop rate")
    parser.add_argument(
        "--on-stop",
        dest="on_stop",
        choices=("hold", "torque_off", "none"),
        default=None,
        help="what the arm is told when the daemon stops",
    )
    parser.add_argument(
        "--print-config", action="store_true", help="print the resulting settings and exit"
    )


def run(args: argparse.Namespace) -> int:
    """Run the daemon until SIGINT or SIGTERM."""
    from uavarm.config import ConfigError
    from uavarm.host.daemon.app import run_daemon
    from uavarm.host.daemon.config import load_daemon_config, with_overrides

    try:
        config = with_overrides(
            load_daemon_config(args.config),
            port=args.port,
            model=args.model,
            flight_stack=args.flight_stack,
            log_dir=args.log_dir,
            rate_hz=args.rate_hz,
            on_stop=args.on_stop,
            allow_remote=args.allow_remote,
        )
    except ConfigError as exc:
        print(f"uavarm daemon: {exc}", file=sys.stderr)
        return 2
    if args.print_config:
        from uavarm.cliutil import toml_text
        from uavarm.host.daemon.config import config_to_tables

        sys.stdout.write(toml_text(config_to_tables(config)))
        return 0
    from uavarm.cliutil import check_output_dir

    # Checked before the link opens: a log that cannot be written is a usage error (2),
    # not a failure after start-up.
    check_output_dir(config.log_dir, "--log-dir")
    return run_daemon(config)
