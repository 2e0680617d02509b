"""A real PX4 log next to the px4 profile: attitude setpoint, attitude, rate setpoint.

:func:`read_px4_log` reads a ULog with pyulog: ``vehicle_attitude`` (the EKF's attitude,
quaternion NED/FRD), ``vehicle_attitude_setpoint`` (``q_d``, thrust), ``vehicle_rates_setpoint``
(FRD body rates) and ``vehicle_status`` (arming), and converts everything to the project's
frames (world ENU, body FLU: ``R_enu_flu = T R_ned_frd T_b`` with ``T`` swapping x and y and
flipping z, ``T_b = diag(1, -1, -1)``; so roll stays, pitch and the body y and z rates change
sign, yaw becomes 90 deg minus the NED yaw).

:func:`tracking` measures how an attitude follows its setpoint on one axis: the lag that
maximizes the cross-correlation of the two (means removed), the RMS error, and the RMS error
with the setpoint shifted by that lag. :func:`flying_mask` keeps the samples in flight (armed,
thrust above a threshold): only there is tracking measured.

:func:`angle_law_check` puts the logged attitude and setpoint through the px4 profile's angle
loop (``sim/control/px4.py``, with the log's own MC_ROLL_P, MC_PITCH_P, MC_YAW_P) and compares
its rate setpoint with the one PX4 logged: the slope of the logged rate setpoint against the
attitude error, and the model's RMS difference.

:func:`simulated_tracking` flies the px4 profile in the simulator with the position loop
replaced by a played-back attitude setpoint (:class:`SetpointPlayback`) and measures the same.

``python -m uavarm.sim.experiments.px4log LOG.ulg`` prints the comparison as Markdown.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.sim.control.px4 import Px4FlightController
from uavarm.sim.control.types import AttitudeCommand, Reference, Vec3
from uavarm.sim.scenario.params import Px4Params, UavParams

FloatArray = np.ndarray
RESAMPLE_HZ = 100.0
MAX_LAG_S = 0.5
ARMED = 2  # vehicle_status.arming_state: ARMING_STATE_ARMED


@dataclass(frozen=True)
class Px4Log:
    """The attitude signals of a PX4 log, in ENU / FLU, on their own time bases (s)."""

    t_att_s: FloatArray
    attitude_rad: FloatArray  # (n, 3) roll, pitch, yaw
    t_sp_s: FloatArray
    setpoint_rad: FloatArray  # (m, 3)
    thrust: FloatArray  # (m,) normalized collective thrust setpoint
    t_rate_s: FloatArray
    rate_sp_rad_s: FloatArray  # (k, 3) body FLU
    t_status_s: FloatArray
    arming_state: FloatArray
    params: dict[str, float]
    motor_output: FloatArray  # actuator_outputs output[0] (empty when not logged)

    @property
    def armed_fraction(self) -> float:
        """Share of the status samples that say armed."""
        if self.arming_state.size == 0:
            return math.nan
        return float(np.mean(self.arming_state == ARMED))


def ned_frd_quat_to_enu_flu_euler(q: FloatArray) -> FloatArray:
    """Return ZYX Euler angles in ENU / FLU of (n, 4) NED / FRD quaternions (w first)."""
    w, x, y, z = (q[:, i] for i in range(4))
    r = np.empty((q.shape[0], 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    t = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    tb = np.diag([1.0, -1.0, -1.0])
    e = t @ r @ tb
    roll = np.arctan2(e[:, 2, 1], e[:, 2, 2])
    pitch = np.arcsin(np.clip(-e[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(e[:, 1, 0], e[:, 0, 0])
    out: FloatArray = np.column_stack([roll, pitch, yaw])
    return out


def read_px4_log(path: str | Path) -> Px4Log:
    """Read the attitude topics of a ULog (raises ValueError when one is missing)."""
    from pyulog import ULog

    topics = ("vehicle_attitude", "vehicle_attitude_setpoint", "vehicle_rates_setpoint")
    ulog = ULog(str(path), [*topics, "vehicle_status", "actuator_outputs"])
    data = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    missing = [t for t in topics if t not in data]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} in the log")
    att, sp, rs = (data[t] for t in topics)
    t0 = float(min(att["timestamp"][0], sp["timestamp"][0], rs["timestamp"][0]))

    def secs(d: dict[str, Any]) -> FloatArray:
        out: FloatArray = (np.asarray(d["timestamp"], dtype=float) - t0) * 1e-6
        return out

    q = np.column_stack([att[f"q[{i}]"] for i in range(4)]).astype(float)
    qd = np.column_stack([sp[f"q_d[{i}]"] for i in range(4)]).astype(float)
    thrust = sp["thrust"] if "thrust" in sp else -np.asarray(sp["thrust_body[2]"])
    rate = np.column_stack([rs["roll"], -np.asarray(rs["pitch"]), -np.asarray(rs["yaw"])])
    status = data.get("vehicle_status", {"timestamp": np.array([]), "arming_state": np.array([])})
    outputs = data.get("actuator_outputs", {})
    params = {k: float(v) for k, v in ulog.initial_parameters.items()}
    return Px4Log(
        secs(att), ned_frd_quat_to_enu_flu_euler(q), secs(sp), ned_frd_quat_to_enu_flu_euler(qd),
        np.asarray(thrust, dtype=float), secs(rs), rate.astype(float),
        secs(status) if status["timestamp"].size else np.array([]),
        np.asarray(status["arming_state"], dtype=float),
        params, np.asarray(outputs.get("output[0]", []), dtype=float),
    )  # fmt: skip


@dataclass(frozen=True)
class Tracking:
    """How one axis follows its setpoint."""

    lag_s: float  # the cross-correlation's best lag (attitude behind setpoint)
    rms_error_rad: float
    rms_error_lagged_rad: float  # with the setpoint delayed by lag_s
    setpoint_rms_rad: float  # the setpoint's motion (RMS about its mean)
    samples: int


def resample(t_s: FloatArray, values: FloatArray, grid_s: FloatArray) -> FloatArray:
    """Linear interpolation of ``values`` (n or (n, k)) onto ``grid_s``."""
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        out: FloatArray = np.interp(grid_s, t_s, v)
        return out
    cols = [np.interp(grid_s, t_s, v[:, i]) for i in range(v.shape[1])]
    stacked: FloatArray = np.column_stack(cols)
    return stacked


def tracking(setpoint: FloatArray, attitude: FloatArray, dt_s: float) -> Tracking:
    """Lag and error of ``attitude`` following ``setpoint`` (same grid, one axis)."""
    sp = np.asarray(setpoint, dtype=float)
    at = np.asarray(attitude, dtype=float)
    n = sp.size
    x = sp - sp.mean()
    y = at - at.mean()
    max_k = min(int(MAX_LAG_S / dt_s), n // 4)
    best_k, best_c = 0, -math.inf
    for k in range(max_k + 1):
        c = float(np.dot(x[: n - k], y[k:])) / max(n - k, 1)
        if c > best_c:
            best_k, best_c = k, c
    err = at - sp
    lagged = at[best_k:] - sp[: n - best_k]
    return Tracking(
        best_k * dt_s,
        float(np.sqrt(np.mean(err * err))),
        float(np.sqrt(np.mean(lagged * lagged))),
        float(np.sqrt(np.mean(x * x))),
        n,
    )


def flying_mask(log: Px4Log, grid_s: FloatArray, thrust_min: float = 0.1) -> FloatArray:
    """Return which samples of ``grid_s`` are in flight (armed, thrust above ``thrust_min``)."""
    thrust = np.interp(grid_s, log.t_sp_s, log.thrust)
    armed = (
        np.interp(grid_s, log.t_status_s, (log.arming_state == ARMED).astype(float)) > 0.5
        if log.t_status_s.size
        else np.ones_like(grid_s, dtype=bool)
    )
    mask: FloatArray = armed & (thrust > thrust_min)
    return mask


@dataclass(frozen=True)
class AngleLawCheck:
    """The logged rate setpoint against the attitude error, and against the px4 profile's."""

    slope: Vec3  # least-squares rate setpoint per rad of error (the angle P it shows)
    gains: Vec3  # the log's MC_ROLL_P, MC_PITCH_P, MC_YAW_P
    rms_model_error_rad_s: Vec3  # logged - profile's rate setpoint
    rms_logged_rad_s: Vec3
    lag_s: float  # the profile's rate setpoint against the logged one (roll)
    samples: int


def angle_law_check(log: Px4Log, yaw_weight: float = 1.0) -> AngleLawCheck:
    """Run the px4 profile's angle loop on the logged attitude and setpoint (module docstring).

    The log's release weighted yaw differently (MC_YAW_FF, no MC_YAW_WEIGHT): ``yaw_weight``
    1 compares the plain quaternion law on all axes.
    """
    p = log.params
    gains = (p.get("MC_ROLL_P", 6.5), p.get("MC_PITCH_P", 6.5), p.get("MC_YAW_P", 2.8))
    params = replace(
        Px4Params(), mc_roll_p=gains[0], mc_pitch_p=gains[1], mc_yaw_p=gains[2],
        mc_yaw_weight=yaw_weight, mc_rollrate_max=1e6, mc_pitchrate_max=1e6,
        mc_yawrate_max=1e6,
    )  # fmt: skip
    fc = Px4FlightController(params, UavParams(), 2.0, 0.01, 0.002)
    t = log.t_rate_s
    t = t[(t >= max(log.t_att_s[0], log.t_sp_s[0])) & (t <= min(log.t_att_s[-1], log.t_sp_s[-1]))]
    att = resample(log.t_att_s, np.unwrap(log.attitude_rad, axis=0), t)
    sp = resample(log.t_sp_s, np.unwrap(log.setpoint_rad, axis=0), t)
    logged = resample(log.t_rate_s, log.rate_sp_rad_s, t)
    model = np.empty_like(logged)
    for k in range(t.size):
        cmd = AttitudeCommand(float(sp[k, 0]), float(sp[k, 1]), float(sp[k, 2]), 0.0)
        fc.attitude_update(0.004, cmd, (float(att[k, 0]), float(att[k, 1]), float(att[k, 2])))
        model[k] = fc.rate_cmd_b
    err = np.column_stack([(sp[:, i] - att[:, i]) for i in range(3)])
    slope = tuple(
        float(np.dot(err[:, i], logged[:, i]) / max(np.dot(err[:, i], err[:, i]), 1e-12))
        for i in range(3)
    )
    diff = logged - model
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    lag = tracking(model[:, 0], logged[:, 0], dt).lag_s
    return AngleLawCheck(
        (slope[0], slope[1], slope[2]),
        (gains[0], gains[1], gains[2]),
        tuple(float(np.sqrt(np.mean(diff[:, i] ** 2))) for i in range(3)),  # type: ignore[arg-type]
        tuple(float(np.sqrt(np.mean(logged[:, i] ** 2))) for i in range(3)),  # type: ignore[arg-type]
        lag,
        int(t.size),
    )


class SetpointPlayback:
    """A px4 profile whose position stage is replaced by a scheduled attitude setpoint.

    Parameters
    ----------
    inner
        The px4 profile's controller (its attitude and rate stages fly).
    schedule
        ``schedule(t_s) -> (roll, pitch)`` in rad; yaw 0, thrust the hover thrust.
    """

    profile = "px4"

    def __init__(self, inner: Any, schedule: Any) -> None:
        self.inner = inner
        self.schedule = schedule
        self.t_s = 0.0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def position_update(
        self, dt_s: float, ref: Reference, pos_w_m: Vec3, vel_w_mps: Vec3, attitude_rad: Vec3
    ) -> AttitudeCommand:
        """Return the scheduled attitude at the hover thrust."""
        self.t_s += dt_s
        roll, pitch = self.schedule(self.t_s)
        hover = self.inner.mass_kg * 9.81
        return AttitudeCommand(roll, pitch, 0.0, hover)


def chirp_setpoint(t_s: float, amplitude_rad: float = math.radians(3.0)) -> tuple[float, float]:
    """Return a roll and pitch setpoint sweeping 0.2 to 2 Hz over 20 s (piloted-like motion)."""
    f0, f1, span = 0.2, 2.0, 20.0
    tt = min(max(t_s - 1.0, 0.0), span)
    phase = 2.0 * math.pi * (f0 * tt + (f1 - f0) * tt * tt / (2.0 * span))
    a = amplitude_rad if 1.0 <= t_s <= 1.0 + span else 0.0
    return (a * math.sin(phase), a * math.sin(phase + 0.5 * math.pi))


def simulated_tracking(duration_s: float = 22.0, seed: int = 1) -> tuple[Tracking, Tracking]:
    """Fly the px4 profile on :func:`chirp_setpoint`; roll and pitch tracking of its estimate."""
    from uavarm.config import ArmParams
    from uavarm.sim.flight.world import World
    from uavarm.sim.scenario.config import Scenario

    w = World(Scenario(arm=ArmParams(m3_kg=0.0)), seed=seed)
    w.flight_controller = SetpointPlayback(w.flight_controller, chirp_setpoint)
    rows: list[tuple[float, ...]] = []

    def record(world: World) -> None:
        c = world.latest_corrected
        e = world.estimated_attitude_rad
        rows.append((world.t_s, c.roll_rad, c.pitch_rad, e[0], e[1]))

    w.on_control(record)
    w.advance_to(duration_s)
    a = np.asarray(rows)
    keep = (a[:, 0] >= 1.0) & (a[:, 0] <= 21.0)
    dt = 1.0 / RESAMPLE_HZ
    return (
        tracking(a[keep, 1], a[keep, 3], dt),
        tracking(a[keep, 2], a[keep, 4], dt),
    )


def report(path: str | Path) -> str:
    """Return the Markdown comparison of a log with the px4 profile."""
    log = read_px4_log(path)
    grid = np.arange(log.t_att_s[0], log.t_att_s[-1], 1.0 / RESAMPLE_HZ)
    flying = flying_mask(log, grid)
    sp = resample(log.t_sp_s, log.setpoint_rad, grid)
    out = [
        f"Log `{Path(path).name}`: {log.t_att_s[-1] - log.t_att_s[0]:.0f} s, armed "
        f"{log.armed_fraction * 100:.0f} % of the status samples, thrust setpoint max "
        f"{float(np.max(log.thrust)):.2f}, motor output {np.min(log.motor_output):.0f}-"
        f"{np.max(log.motor_output):.0f}; samples in flight (armed, thrust > 0.1): "
        f"{int(np.count_nonzero(flying))}; setpoint motion (roll, pitch RMS about the mean): "
        f"{math.degrees(float(np.std(sp[:, 0]))):.3f}, "
        f"{math.degrees(float(np.std(sp[:, 1]))):.3f} deg.",
        "",
    ]
    check = angle_law_check(log)
    out += [
        "| angle loop | roll | pitch | yaw |",
        "|---|---|---|---|",
        "| log's angle P (MC_*_P) | " + " | ".join(f"{g:g}" for g in check.gains) + " |",
        "| logged rate setpoint per rad of error (fit) | "
        + " | ".join(f"{s:.2f}" for s in check.slope) + " |",
        "| RMS logged rate setpoint, deg/s | "
        + " | ".join(f"{math.degrees(v):.2f}" for v in check.rms_logged_rad_s) + " |",
        "| RMS logged - px4 profile, deg/s | "
        + " | ".join(f"{math.degrees(v):.2f}" for v in check.rms_model_error_rad_s) + " |",
        "",
        f"Rate-setpoint samples: {check.samples}; the profile's roll rate setpoint leads the "
        f"logged one by {check.lag_s * 1000:.0f} ms (cross-correlation).",
        "",
    ]
    roll, pitch = simulated_tracking()
    out += [
        "| setpoint -> attitude | lag ms | RMS error deg | RMS error at that lag deg | "
        "setpoint RMS deg |",
        "|---|---|---|---|---|",
    ]
    if np.count_nonzero(flying) > 10 * RESAMPLE_HZ:
        att = resample(log.t_att_s, log.attitude_rad, grid)
        for i, axis in enumerate(("roll", "pitch")):
            tr = tracking(sp[flying, i], att[flying, i], 1.0 / RESAMPLE_HZ)
            out.append(_row(f"real log, {axis}", tr))
    else:
        out.append("| real log | - | - | - | (no flight in the log) |")
    out.append(_row("px4 profile, roll (0.2-2 Hz sweep, 3 deg)", roll))
    out.append(_row("px4 profile, pitch", pitch))
    return "\n".join(out) + "\n"


def _row(label: str, tr: Tracking) -> str:
    return (
        f"| {label} | {tr.lag_s * 1000:.0f} | {math.degrees(tr.rms_error_rad):.3f} | "
        f"{math.degrees(tr.rms_error_lagged_rad):.3f} | {math.degrees(tr.setpoint_rms_rad):.3f} |"
    )


if __name__ == "__main__":  # pragma: no cover - a report script
    print(report(sys.argv[1] if len(sys.argv) > 1 else "../shared/px4-logs/px4-quad-sample.ulg"))
