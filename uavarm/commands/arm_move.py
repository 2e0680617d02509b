"""``uavarm arm move|stop|torque|clear-faults|status``: the arm through a running daemon.

The daemon holds the only serial link to the firmware; these actions send one request to
its control socket (:mod:`uavarm.host.daemon.control`) and print the answer: the firmware's
ACK (exit 0), its NACK with the reason, a timeout, a link that is down, or no daemon at all
(exit 1). ``--daemon SOCKET`` names the socket; by default the daemon's default path for this
environment is used, else the systemd unit's ``/run/uavarm/control.sock``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from uavarm.cliutil import add_json

MOVE_ACTIONS = ("move", "stop", "torque", "clear-faults", "status")
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def _daemon_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--daemon",
        metavar="SOCKET",
        default=None,
        help="the daemon's control socket (default: $RUNTIME_DIRECTORY/control.sock, "
        "$XDG_RUNTIME_DIR/uavarm/control.sock or /tmp/uavarm-$UID/control.sock, "
        "else /run/uavarm/control.sock)",
    )
    parser.add_argument(
        "--timeout",
        metavar="S",
        type=float,
        default=10.0,
        help="how long to wait for the daemon's answer, s (default 10)",
    )
    add_json(parser, "the daemon's reply", suppress=True)


def add_move_arguments(subparsers: Any) -> None:
    """Add ``move``, ``stop``, ``torque``, ``clear-faults`` and ``status`` to ``arm``.

    Parameters
    ----------
    subparsers
        The ``arm`` parser's sub-parser action (``add_subparsers()``'s result).
    """
    mv = subparsers.add_parser("move", help="move the arm through the running daemon")
    target = mv.add_mutually_exclusive_group(required=True)
    target.add_argument(
        "--joints",
        nargs=2,
        type=float,
        metavar=("J1", "J2"),
        help="target joint angles, rad (deg with --deg); joint 2 hangs down at pi",
    )
    target.add_argument(
        "--point",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        help="target end-effector point in frame M (as `uavarm arm ik`), m",
    )
    mv.add_argument("--deg", action="store_true", help="--joints and --speed in degrees")
    mv.add_argument("--duration", type=float, default=0.0, metavar="S", help="time for the move, s")
    mv.add_argument(
        "--speed",
        type=float,
        default=0.0,
        metavar="RAD_S",
        help="joint speed limit, rad/s (deg/s with --deg); 0: the joint limits",
    )
    mv.add_argument(
        "--branch",
        choices=("nearest", "primary", "secondary"),
        default="nearest",
        help="inverse-kinematics branch for --point (default nearest)",
    )
    _daemon_option(mv)
    st = subparsers.add_parser("stop", help="stop the arm's motion and hold (through the daemon)")
    st.add_argument("--freeze", action="store_true", help="hold where it is now instead of braking")
    _daemon_option(st)
    tq = subparsers.add_parser("torque", help="servo torque on or off (through the daemon)")
    tq.add_argument("state", choices=("on", "off"), help="on: hold the measured position")
    _daemon_option(tq)
    cf = subparsers.add_parser(
        "clear-faults", help="clear latched faults whose cause has gone (through the daemon)"
    )
    cf.add_argument(
        "faults", nargs="*", metavar="FAULT", help="fault names (default: all), e.g. TRACKING_ERROR"
    )
    _daemon_option(cf)
    ss = subparsers.add_parser(
        "status", help="link, firmware mode and faults, joints, last correction"
    )
    _daemon_option(ss)


def _request(args: argparse.Namespace) -> dict[str, Any] | str:
    """Build the request from the arguments, or return what is wrong with them."""
    action = args.arm_command
    if action == "status":
        return {"op": "status"}
    if action == "stop":
        return {"op": "stop", "kind": "freeze" if args.freeze else "decelerate"}
    if action == "torque":
        return {"op": "torque", "enable": args.state == "on"}
    if action == "clear-faults":
        return {"op": "clear_faults", "faults": [f.upper() for f in args.faults] or "all"}
    numbers = [args.duration, args.speed, *(args.joints or args.point)]
    if not all(math.isfinite(v) for v in numbers):
        return "values must be finite numbers"
    if args.duration < 0.0 or args.speed < 0.0:
        return "--duration and --speed must be >= 0"
    speed = math.radians(args.speed) if args.deg else args.speed
    timing = {"duration_s": args.duration, "max_speed_rad_s": speed}
    if args.joints is not None:
        joints = [math.radians(v) if args.deg else v for v in args.joints]
        return {"op": "move_joints", "joint_angle_rad": joints, **timing}
    if args.deg:
        return "--deg applies to --joints and --speed, not to --point (metres)"
    return {"op": "move_point", "point_m_m": list(args.point), "ik_branch": args.branch, **timing}


def _fmt(values: Any, digits: int = 4) -> str:
    if not isinstance(values, list):
        return "-"
    return " ".join(f"{v:.{digits}f}" if isinstance(v, int | float) else "-" for v in values)


def _print_status(reply: dict[str, Any]) -> None:
    link = reply.get("link") or {}
    print(f"link        {link.get('state')} on {link.get('port') or '-'}")
    if link.get("firmware"):
        print(f"            {link['firmware']}")
    fw = reply.get("firmware")
    if fw:
        torque = "on" if fw.get("torque_on") else "off"
        print(f"mode        {fw.get('mode')}, torque {torque}, up {fw.get('uptime_s')} s")
        print(f"faults      active: {', '.join(fw.get('faults_active') or []) or 'none'}; "
              f"latched: {', '.join(fw.get('faults_latched') or []) or 'none'}")  # fmt: skip
    else:
        print("mode        (no STATUS from the firmware yet)")
    j = reply.get("joints")
    if j:
        print(f"joints      measured {_fmt(j.get('measured_angle_rad'))} rad, "
              f"planned {_fmt(j.get('planned_angle_rad'))} rad")  # fmt: skip
    c = reply.get("correction")
    if c:
        angles = _fmt([c.get("roll_rad"), c.get("pitch_rad"), c.get("yaw_rad")], 5)
        flags = ",".join(c.get("flags") or []) or "none"
        print(f"correction  {c.get('method')} {c.get('status')}: roll pitch yaw {angles} rad, "
              f"flags {flags}")  # fmt: skip


def run_move(args: argparse.Namespace) -> int:
    """Run ``arm move|stop|torque|status``; returns the exit code."""
    from uavarm.host.daemon.control_client import (
        ControlClientError,
        control_request,
        find_control_socket,
    )

    request = _request(args)
    if isinstance(request, str):
        print(f"uavarm arm {args.arm_command}: {request}", file=sys.stderr)
        return EXIT_BAD_INPUT
    path = args.daemon if args.daemon is not None else find_control_socket()
    try:
        reply = control_request(request, path, args.timeout)
    except ControlClientError as exc:
        print(f"uavarm arm {args.arm_command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if getattr(args, "json", False):
        print(json.dumps(reply))
    ok = reply.get("ok") is True
    if not ok:
        why = reply.get("error") or reply.get("outcome") or "refused"
        print(f"uavarm arm {args.arm_command}: {why}", file=sys.stderr)
        return EXIT_FAILED
    if not getattr(args, "json", False):
        if args.arm_command == "status":
            _print_status(reply)
        else:
            print(
                f"{reply.get('command')} acknowledged by the firmware "
                f"({reply.get('rtt_ms', 0.0):.1f} ms, {reply.get('attempts')} send(s))"
            )
    return EXIT_OK
