"""A flight log as one figure: UAV drift and altitude, attitude, arm wrench, joints, correction.

The drift this project fights is centimetres in x and y, so x/y drift (position minus
reference, cm) has a panel of its own; the altitude (metres, around the 2 m hover) has
another. Every panel carries its legend right of the data.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: the daemon's computer has no display

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from uavarm.host.log.reader import FlightLog
from uavarm.host.log.schema import WRENCH_SOURCE_MEASURED, WRENCH_SOURCE_PLANNED

DRIFT_LABEL = "x/y drift [cm]\n(position - reference)"
ALTITUDE_LABEL = "altitude z [m]\n(dashed: reference)"
_EVENT_KINDS = ("link", "fault", "switch_off", "reconnect")
_AXIS_COLORS = (("x", "C0"), ("y", "C1"), ("z", "C2"))


def _t0_us(log: FlightLog) -> int:
    starts = [int(s["t_us"].min()) for s in log.streams.values() if len(s)]
    return min(starts) if starts else 0


def _events(ax: Axes, log: FlightLog, t0_us: int) -> None:
    ev = log["events"]
    label = "link/fault event"
    for t, kind in zip(ev["t_us"], ev["kind"], strict=True):
        if kind in _EVENT_KINDS:
            ax.axvline((int(t) - t0_us) * 1e-6, color="0.6", lw=0.6, ls=":", label=label)
            label = "_nolegend_"  # one legend entry per panel


def _drift_and_altitude(log: FlightLog, t0_us: int, ax_xy: Axes, ax_z: Axes) -> None:
    u = log["uav_state"]
    t_s = (u["t_us"] - t0_us) * 1e-6
    for axis, color in _AXIS_COLORS[:2]:
        drift_cm = (u[f"pos_w_m_{axis}"] - u[f"ref_pos_w_m_{axis}"]) * 100.0
        ax_xy.plot(t_s, drift_cm, color=color, label=f"{axis} drift")
    ax_xy.axhline(0.0, color="0.3", lw=0.5)
    ax_xy.set_ylabel(DRIFT_LABEL)
    ax_z.plot(t_s, u["pos_w_m_z"], color="C2", label="z")
    ax_z.plot(t_s, u["ref_pos_w_m_z"], color="C2", ls="--", lw=0.8, label="z reference")
    ax_z.set_ylabel(ALTITUDE_LABEL)


def _wrench(log: FlightLog, t0_us: int, ax_f: Axes, ax_m: Axes) -> None:
    w = log["wrench"]
    t_s = (w["t_us"] - t0_us) * 1e-6
    sources = (
        (WRENCH_SOURCE_MEASURED, "-", 1.0, "measured"),
        (WRENCH_SOURCE_PLANNED, "--", 0.8, "planned"),
    )
    for source, ls, lw, name in sources:
        sel = w["source"] == source
        if not np.any(sel):
            continue
        for axis, color in _AXIS_COLORS:
            label = f"{axis} {name}"
            ax_f.plot(t_s[sel], w[f"force_b_n_{axis}"][sel], color=color, ls=ls, lw=lw, label=label)
            ax_m.plot(
                t_s[sel], w[f"torque_b_nm_{axis}"][sel], color=color, ls=ls, lw=lw, label=label
            )
    ax_f.set_ylabel("arm force B [N]")
    ax_m.set_ylabel("arm torque B [N m]")


def log_figure(log: FlightLog) -> Figure:
    """Draw the log's main streams; returns the figure (the caller saves and closes it).

    Panels, top to bottom: x/y drift, altitude, attitude, arm force, arm torque, joint
    angles, correction. Link and fault events are dotted vertical lines on every panel.
    """
    t0 = _t0_us(log)
    fig, axes = plt.subplots(7, 1, figsize=(12, 17), sharex=True, layout="constrained")
    _drift_and_altitude(log, t0, axes[0], axes[1])

    u = log["uav_state"]
    tu = (u["t_us"] - t0) * 1e-6
    for name in ("roll_rad", "pitch_rad", "yaw_rad"):
        axes[2].plot(tu, np.degrees(u[name]), label=name.removesuffix("_rad"))
    axes[2].set_ylabel("attitude [deg]")

    _wrench(log, t0, axes[3], axes[4])

    j = log["joint_state"]
    tj = (j["t_us"] - t0) * 1e-6
    for k, color in ((1, "C3"), (2, "C4")):
        axes[5].plot(tj, np.degrees(j[f"angle_meas_rad_j{k}"]), color=color, label=f"joint {k}")
        axes[5].plot(
            tj, np.degrees(j[f"angle_plan_rad_j{k}"]), color=color, ls="--", lw=0.8,
            label=f"joint {k} planned",
        )  # fmt: skip
    axes[5].set_ylabel("joint angle [deg]")

    c = log["correction"]
    tc = (c["t_us"] - t0) * 1e-6
    for name in ("roll_rad", "pitch_rad", "yaw_rad"):
        axes[6].plot(tc, np.degrees(c[name]), label=name.removesuffix("_rad"))
    axes[6].set_ylabel("correction [deg]")
    axes[6].set_xlabel("time [s]")

    for ax in axes:
        _events(ax, log, t0)
        ax.grid(True, lw=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(
                loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small"
            )
        else:
            ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center", color="0.5")
    fig.suptitle(str(log.path))
    return fig


def plot_log(log: FlightLog, out: str | Path) -> Path:
    """Draw the log's main streams into ``out`` (PNG, PDF or SVG by suffix); returns the path."""
    fig = log_figure(log)
    out_path = Path(out)
    try:
        fig.savefig(out_path, dpi=110)
    finally:
        plt.close(fig)
    return out_path
