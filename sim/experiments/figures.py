"""Figures (matplotlib, Agg, PNG of modest size) from the runs' cached error traces.

- :func:`error_figure`: UAV position and yaw error and the end-effector error over time, one
  line per method (the thesis's figs. 20-21 show the same for x, y and yaw);
- :func:`altitude_figure`: altitude error and mass parameter after a payload pick-up, with and
  without the mass update (fig. 22 analogue);
- :func:`sweep_figure`: an accuracy-limit sweep, end-effector and UAV error per method.

Every method has its own colour, dash pattern, width and (for some) markers, so lines that
coincide (``none`` and ``thesis`` often do) stay visible: ``none`` is the widest and drawn
underneath, the others are thinner and dashed on top of it. Legends sit right of each
panel, outside the data.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

DPI = 90
# Pairwise distinct in colour and in dash pattern; widths fall from the bottom line up, so a
# line drawn over an identical one leaves the one below showing on both sides.
_STYLE: dict[str, dict[str, object]] = {
    "none": {"color": "0.15", "lw": 3.0, "ls": "-", "alpha": 0.55, "zorder": 2},
    "thesis": {"color": "C1", "lw": 1.5, "ls": "--", "zorder": 3},
    "mirrored": {"color": "C4", "lw": 1.4, "ls": "-.", "zorder": 3},
    "feedforward": {
        "color": "C0",
        "lw": 1.1,
        "ls": "-",
        "marker": "o",
        "ms": 3.0,
        "markevery": 0.06,
        "zorder": 4,
    },
    "oracle": {"color": "C2", "lw": 1.3, "ls": ":", "zorder": 5},
}
# Sweep points: a marker per method, big ones under small ones, so equal points show both.
_SWEEP_MARKERS: dict[str, tuple[str, float]] = {
    "none": ("o", 7.0),
    "thesis": ("x", 5.5),
    "mirrored": ("+", 6.5),
    "feedforward": ("s", 3.5),
    "oracle": ("^", 4.5),
}
# Methods without a style of their own: thin lines told apart by markers.
_EXTRA_MARKERS = ("s", "^", "v", "D", "P", "X")
# Legends right of the axes, outside the data.
_LEGEND_OUTSIDE: dict[str, object] = {
    "loc": "upper left",
    "bbox_to_anchor": (1.01, 1.0),
    "borderaxespad": 0.0,
    "fontsize": "x-small",
    "handlelength": 3.5,  # long enough to show each dash pattern
}


MAX_WIDTH_PX = 900
PALETTE_COLORS = 128


def shrink_png(path: Path, max_width_px: int = MAX_WIDTH_PX) -> Path:
    """Rewrite a PNG smaller: at most ``max_width_px`` wide, with an adaptive palette.

    Line plots keep their look at about a third of the bytes.
    """
    from PIL import Image

    with Image.open(path) as im:
        rgb = im.convert("RGB")
    if rgb.width > max_width_px:
        h = round(rgb.height * max_width_px / rgb.width)
        rgb = rgb.resize((max_width_px, h), Image.Resampling.LANCZOS)
    rgb.quantize(colors=PALETTE_COLORS).save(path, optimize=True)
    return path


def _save(fig: Figure, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return shrink_png(out)


def method_style(name: str, index: int = 0) -> dict[str, object]:
    """Return the matplotlib line keywords of a compensation method.

    Parameters
    ----------
    name
        The method (``none``, ``thesis``, ``mirrored``, ``feedforward``, ``oracle``; others
        get a thin line with a marker).
    index
        The method's position in the figure, which picks the style of an unknown method.

    Returns
    -------
    dict
        Keywords for ``Axes.plot``.
    """
    if name in _STYLE:
        return dict(_STYLE[name])
    return {
        "color": f"C{(index + 5) % 10}",
        "lw": 1.0,
        "ls": "-",
        "marker": _EXTRA_MARKERS[index % len(_EXTRA_MARKERS)],
        "ms": 3.0,
        "markevery": 0.07,
        "zorder": 4,
    }


def _legend_outside(ax: Axes) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**_LEGEND_OUTSIDE)


def error_figure(
    title: str,
    traces_by_method: Mapping[str, Mapping[str, np.ndarray]],
    window_s: tuple[float, float],
    motion_end_s: float,
    out: Path,
) -> Path:
    """UAV x, y, z, yaw error and end-effector error over time per method, to ``out``."""
    return _save(make_error_figure(title, traces_by_method, window_s, motion_end_s), out)


def make_error_figure(
    title: str,
    traces_by_method: Mapping[str, Mapping[str, np.ndarray]],
    window_s: tuple[float, float],
    motion_end_s: float,
) -> Figure:
    """Draw :func:`error_figure`'s panels; the caller saves and closes the figure."""
    panels = (
        ("err_x_m", 100.0, "x error [cm]"),
        ("err_y_m", 100.0, "y error [cm]"),
        ("err_z_m", 100.0, "z error [cm]"),
        ("err_yaw_rad", math.degrees(1.0), "yaw error [deg]"),
        ("ee_err_m", 100.0, "end-effector error [cm]"),
    )
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(10.0, 10.0), sharex=True, layout="constrained"
    )
    for i, (method, tr) in enumerate(traces_by_method.items()):
        t = np.asarray(tr["t_s"], dtype=float)
        for ax, (col, scale, _) in zip(axes, panels, strict=True):
            ax.plot(
                t, np.asarray(tr[col], dtype=float) * scale, label=method, **method_style(method, i)
            )
    for ax, (_, _, label) in zip(axes, panels, strict=True):
        ax.set_ylabel(label, fontsize="small")
        ax.grid(True, lw=0.3)
        ax.axvspan(window_s[0], window_s[1], color="0.9", zorder=0)
        ax.axvline(motion_end_s, color="0.5", lw=0.6, ls=":")
        _legend_outside(ax)
    axes[0].set_title(title + "  (grey: evaluation window; dotted: motion end)", fontsize="medium")
    axes[-1].set_xlabel("time [s]")
    return fig


def altitude_figure(
    title: str, traces_by_label: Mapping[str, Mapping[str, np.ndarray]], event_s: float, out: Path
) -> Path:
    """Altitude error and mass parameter over time per variant (thesis fig. 22 analogue)."""
    return _save(make_altitude_figure(title, traces_by_label, event_s), out)


def make_altitude_figure(
    title: str, traces_by_label: Mapping[str, Mapping[str, np.ndarray]], event_s: float
) -> Figure:
    """Draw :func:`altitude_figure`'s panels; the caller saves and closes the figure."""
    fig, (ax_z, ax_m) = plt.subplots(
        2, 1, figsize=(10.0, 5.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]},
        layout="constrained",
    )  # fmt: skip
    dashes = ("-", "--", "-.", ":")
    for i, (label, tr) in enumerate(traces_by_label.items()):
        t = np.asarray(tr["t_s"], dtype=float)
        style: dict[str, object] = {
            "color": f"C{i}",
            "ls": dashes[i % len(dashes)],
            "lw": max(0.9, 2.2 - 0.5 * i),
        }
        ax_z.plot(t, np.asarray(tr["err_z_m"], dtype=float) * 100.0, label=label, **style)
        ax_m.plot(t, np.asarray(tr["mass_parameter_kg"], dtype=float), label=label, **style)
    tr0 = next(iter(traces_by_label.values()))
    t0 = np.asarray(tr0["t_s"], dtype=float)
    total = np.asarray(tr0["mass_parameter_kg"], dtype=float)[0] + np.asarray(
        tr0["payload_kg"], dtype=float
    )
    ax_m.plot(t0, total, color="0.5", lw=0.8, ls="--", label="take-off mass + payload")
    for ax in (ax_z, ax_m):
        ax.axvline(event_s, color="0.5", lw=0.6, ls=":")
        ax.grid(True, lw=0.3)
    ax_z.axhspan(-1.0, 1.0, color="0.92", zorder=0)
    ax_z.set_ylabel("altitude error [cm]")
    ax_m.set_ylabel("mass parameter [kg]")
    ax_m.set_xlabel("time [s]")
    ax_z.set_title(title + "  (dotted: pick-up; grey: +-1 cm band)", fontsize="medium")
    _legend_outside(ax_z)
    _legend_outside(ax_m)
    return fig


def sweep_figure(
    title: str,
    xlabel: str,
    x: Sequence[float],
    ee_by_method: Mapping[str, Sequence[float]],
    uav_by_method: Mapping[str, Sequence[float]],
    out: Path,
) -> Path:
    """End-effector RMS error and UAV RMS position error against a swept quantity."""
    return _save(make_sweep_figure(title, xlabel, x, ee_by_method, uav_by_method), out)


def make_sweep_figure(
    title: str,
    xlabel: str,
    x: Sequence[float],
    ee_by_method: Mapping[str, Sequence[float]],
    uav_by_method: Mapping[str, Sequence[float]],
) -> Figure:
    """Draw :func:`sweep_figure`'s panels; the caller saves and closes the figure."""
    fig, (ax_e, ax_u) = plt.subplots(1, 2, figsize=(11.0, 3.8), layout="constrained")
    for ax, by_method in ((ax_e, ee_by_method), (ax_u, uav_by_method)):
        for i, (m, ys) in enumerate(by_method.items()):
            style = method_style(m, i)
            marker, size = _SWEEP_MARKERS.get(m, (str(style.get("marker", "o")), 4.0))
            style.update(marker=marker, ms=size, markevery=None)
            ax.plot(x, np.asarray(ys, dtype=float) * 100.0, label=m, **style)
    ax_e.set_ylabel("end-effector RMS error [cm]")
    ax_u.set_ylabel("UAV RMS position error [cm]")
    for ax in (ax_e, ax_u):
        ax.set_xlabel(xlabel)
        ax.grid(True, lw=0.3)
        ax.set_ylim(bottom=0.0)
        _legend_outside(ax)
    fig.suptitle(title, fontsize="medium")
    return fig
