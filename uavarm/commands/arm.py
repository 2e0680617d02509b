"""``uavarm arm fk|ik|wrench``: the arm's kinematics and wrench, with the firmware's numbers.

``move``, ``stop``, ``torque``, ``clear-faults`` and ``status`` talk to a running daemon over
its control socket (:mod:`uavarm.commands.arm_move`).

The computations come from :mod:`uavarm.host.arm`, the Python mirror that shares its test
vectors with the firmware. Arm parameters come from ``--config FILE.toml`` (its ``[arm]``
table) or the defaults. ``--json`` prints one JSON object; errors go to stderr (and, with
``--json``, as ``{"error": ..., "status": ...}`` on stdout) with a non-zero exit code.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from uavarm.cliutil import add_config_option, add_json, add_verbosity
from uavarm.commands.arm_move import MOVE_ACTIONS, add_move_arguments, run_move
from uavarm.config import ArmParams, ConfigError, load_arm_params
from uavarm.host.arm import (
    IkError,
    JointState,
    arm_inertia_b,
    arm_wrench,
    combine_with_uav,
    forward_kinematics_m,
    inverse_kinematics_m,
    thesis_wrench,
)
from uavarm.protocol.messages import PARAMS_BY_NAME

#: Assumed UAV when none is given (a 2.5 kg hexacopter class); pass yours.
DEFAULT_UAV_MASS_KG = PARAMS_BY_NAME["uav_mass_kg"].default  # the firmware's, 2.5 kg
DEFAULT_UAV_INERTIA_KGM2 = (0.03, 0.035, 0.05)

EXIT_UNREACHABLE = 1
EXIT_BAD_INPUT = 2


def _common(parser: argparse.ArgumentParser, suppress: bool) -> None:
    # Accepted before and after the action; SUPPRESS keeps the outer value when the inner
    # parser does not see the option.
    if suppress:  # the outer parser has -v/-q from uavarm.cli
        add_verbosity(parser, suppress=True)
    add_config_option(parser, "its [arm] table (defaults when omitted)", suppress=suppress)
    add_json(parser, suppress=suppress)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``arm`` actions and their options."""
    _common(parser, suppress=False)
    sub = parser.add_subparsers(dest="arm_command", metavar="ACTION", required=True)
    fk = sub.add_parser("fk", help="forward kinematics: joint angles -> end-effector in M")
    fk.add_argument(
        "--theta",
        nargs=2,
        type=float,
        required=True,
        metavar=("T1", "T2"),
        help="joint angles, rad (any values)",
    )
    _common(fk, suppress=True)
    ik = sub.add_parser("ik", help="inverse kinematics: end-effector in M -> both branches")
    ik.add_argument(
        "--point",
        nargs=3,
        type=float,
        required=True,
        metavar=("X", "Y", "Z"),
        help="end-effector position in frame M, m",
    )
    ik.add_argument(
        "--tolerance-m",
        type=float,
        default=1.0e-3,
        help="allowed distance off the work envelope, m (default 0.001)",
    )
    ik.add_argument(
        "--theta1-hint",
        type=float,
        default=0.0,
        metavar="RAD",
        help="current joint-1 angle, kept for targets on the axis (default 0)",
    )
    _common(ik, suppress=True)
    wr = sub.add_parser("wrench", help="force and torque the arm exerts on the UAV")
    wr.add_argument(
        "--theta",
        nargs=2,
        type=float,
        required=True,
        metavar=("T1", "T2"),
        help="joint angles, rad",
    )
    wr.add_argument(
        "--dtheta",
        nargs=2,
        type=float,
        default=[0.0, 0.0],
        metavar=("W1", "W2"),
        help="joint rates, rad/s (default 0 0)",
    )
    wr.add_argument(
        "--ddtheta",
        nargs=2,
        type=float,
        default=[0.0, 0.0],
        metavar=("A1", "A2"),
        help="joint accelerations, rad/s^2 (default 0 0)",
    )
    wr.add_argument(
        "--variant",
        choices=("exact", "thesis"),
        default="exact",
        help="exact Newton-Euler (default) or the thesis's Tables 1-2, eqs. 10-15",
    )
    wr.add_argument(
        "--uav-mass-kg",
        type=float,
        default=DEFAULT_UAV_MASS_KG,
        help=f"UAV mass for r_c and the combined inertia (default {DEFAULT_UAV_MASS_KG})",
    )
    wr.add_argument(
        "--uav-inertia-kgm2",
        type=float,
        nargs=3,
        default=None,
        metavar=("JXX", "JYY", "JZZ"),
        help="UAV principal inertia about its centre of mass (default "
        + " ".join(f"{v:g}" for v in DEFAULT_UAV_INERTIA_KGM2)
        + ")",
    )
    _common(wr, suppress=True)
    add_move_arguments(sub)  # move, stop, torque, status: through the running daemon


def _fail(args: argparse.Namespace, status: str, message: str, code: int) -> int:
    print(f"uavarm arm: {message}", file=sys.stderr)
    if getattr(args, "json", False):
        print(json.dumps({"error": message, "status": status}))
    return code


def _finite(*groups: list[float]) -> bool:
    return all(math.isfinite(v) for g in groups for v in g)


def _vec(values: Any) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


def _print_table(title: str, rows: list[tuple[str, str]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for name, value in rows:
        table.add_row(name, value)
    Console().print(table)


def _fmt(values: list[float]) -> str:
    return "  ".join(f"{v:+.6f}" for v in values)


def _fk(args: argparse.Namespace, arm: ArmParams) -> int:
    theta = [float(v) for v in args.theta]
    if not _finite(theta):
        return _fail(args, "not_finite", "--theta must be finite numbers", EXIT_BAD_INPUT)
    point = _vec(forward_kinematics_m(arm, (theta[0], theta[1])))
    if args.json:
        print(json.dumps({"point_m": point}))
    else:
        _print_table("forward kinematics (frame M)", [("point_m  x y z", _fmt(point))])
    return 0


def _ik(args: argparse.Namespace, arm: ArmParams) -> int:
    point = [float(v) for v in args.point]
    if not (math.isfinite(args.tolerance_m) and args.tolerance_m >= 0.0):
        return _fail(args, "bad_tolerance", "--tolerance-m must be >= 0", EXIT_BAD_INPUT)
    try:
        result = inverse_kinematics_m(arm, point, args.tolerance_m, args.theta1_hint)
    except IkError as exc:
        code = EXIT_BAD_INPUT if exc.status == "not_finite" else EXIT_UNREACHABLE
        return _fail(args, exc.status, f"unreachable target: {exc}", code)
    sols: list[dict[str, Any]] = [
        {"theta_rad": [s.theta_rad[0], s.theta_rad[1]], "within_limits": s.within_limits}
        for s in result.solutions
    ]
    if args.json:
        print(json.dumps({"solutions": sols}))
    else:
        rows = [
            (
                f"branch {i + 1} theta_rad",
                _fmt(s["theta_rad"]) + ("" if s["within_limits"] else "  (outside limits)"),
            )
            for i, s in enumerate(sols)
        ]
        if result.singular:
            rows.append(("note", "on the axis: theta1 is free, kept at the hint"))
        _print_table("inverse kinematics (both branches)", rows)
    return 0


def _wrench(args: argparse.Namespace, arm: ArmParams) -> int:
    theta, dtheta, ddtheta = (list(map(float, v)) for v in (args.theta, args.dtheta, args.ddtheta))
    inertia_diag = list(args.uav_inertia_kgm2 or DEFAULT_UAV_INERTIA_KGM2)
    if not _finite(theta, dtheta, ddtheta, inertia_diag, [args.uav_mass_kg]):
        return _fail(
            args, "not_finite", "joint state and UAV values must be finite", EXIT_BAD_INPUT
        )
    if args.uav_mass_kg <= 0.0 or min(inertia_diag) < 0.0:
        return _fail(
            args, "bad_uav", "--uav-mass-kg must be > 0 and the inertia >= 0", EXIT_BAD_INPUT
        )
    state = JointState((theta[0], theta[1]), (dtheta[0], dtheta[1]), (ddtheta[0], ddtheta[1]))
    exact = arm_wrench(arm, state)
    combined = combine_with_uav(arm, theta[0], theta[1], args.uav_mass_kg, np.diag(inertia_diag))
    out: dict[str, Any] = {"variant": args.variant}
    if args.variant == "exact":
        out.update(
            force_b_n=_vec(exact.force_b_n),
            torque_b_nm=_vec(exact.torque_b_nm),
            torque_about="b_origin",
        )
    else:
        th = thesis_wrench(arm, state, args.uav_mass_kg)
        out.update(
            force_b_n=_vec(th.force_b_n),
            torque_b_nm=_vec(th.torque_c_nm),
            torque_about="combined_com",
        )
    out.update(
        com_b_m=_vec(exact.com_b_m),
        arm_mass_kg=exact.mass_kg,
        inertia_b_kgm2=np.asarray(arm_inertia_b(arm, theta[0], theta[1])).tolist(),
        uav_mass_kg=args.uav_mass_kg,
        combined_com_b_m=_vec(combined.com_b_m),
        combined_inertia_c_kgm2=np.asarray(combined.inertia_c_kgm2).tolist(),
    )
    if args.json:
        print(json.dumps(out))
        return 0
    about = "B origin" if args.variant == "exact" else "r_c (thesis eq. 15)"
    rows = [
        ("force_b_n  x y z", _fmt(out["force_b_n"])),
        (f"torque_b_nm about {about}", _fmt(out["torque_b_nm"])),
        ("com_b_m (arm)", _fmt(out["com_b_m"])),
        ("arm mass, kg", f"{exact.mass_kg:.4f}"),
    ]
    rows += [(f"inertia_b_kgm2 row {i + 1}", _fmt(r)) for i, r in enumerate(out["inertia_b_kgm2"])]
    rows.append((f"combined_com_b_m (UAV {args.uav_mass_kg:g} kg)", _fmt(out["combined_com_b_m"])))
    rows += [
        (f"combined_inertia_c row {i + 1}", _fmt(r))
        for i, r in enumerate(out["combined_inertia_c_kgm2"])
    ]
    _print_table(f"arm wrench on the UAV ({args.variant})", rows)
    return 0


def run(args: argparse.Namespace) -> int:
    """Run one ``arm`` action; returns the exit code."""
    if args.arm_command in MOVE_ACTIONS:
        return run_move(args)
    try:
        arm = load_arm_params(args.config)
    except ConfigError as exc:
        return _fail(args, "bad_config", str(exc), EXIT_BAD_INPUT)
    actions = {"fk": _fk, "ik": _ik, "wrench": _wrench}
    return actions[args.arm_command](args, arm)
