"""Figures a reader can read: the comparison figures and ``uavarm log plot``.

Built on small synthetic data with the Agg backend: every panel has a legend and it lies
outside the data area; the compensation methods' lines differ pairwise (so ``none`` and
``thesis`` stay visible where they coincide); the log figure gives x/y drift in centimetres
an axes of its own, apart from the altitude.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from uavarm.host.log import FlightLogWriter, read_log
from uavarm.host.log.plot import ALTITUDE_LABEL, DRIFT_LABEL, log_figure, plot_log
from uavarm.sim.experiments.figures import (
    error_figure,
    make_altitude_figure,
    make_error_figure,
    make_sweep_figure,
    method_style,
)

METHODS = ("none", "thesis", "mirrored", "feedforward", "oracle")


def _traces(scale: float) -> dict[str, np.ndarray]:
    t_s = np.linspace(0.0, 6.0, 601)
    bump = np.exp(-((t_s - 3.0) ** 2))
    return {
        "t_s": t_s,
        "err_x_m": 0.1 * scale * bump,
        "err_y_m": -0.02 * scale * bump,
        "err_z_m": 0.005 * scale * bump,
        "err_yaw_rad": 0.001 * scale * bump,
        "ee_err_m": 0.08 * scale * bump,
        "mass_parameter_kg": np.full_like(t_s, 3.2),
        "payload_kg": np.where(t_s > 2.0, 0.3, 0.0),
    }


def _by_method() -> dict[str, dict[str, np.ndarray]]:
    # none and thesis identical: the case where one line used to hide the other.
    scales = {"none": 1.0, "thesis": 1.0, "mirrored": 0.8, "feedforward": 0.4, "oracle": 0.1}
    return {m: _traces(scales[m]) for m in METHODS}


def _assert_legends_outside(fig: Figure) -> None:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert axes
    for ax in axes:
        legend = ax.get_legend()
        assert legend is not None, ax.get_ylabel()
        box = legend.get_window_extent(renderer)
        for other in axes:  # clear of its own data area and of every other panel's
            assert not box.overlaps(other.get_window_extent(renderer)), ax.get_ylabel()


def _legend_labels(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def test_error_figure_has_a_legend_outside_every_panel() -> None:
    fig = make_error_figure("synthetic", _by_method(), (1.0, 5.0), 4.0)
    try:
        assert len(fig.axes) == 5
        _assert_legends_outside(fig)
        for ax in fig.axes:
            assert _legend_labels(ax) == list(METHODS)
    finally:
        plt.close(fig)


def test_methods_are_drawn_in_pairwise_distinct_line_styles() -> None:
    fig = make_error_figure("synthetic", _by_method(), (1.0, 5.0), 4.0)
    try:
        ax = fig.axes[0]
        lines = {ln.get_label(): ln for ln in ax.get_lines() if ln.get_label() in METHODS}
        assert set(lines) == set(METHODS)
        for a, b in itertools.combinations(METHODS, 2):
            la, lb = lines[a], lines[b]
            dash_a = (la.get_linestyle(), la.get_marker())
            dash_b = (lb.get_linestyle(), lb.get_marker())
            assert dash_a != dash_b, (a, b)  # not only the colour tells them apart
            assert la.get_color() != lb.get_color(), (a, b)
        # Coinciding lines stay visible: the reference under is wider than the one above.
        none, thesis = lines["none"], lines["thesis"]
        assert none.get_linewidth() > thesis.get_linewidth()
        assert none.get_zorder() < thesis.get_zorder()
        assert np.array_equal(none.get_ydata(), thesis.get_ydata())
    finally:
        plt.close(fig)


def test_an_unknown_method_gets_a_style_of_its_own() -> None:
    known = {(str(method_style(m)["ls"]), str(method_style(m).get("marker"))) for m in METHODS}
    extra = method_style("gain_scheduled", 5)
    assert (str(extra["ls"]), str(extra.get("marker"))) not in known


def test_error_figure_writes_a_png(tmp_path: Path) -> None:
    out = error_figure("synthetic", _by_method(), (1.0, 5.0), 4.0, tmp_path / "c.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_and_altitude_figures_have_legends_outside() -> None:
    ee = {m: [0.01, 0.02, 0.03] for m in METHODS}
    uav = {m: [0.02, 0.03, 0.04] for m in METHODS}
    sweep = make_sweep_figure("sweep", "payload [kg]", [0.0, 0.25, 0.5], ee, uav)
    traces = {"mass update off": _traces(1.0), "mass update on": _traces(0.3)}
    altitude = make_altitude_figure("pick-up", traces, 2.0)
    try:
        _assert_legends_outside(sweep)
        _assert_legends_outside(altitude)
        markers = {ln.get_marker() for ln in sweep.axes[0].get_lines()}
        assert len(markers) == len(METHODS)  # equal points still show every method
    finally:
        plt.close(sweep)
        plt.close(altitude)


# -- uavarm log plot --------------------------------------------------------------------------

DRIFT_X_M = 0.03  # the UAV sits 3 cm off its reference in x ...
DRIFT_Y_M = -0.01  # ... and -1 cm in y, at 2 m altitude


def _flight(tmp_path: Path) -> Path:
    d = tmp_path / "flight"
    with FlightLogWriter(d) as w:
        w.event(0, "start", "daemon started")
        for i in range(101):  # 1 s at 100 Hz
            t_us = i * 10_000
            ref = [0.5, -0.2, 2.0]
            pos = [ref[0] + DRIFT_X_M, ref[1] + DRIFT_Y_M, 2.0 + 0.001 * math.sin(i)]
            w.append("uav_state", [t_us, *pos, 0, 0, 0, 0.01, 0.02, 0.0, *ref, 0.0, 0, 0, 0])
            wrench = [0.1, 0.0, -4.9, 0.0, 0.01, 0.0, 0.0, 0.0, -0.1]
            w.append("wrench", [t_us, 1, *wrench])
            w.append("wrench", [t_us, 0, *wrench])
            w.append("joint_state", [t_us, t_us + 5] + [0.1] * 14)
            w.append("correction", [t_us, "thesis", 0.01, 0, 0, 0, 0, 0, 2.0, 0.0, "active"])
        w.event(500_000, "link", "down: read error")
    return d


@pytest.fixture
def log_fig(tmp_path: Path) -> Iterator[Figure]:
    fig = log_figure(read_log(_flight(tmp_path)))
    yield fig
    plt.close(fig)


def test_log_figure_has_a_legend_outside_every_panel(log_fig: Figure) -> None:
    _assert_legends_outside(log_fig)
    force = [ax for ax in log_fig.axes if "force" in ax.get_ylabel()]
    torque = [ax for ax in log_fig.axes if "torque" in ax.get_ylabel()]
    assert len(force) == 1 and len(torque) == 1
    assert {"x measured", "x planned"} <= set(_legend_labels(force[0]))


def test_log_figure_puts_xy_drift_in_cm_on_its_own_axes(log_fig: Figure) -> None:
    drift = [ax for ax in log_fig.axes if ax.get_ylabel() == DRIFT_LABEL]
    altitude = [ax for ax in log_fig.axes if ax.get_ylabel() == ALTITUDE_LABEL]
    assert len(drift) == 1 and len(altitude) == 1
    assert drift[0] is not altitude[0]
    assert "cm" in DRIFT_LABEL and "reference" in DRIFT_LABEL
    lines = {str(ln.get_label()): ln for ln in drift[0].get_lines()}
    assert {"x drift", "y drift"} <= set(lines)
    assert np.allclose(lines["x drift"].get_ydata(), DRIFT_X_M * 100.0)
    assert np.allclose(lines["y drift"].get_ydata(), DRIFT_Y_M * 100.0)
    # Nothing metres-sized shares the drift axes: its range stays in centimetres.
    low, high = drift[0].get_ylim()
    assert low > -5.0 and high < 5.0
    z_lines = [ln.get_label() for ln in altitude[0].get_lines()]
    assert "z" in z_lines and "z reference" in z_lines


def test_plot_log_writes_the_file(tmp_path: Path) -> None:
    out = plot_log(read_log(_flight(tmp_path)), tmp_path / "plot.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
