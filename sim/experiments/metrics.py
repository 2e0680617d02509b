"""Metrics of one flight from the recorder's 100 Hz ground-truth series (pure functions).

Definitions (stated once, used by every table and document):

- **UAV error**: true position minus the nominal reference (the tracker without the mirrored
  offset), per axis x, y, z (m), and yaw minus reference yaw (rad), as the recorder has them.
- **Evaluation window**: from the first maneuver's start to ``AFTER_MANEUVER_S`` (3 s) after
  the motion end; RMS and peak |error| are over this window.
- **Motion end**: the later of the last maneuver's planned end and the last change of either
  servo's Goal Position register (the firmware may stretch a move to keep its jerk limit).
- **Settling time** ``settle_s``: time from the motion end until the 3-D UAV position error
  |p - p_ref| enters the band ``SETTLE_POS_M`` (2 cm) and stays inside it to the end of the
  flight; 0 when it never leaves the band after the motion end; ``None`` (not settled) when
  the last sample is outside. ``settle_yaw_s`` likewise for |yaw error| < 0.5 deg and
  ``settle_z_s`` for the altitude error |z - z_ref| < 1 cm.
- **End-effector error** ``ee``: distance between the end-effector's true world position and
  where it would be with the UAV exactly at its reference pose (reference position and yaw,
  level) and the same joint angles: ``|e_w - (p_ref + Rz(yaw_ref) R^T (e_w - p))|``, with
  ``R`` the UAV's true attitude. This is the part of the manipulation error the UAV causes.
- **Floor** ``quiet_*``: the same errors before any arm motion (from ``QUIET_FROM_S`` to the
  first maneuver): what sensor bias and noise alone leave, which no compensation removes;
  ``None`` when the first maneuver starts too early to measure it.
- **Total end-effector error** ``ee_total``: the same but against the end-effector the
  firmware commanded (the servos' goal angles) with the UAV at its reference pose: it adds
  the arm's own tracking error (servo speed, torque and compliance).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from uavarm.config import ArmParams
from uavarm.sim.physics.step import horn_to_joint_rad
from uavarm.sim.servos.xl320 import TICK_RAD

FloatArray = np.ndarray

SETTLE_POS_M = 0.02
SETTLE_YAW_RAD = math.radians(0.5)
SETTLE_Z_M = 0.01
# The floor is measured from here (after the first controller transients) to the first move,
# when that leaves at least QUIET_MIN_S.
QUIET_FROM_S = 0.3
QUIET_MIN_S = 0.5


def settling_time_s(
    t_s: FloatArray, error: FloatArray, from_s: float, threshold: float
) -> float | None:
    """Time after ``from_s`` until ``|error|`` enters ``threshold`` and stays there.

    Returns 0 when the error is inside the band at every sample from ``from_s`` on, and None
    when the last sample is outside (it did not settle within the data) or there is no sample
    at or after ``from_s``.
    """
    t = np.asarray(t_s, dtype=float)
    e = np.abs(np.asarray(error, dtype=float))
    after = t >= from_s - 1e-9
    if not after.any():
        return None
    t_a, e_a = t[after], e[after]
    outside = np.flatnonzero(~(e_a < threshold))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == e_a.size - 1:
        return None
    # Settled at the first sample inside after the last excursion.
    return float(t_a[last + 1] - from_s)


def rms(x: FloatArray) -> float:
    """Root mean square (NaN for no samples)."""
    a = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def peak(x: FloatArray) -> float:
    """Largest magnitude (NaN for no samples)."""
    a = np.asarray(x, dtype=float)
    return float(np.max(np.abs(a))) if a.size else math.nan


def _rotations(roll: FloatArray, pitch: FloatArray, yaw: FloatArray) -> FloatArray:
    """(n, 3, 3) body -> world rotations for ZYX Euler angles (sim/physics/rotation.py's)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    r = np.empty((roll.size, 3, 3))
    r[:, 0, 0] = cy * cp
    r[:, 0, 1] = cy * sp * sr - sy * cr
    r[:, 0, 2] = cy * sp * cr + sy * sr
    r[:, 1, 0] = sy * cp
    r[:, 1, 1] = sy * sp * sr + cy * cr
    r[:, 1, 2] = sy * sp * cr - cy * sr
    r[:, 2, 0] = -sp
    r[:, 2, 1] = cp * sr
    r[:, 2, 2] = cp * cr
    return r


def _col3(series: dict[str, FloatArray], names: tuple[str, str, str]) -> FloatArray:
    return np.column_stack([np.asarray(series[n], dtype=float) for n in names])


def _at_reference(series: dict[str, FloatArray], ee_b: FloatArray) -> FloatArray:
    """World position of body-frame points with the UAV at its reference pose (level)."""
    ref_p = _col3(series, ("ref_x_m", "ref_y_m", "ref_z_m"))
    zero = np.zeros_like(ref_p[:, 0])
    rz = _rotations(zero, zero, np.asarray(series["ref_yaw_rad"], dtype=float))
    out: FloatArray = ref_p + np.einsum("nij,nj->ni", rz, ee_b)
    return out


def ee_error_m(series: dict[str, FloatArray]) -> FloatArray:
    """End-effector error caused by the UAV (see the module docstring), per sample (m)."""
    p = _col3(series, ("x_m", "y_m", "z_m"))
    ee_w = _col3(series, ("ee_x_w_m", "ee_y_w_m", "ee_z_w_m"))
    r = _rotations(
        np.asarray(series["roll_rad"], dtype=float),
        np.asarray(series["pitch_rad"], dtype=float),
        np.asarray(series["yaw_rad"], dtype=float),
    )
    ee_b = np.einsum("nji,nj->ni", r, ee_w - p)  # R^T (e_w - p)
    err: FloatArray = np.linalg.norm(ee_w - _at_reference(series, ee_b), axis=1)
    return err


def goal_joint_angles_rad(
    series: dict[str, FloatArray], arm: ArmParams
) -> tuple[FloatArray, FloatArray]:
    """Joint angles of the servos' Goal Position registers (what the firmware commands)."""
    out = []
    for joint, col in ((arm.joint1, "servo1_goal_tick"), (arm.joint2, "servo2_goal_tick")):
        horn = np.asarray(series[col], dtype=float) * TICK_RAD
        # horn_to_joint_rad is affine: its value at 0 and its slope give the whole map.
        offset = horn_to_joint_rad(joint, 0.0)
        slope = horn_to_joint_rad(joint, 1.0) - offset
        out.append(offset + slope * horn)
    return out[0], out[1]


def ee_total_error_m(series: dict[str, FloatArray], arm: ArmParams) -> FloatArray:
    """End-effector error against the commanded end-effector with the UAV at reference (m)."""
    th1, th2 = goal_joint_angles_rad(series, arm)
    ee_b = np.column_stack(
        (
            arm.l2_m * np.cos(th1) * np.sin(th2),
            arm.l2_m * np.sin(th1) * np.sin(th2),
            -arm.l1_m + arm.l2_m * np.cos(th2),
        )
    )
    ee_w = _col3(series, ("ee_x_w_m", "ee_y_w_m", "ee_z_w_m"))
    err: FloatArray = np.linalg.norm(ee_w - _at_reference(series, ee_b), axis=1)
    return err


def motion_end_s(series: dict[str, FloatArray], planned_end_s: float) -> float:
    """Return the later of the planned end and the last change of a servo goal register."""
    t = np.asarray(series["t_s"], dtype=float)
    end = planned_end_s
    for col in ("servo1_goal_tick", "servo2_goal_tick"):
        g = np.asarray(series[col], dtype=float)
        changed = np.flatnonzero(np.diff(g) != 0.0)
        if changed.size:
            end = max(end, float(t[int(changed[-1]) + 1]))
    return end


@dataclass(frozen=True)
class RunMetrics:
    """What one flight measured (SI units; yaw in rad). See the module docstring."""

    rms_x_m: float
    rms_y_m: float
    rms_z_m: float
    rms_yaw_rad: float
    peak_x_m: float
    peak_y_m: float
    peak_z_m: float
    peak_yaw_rad: float
    rms_pos_m: float  # RMS of the 3-D position error
    ee_rms_m: float
    ee_peak_m: float
    ee_total_rms_m: float
    ee_total_peak_m: float
    settle_s: float | None
    settle_yaw_s: float | None
    settle_z_s: float | None
    window_start_s: float
    window_end_s: float
    motion_end_s: float
    planned_end_s: float  # the scenario's last maneuver end (motion_end_s - this: stretch)
    flight_end_s: float
    samples: int
    joint_speed_peak_rad_s: tuple[float, float]
    # Largest |commanded - true| joint angle (servo tracking: speed, torque, compliance).
    joint_lag_peak_rad: tuple[float, float]
    correction_tilt_peak_rad: float
    correction_yaw_peak_rad: float
    quiet_rms_pos_m: float | None = None
    quiet_rms_yaw_rad: float | None = None
    quiet_ee_rms_m: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (None stays None: JSON null)."""
        d = asdict(self)
        d["joint_speed_peak_rad_s"] = list(self.joint_speed_peak_rad_s)
        d["joint_lag_peak_rad"] = list(self.joint_lag_peak_rad)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunMetrics:
        """Inverse of :meth:`to_dict` (raises KeyError/TypeError on a malformed dict)."""
        names = {f.name for f in fields(cls)}
        values = {k: d[k] for k in names}
        for k in ("joint_speed_peak_rad_s", "joint_lag_peak_rad"):
            a, b = (float(v) for v in d[k])
            values[k] = (a, b)
        return cls(**values)


def run_metrics(
    series: dict[str, FloatArray],
    arm: ArmParams,
    start_s: float,
    planned_end_s: float,
    after_s: float,
) -> RunMetrics:
    """Compute a flight's metrics over ``[start_s, motion end + after_s]``.

    Raises
    ------
    ValueError
        When the series hold no sample inside the window.
    """
    t = np.asarray(series["t_s"], dtype=float)
    end_motion = motion_end_s(series, planned_end_s)
    w_end = min(end_motion + after_s, float(t[-1])) if t.size else end_motion + after_s
    mask = (t >= start_s - 1e-9) & (t <= w_end + 1e-9)
    if not mask.any():
        raise ValueError(f"no samples in the evaluation window [{start_s:g}, {w_end:g}] s")
    ex, ey, ez = (np.asarray(series[k], dtype=float) for k in ("err_x_m", "err_y_m", "err_z_m"))
    eyaw = np.asarray(series["err_yaw_rad"], dtype=float)
    epos = np.sqrt(ex * ex + ey * ey + ez * ez)
    ee = ee_error_m(series)
    ee_tot = ee_total_error_m(series, arm)
    tilt = np.hypot(series["corr_roll_rad"], series["corr_pitch_rad"])
    goal1, goal2 = goal_joint_angles_rad(series, arm)
    quiet = (t >= QUIET_FROM_S - 1e-9) & (t < start_s - 1e-9)
    has_quiet = start_s - QUIET_FROM_S >= QUIET_MIN_S and bool(quiet.any())
    return RunMetrics(
        rms_x_m=rms(ex[mask]),
        rms_y_m=rms(ey[mask]),
        rms_z_m=rms(ez[mask]),
        rms_yaw_rad=rms(eyaw[mask]),
        peak_x_m=peak(ex[mask]),
        peak_y_m=peak(ey[mask]),
        peak_z_m=peak(ez[mask]),
        peak_yaw_rad=peak(eyaw[mask]),
        rms_pos_m=rms(epos[mask]),
        ee_rms_m=rms(ee[mask]),
        ee_peak_m=peak(ee[mask]),
        ee_total_rms_m=rms(ee_tot[mask]),
        ee_total_peak_m=peak(ee_tot[mask]),
        settle_s=settling_time_s(t, epos, end_motion, SETTLE_POS_M),
        settle_yaw_s=settling_time_s(t, eyaw, end_motion, SETTLE_YAW_RAD),
        settle_z_s=settling_time_s(t, ez, end_motion, SETTLE_Z_M),
        window_start_s=float(start_s),
        window_end_s=float(w_end),
        motion_end_s=float(end_motion),
        planned_end_s=float(planned_end_s),
        flight_end_s=float(t[-1]),
        samples=int(mask.sum()),
        joint_speed_peak_rad_s=(peak(series["dtheta1_rad_s"]), peak(series["dtheta2_rad_s"])),
        joint_lag_peak_rad=(
            peak(goal1 - np.asarray(series["theta1_rad"], dtype=float)),
            peak(goal2 - np.asarray(series["theta2_rad"], dtype=float)),
        ),
        correction_tilt_peak_rad=peak(tilt),
        correction_yaw_peak_rad=peak(series["corr_yaw_rad"]),
        quiet_rms_pos_m=rms(epos[quiet]) if has_quiet else None,
        quiet_rms_yaw_rad=rms(eyaw[quiet]) if has_quiet else None,
        quiet_ee_rms_m=rms(ee[quiet]) if has_quiet else None,
    )


# Columns kept per run for figures (error traces), besides the metrics.
TRACE_COLUMNS = (
    "t_s", "err_x_m", "err_y_m", "err_z_m", "err_yaw_rad",
    "corr_roll_rad", "corr_pitch_rad", "corr_yaw_rad",
    "theta1_rad", "theta2_rad", "payload_kg", "mass_parameter_kg",
)  # fmt: skip


def traces(series: dict[str, FloatArray], arm: ArmParams) -> dict[str, FloatArray]:
    """Return the error traces a figure needs (float32 is plenty for plotting)."""
    out = {k: np.asarray(series[k], dtype=np.float32) for k in TRACE_COLUMNS}
    out["ee_err_m"] = ee_error_m(series).astype(np.float32)
    out["ee_total_err_m"] = ee_total_error_m(series, arm).astype(np.float32)
    return out
