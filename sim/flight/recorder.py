"""100 Hz log of every signal of a flight, and the error summary computed from it."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from uavarm.sim.physics.rotation import wrap_pi
from uavarm.sim.servos import control_table as ct

if TYPE_CHECKING:  # world.py does not import this module; keep it that way at run time
    from uavarm.sim.flight.world import World

COLUMNS = (
    "t_s",
    "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps",
    "roll_rad", "pitch_rad", "yaw_rad",
    "ref_x_m", "ref_y_m", "ref_z_m", "ref_yaw_rad",
    "err_x_m", "err_y_m", "err_z_m", "err_yaw_rad",
    "est_x_m", "est_y_m", "est_z_m", "est_roll_rad", "est_pitch_rad", "est_yaw_rad",
    "cmd_roll_rad", "cmd_pitch_rad", "cmd_yaw_rad", "cmd_thrust_n",
    "corr_roll_rad", "corr_pitch_rad", "corr_yaw_rad", "corr_thrust_n",
    "att_roll_rad", "att_pitch_rad", "att_yaw_rad",
    "torque_cmd_x_nm", "torque_cmd_y_nm", "torque_cmd_z_nm",
    "theta1_rad", "theta2_rad", "dtheta1_rad_s", "dtheta2_rad_s",
    "servo1_position_tick", "servo2_position_tick", "servo1_goal_tick", "servo2_goal_tick",
    "servo1_load_raw", "servo2_load_raw", "joint1_torque_nm", "joint2_torque_nm",
    "wrench_fx_b_n", "wrench_fy_b_n", "wrench_fz_b_n",
    "wrench_mx_b_nm", "wrench_my_b_nm", "wrench_mz_b_nm",
    "ee_x_w_m", "ee_y_w_m", "ee_z_w_m",
    "payload_kg", "mass_parameter_kg",
)  # fmt: skip


@dataclass(frozen=True)
class AxisError:
    """RMS and peak |error| of one axis."""

    rms: float
    peak: float


@dataclass(frozen=True)
class ErrorSummary:
    """UAV position (m) and yaw (rad) error against the nominal reference."""

    x_m: AxisError
    y_m: AxisError
    z_m: AxisError
    yaw_rad: AxisError
    from_s: float
    samples: int

    def as_dict(self) -> dict[str, float | int]:
        """Flat JSON-friendly form (yaw also in degrees)."""
        out: dict[str, float | int] = {"from_s": self.from_s, "samples": self.samples}
        for axis in ("x_m", "y_m", "z_m", "yaw_rad"):
            e: AxisError = getattr(self, axis)
            out[f"rms_{axis}"] = e.rms
            out[f"peak_{axis}"] = e.peak
        out["rms_yaw_deg"] = math.degrees(self.yaw_rad.rms)
        out["peak_yaw_deg"] = math.degrees(self.yaw_rad.peak)
        return out


class Recorder:
    """Appends one row per control cycle (call it from a ``World.on_control`` hook)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []

    def __call__(self, world: World) -> None:
        """Record the world's state now."""
        s = world.true_state()
        ref = world.reference()
        est = world.latest_estimate
        cmd = world.latest_command
        corr = world.adder.correction
        att = world.latest_corrected
        tq = world.torque_cmd_b
        wr = world.true_wrench()
        ee = world.end_effector_w_m()
        s1, s2 = world.servos
        t1, t2 = s1.table, s2.table
        p = s.pos_w_m
        self.rows.append(
            (
                s.t_s,
                p[0], p[1], p[2], s.vel_w_mps[0], s.vel_w_mps[1], s.vel_w_mps[2],
                s.roll_rad, s.pitch_rad, s.yaw_rad,
                ref.pos_w_m[0], ref.pos_w_m[1], ref.pos_w_m[2], ref.yaw_rad,
                p[0] - ref.pos_w_m[0], p[1] - ref.pos_w_m[1], p[2] - ref.pos_w_m[2],
                wrap_pi(s.yaw_rad - ref.yaw_rad),
                est.pos_w_m[0], est.pos_w_m[1], est.pos_w_m[2],
                est.roll_rad, est.pitch_rad, est.yaw_rad,
                cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad, cmd.thrust_n,
                corr.roll_rad, corr.pitch_rad, corr.yaw_rad, corr.thrust_n,
                att.roll_rad, att.pitch_rad, att.yaw_rad,
                tq[0], tq[1], tq[2],
                s.theta1_rad, s.theta2_rad, s.dtheta1_rad_s, s.dtheta2_rad_s,
                float(t1.get(ct.ADDR_PRESENT_POSITION)), float(t2.get(ct.ADDR_PRESENT_POSITION)),
                float(t1.get(ct.ADDR_GOAL_POSITION)), float(t2.get(ct.ADDR_GOAL_POSITION)),
                float(t1.get(ct.ADDR_PRESENT_LOAD)), float(t2.get(ct.ADDR_PRESENT_LOAD)),
                wr.joint_torque_nm[0], wr.joint_torque_nm[1],
                wr.force_b_n[0], wr.force_b_n[1], wr.force_b_n[2],
                wr.torque_b_nm[0], wr.torque_b_nm[1], wr.torque_b_nm[2],
                ee[0], ee[1], ee[2],
                s.payload_kg, world.mass_parameter_kg,
            )
        )  # fmt: skip

    def series(self) -> dict[str, np.ndarray]:
        """Column name -> array."""
        data = np.asarray(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        return {name: data[:, i].copy() for i, name in enumerate(COLUMNS)}


def summarize(series: dict[str, np.ndarray], from_s: float = 0.0) -> ErrorSummary:
    """RMS and peak errors of x, y, z and yaw from ``from_s`` on."""
    mask = series["t_s"] >= from_s - 1e-9
    n = int(mask.sum())

    def axis(name: str) -> AxisError:
        e = series[name][mask]
        if e.size == 0:
            return AxisError(float("nan"), float("nan"))
        return AxisError(float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))))

    return ErrorSummary(
        axis("err_x_m"), axis("err_y_m"), axis("err_z_m"), axis("err_yaw_rad"), from_s, n
    )


def write_csv(path: Path, series: dict[str, np.ndarray]) -> None:
    """Write the series as CSV (one row per control cycle, header = column names)."""
    names = list(series)
    data = np.column_stack([series[k] for k in names]) if names else np.empty((0, 0))
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data:
            w.writerow([repr(float(v)) for v in row])
