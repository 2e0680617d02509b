"""Identification from a dataset to a :class:`DisturbanceModel` (pure: no file I/O).

Steps: choose the Savitzky–Golay filter, derive the signals, deal the chunks (fit, select,
test), then per axis: the thesis forms (eq. 42 shared by x and y, eq. 42 for x and for y
separately, eq. 46 for yaw), the structure search, the refit of the chosen structure on fit +
select, and the fit % of everything on the test chunks. Finally q of eq. 55.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from threadpoolctl import threadpool_limits

from uavarm.host.ident.dataset import IdentDataset
from uavarm.host.ident.errors import IdentificationError
from uavarm.host.ident.evaluate import predict
from uavarm.host.ident.fit import solve
from uavarm.host.ident.iv import iv_estimate
from uavarm.host.ident.model import (
    AxisModel,
    AxisQuality,
    DisturbanceModel,
    LogRef,
    SearchSummary,
    ThesisModels,
)
from uavarm.host.ident.oe import output_error_estimate
from uavarm.host.ident.qgain import estimate_q
from uavarm.host.ident.regression import regression_of
from uavarm.host.ident.savgol import SgSettings, choose_sg, sg_settings, signal_bandwidth_hz
from uavarm.host.ident.search import SearchSpace, fit_lstsq, search_axis
from uavarm.host.ident.signals import SignalSet, derive_signals
from uavarm.host.ident.split import SplitData, SplitPlan, split_sets
from uavarm.host.ident.structure import (
    AXES,
    AxisStructure,
    stacked_regressors,
    thesis_structure,
)

# The input whose variation an axis needs, and how much (std over the fit data).
_EXCITATION: Mapping[str, tuple[str, float]] = {
    "x": ("force_b_x", 0.02),
    "y": ("force_b_y", 0.02),
    "z": ("force_b_z", 0.02),
    "yaw": ("torque_b_z", 0.002),
}


@dataclass(frozen=True)
class IdentOptions:
    """Everything identification can be told (defaults are the documented choices)."""

    sg_window: int | None = None  # None: chosen from the cut-off
    sg_order: int = 3
    sg_cutoff_hz: float | None = None  # None: measured from the data (signal_bandwidth_hz)
    derivatives_from: str = "pos"
    split: SplitPlan = field(default_factory=SplitPlan)
    space: SearchSpace = field(default_factory=SearchSpace)
    tolerance: float = 0.03
    axes: tuple[str, ...] = AXES


@dataclass(frozen=True)
class IdentificationResult:
    """The model, and the data split it was judged on (for figures)."""

    model: DisturbanceModel
    data: SplitData
    evaluation_start: int


def choose_filter(dataset: IdentDataset, options: IdentOptions) -> SgSettings:
    """Choose the Savitzky–Golay settings for these options (by default from the data)."""
    ts_s = dataset.ts_s
    if options.sg_window is not None:
        return sg_settings(options.sg_window, options.sg_order, ts_s, options.derivatives_from)
    if options.sg_cutoff_hz is not None:
        return choose_sg(ts_s, options.sg_order, options.sg_cutoff_hz, options.derivatives_from)
    source = "pos_w_m" if options.derivatives_from == "pos" else "vel_w_mps"
    # x, y and yaw: the axes the corrections use (z is often barely excited).
    signals = [getattr(seg, source)[:, i] for seg in dataset.segments for i in range(2)]
    signals += [seg.att_rad[:, 2] for seg in dataset.segments]
    bandwidth = signal_bandwidth_hz(signals, ts_s)
    chosen = choose_sg(ts_s, options.sg_order, bandwidth, options.derivatives_from)
    return replace(
        chosen,
        chosen_by=(
            f"smallest window with -3 dB cut-off <= {bandwidth:.2f} Hz, the measured signal "
            "bandwidth (spectrum 10x above the noise floor)"
        ),
    )


def _quality(
    sets: Sequence[SignalSet], s: AxisStructure, theta: np.ndarray, start: int
) -> AxisQuality:
    pred = predict(sets, s, theta, start)
    return AxisQuality(
        one_step_fit_pct=pred.one_step_fit_pct,
        free_run_fit_pct=pred.free_run_fit_pct,
        one_step_residual_rms=pred.one_step_residual_rms,
        samples=int(pred.y.size),
    )


def fit_structure(
    s: AxisStructure,
    fit: Sequence[SignalSet],
    test: Sequence[SignalSet],
    start: int,
    estimator: str = "lstsq",
) -> AxisModel | None:
    """Fit ``s`` on ``fit`` and judge it on ``test``; None when the data do not determine it.

    ``estimator`` chains ``lstsq`` (least squares, the thesis's method) with ``+iv``
    (instrumental variables) and ``+oe`` (output error), as the search chose.
    """
    steps = estimator.split("+")
    if steps[0] != "lstsq" or any(st not in ("iv", "oe") for st in steps[1:]):
        raise ValueError(f"unknown estimator {estimator!r}")
    theta = fit_lstsq(s, fit)
    if theta is None:
        return None
    reg = regression_of(fit, s)  # the rows fit_lstsq solved, for the refinements
    for st in steps[1:]:
        if st == "iv":
            refined = iv_estimate(reg, theta)
            if refined is None:
                return None
            theta = refined
        else:
            theta = output_error_estimate(reg, theta)
    return AxisModel(s, tuple(float(v) for v in theta), _quality(test, s, theta, start), estimator)


def _excited(axis: str, sets: Sequence[SignalSet]) -> str | None:
    channel, need = _EXCITATION[axis]
    std = float(np.concatenate([s.channel(channel) for s in sets]).std())
    if std < need:
        return f"no excitation: {channel} varies by {std:.4g} (std), need {need:g}"
    return None


def _thesis_models(
    data: SplitData, train: Sequence[SignalSet], start: int, axes: Sequence[str]
) -> ThesisModels:
    shared: tuple[float, ...] | None = None
    shared_fit: dict[str, AxisQuality] = {}
    if "x" in axes and "y" in axes:
        sx, sy = thesis_structure("x"), thesis_structure("y")
        phi, y = stacked_regressors(train, [sx, sy])
        sol = solve(phi, y)
        if sol.full_rank:
            shared = tuple(float(v) for v in sol.theta)
            for s in (sx, sy):
                shared_fit[s.axis] = _quality(data.test, s, sol.theta, start)

    def one(axis: str) -> AxisModel | None:
        if axis not in axes:
            return None
        return fit_structure(thesis_structure(axis), train, data.test, start)

    return ThesisModels(shared, shared_fit, one("x"), one("y"), one("yaw"))


def identify(dataset: IdentDataset, options: IdentOptions | None = None) -> IdentificationResult:
    """Identify the disturbance model from a dataset.

    Raises
    ------
    LogDataError
        When the data are too short to hold chunks out.
    IdentificationError
        When no axis could be identified.
    """
    # Thousands of small dense problems (a few thousand rows, a few dozen columns at most): a
    # multi-threaded BLAS only adds hand-offs and spinning threads to each of them (an SVD or a
    # QR of that size takes about 30 times the CPU of one thread on a busy 2-core machine).
    with threadpool_limits(limits=1, user_api="blas"):
        return _identify(dataset, options or IdentOptions())


def _identify(dataset: IdentDataset, opts: IdentOptions) -> IdentificationResult:
    sgs = choose_filter(dataset, opts)
    sets = [derive_signals(seg, sgs) for seg in dataset.segments if seg.n > sgs.window + 2]
    start = opts.space.history
    data = split_sets(sets, opts.split, min_chunk_samples=start + 50)
    train = (*data.fit, *data.select)

    axes: dict[str, AxisModel] = {}
    search: dict[str, SearchSummary] = {}
    skipped: dict[str, str] = {}
    usable_axes: list[str] = []
    for axis in opts.axes:
        why = _excited(axis, train)
        if why is not None:
            skipped[axis] = why
            continue
        usable_axes.append(axis)
        summary = search_axis(axis, data, opts.space, opts.tolerance)
        if summary is None:
            skipped[axis] = "no candidate structure could be fitted (rank-deficient data)"
            continue
        fitted = fit_structure(
            summary.chosen.structure, train, data.test, start, summary.chosen.estimator
        )
        if fitted is None:
            skipped[axis] = "the chosen structure could not be refitted on fit + select"
            continue
        axes[axis] = fitted
        search[axis] = summary
    if not axes:
        reasons = "; ".join(f"{a}: {w}" for a, w in skipped.items())
        raise IdentificationError(f"no axis could be identified ({reasons})")

    thesis = _thesis_models(data, train, start, usable_axes)
    q = estimate_q(train, data.test)
    model = DisturbanceModel(
        ts_s=dataset.ts_s,
        sg=sgs,
        axes=axes,
        thesis=thesis,
        q=q,
        search=search,
        logs=tuple(
            LogRef(s.path, s.sha256, s.samples, s.duration_s, s.flight, s.notes)
            for s in dataset.sources
        ),
        wrench_source=dataset.wrench_source,
        split={
            "chunk_s": opts.split.chunk_s,
            "pattern": list(opts.split.pattern),
            "samples": {r: data.samples(r) for r in ("fit", "select", "test")},
            "evaluation_start": start,
        },
        skipped=skipped,
        created_utc=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    )
    return IdentificationResult(model, data, start)
