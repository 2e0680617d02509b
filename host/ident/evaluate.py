"""How well a model reproduces data: one-step-ahead and free-run simulation, NRMSE fit %.

Fit % = 100 (1 - |y - ŷ| / |y - mean(y)|): 100 is perfect, 0 is no better than the mean.

Free run. Only the inputs (the wrench) and the measured starting point come from the data;
the model's own outputs replace the measured output lags, and its output errors propagate
through the integrator chain of eq. 39 (forward Euler, as the thesis's A matrix) into the
feedback terms: the simulated velocity error is the measured one plus ``ts`` times the running
sum of the acceleration error, and so on down the chain. The reference trajectory and the
frame rotation therefore enter exactly as measured, while everything the model predicts is
the model's own.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.regression import Blocks, Regression, regression_of
from uavarm.host.ident.signals import SignalSet
from uavarm.host.ident.structure import CHAIN_ORDER, CHAIN_SCHEME, AxisStructure

# A free run that grows past this many output standard deviations has diverged.
_DIVERGED = 1e6


def nrmse_fit_pct(y: FloatArray, yhat: FloatArray) -> float:
    """NRMSE fit in percent (may be negative; ``-inf`` for a diverged prediction)."""
    if y.shape != yhat.shape or y.size == 0:
        raise ValueError("fit needs equally shaped, non-empty arrays")
    if not np.isfinite(yhat).all():
        return -math.inf
    denom = float(np.linalg.norm(y - y.mean()))
    if denom == 0.0:
        return -math.inf
    return 100.0 * (1.0 - float(np.linalg.norm(y - yhat)) / denom)


@dataclass(frozen=True)
class Prediction:
    """Measured and predicted outputs over the evaluated samples (all stretches joined)."""

    y: FloatArray
    one_step: FloatArray
    free_run: FloatArray
    t_s: FloatArray

    @property
    def one_step_fit_pct(self) -> float:
        """NRMSE fit of the one-step-ahead prediction."""
        return nrmse_fit_pct(self.y, self.one_step)

    @property
    def free_run_fit_pct(self) -> float:
        """NRMSE fit of the free-run simulation."""
        return nrmse_fit_pct(self.y, self.free_run)

    @property
    def one_step_residual_rms(self) -> float:
        """RMS of the one-step prediction error (units of the output)."""
        e = self.y - self.one_step
        return float(np.sqrt(np.mean(e * e)))


@functools.lru_cache(maxsize=64)
def _chain_terms(order: int, ts_s: float, scheme: str) -> tuple[FloatArray, ...]:
    """Constant polynomials of the integrator chain (see :func:`free_run_polynomials`)."""
    one = np.array([1.0, -1.0])  # 1 - z^-1
    if scheme == "trapezoid":
        integ = np.array([0.0, 0.5 * ts_s, 0.5 * ts_s])  # z^-1 (ts/2)(1 + z^-1), times 1 - z^-1
    elif scheme == "euler":
        integ = np.array([0.0, 0.0, ts_s])  # z^-1 ts z^-1
    else:
        raise ValueError(f"unknown integration scheme {scheme!r}")
    terms: tuple[FloatArray, ...] = (
        (np.convolve(one, one), np.convolve(integ, one), np.convolve(integ, integ[1:]))
        if order == 2
        else (one, integ)
    )
    for t in terms:
        t.setflags(write=False)
    return terms


def free_run_polynomials(
    s: AxisStructure, theta: FloatArray, ts_s: float, scheme: str = CHAIN_SCHEME
) -> tuple[FloatArray, FloatArray]:
    """Numerator and denominator (in z^-1) of the filter from one-step to free-run errors.

    With E the free-run error, ε the one-step error, δ1 and δ2 the errors of the first and
    second integral of the output::

        E(n) = ε(n) + sum_i a_i E(n-1-i) + c_1 δ1(n-1) + c_2 δ2(n-1)
        trapezoid: δ1(k) = δ1(k-1) + ts/2 (E(k-1) + E(k)),  δ2 likewise from δ1
        euler (eq. 39): δ1(k) = δ1(k-1) + ts E(k-1),  δ2 likewise from δ1

    Multiplying through by (1 - z^-1)^order gives a rational filter E = (num / den) ε.
    """
    na = s.output_lags
    ar = np.empty(na + 1)  # 1 - sum_i a_i z^-(1+i)
    ar[0] = 1.0
    ar[1:] = -np.asarray(theta[:na], dtype=np.float64)
    fb = dict(zip(s.feedback, theta[na : na + len(s.feedback)], strict=True))
    # The integrator (without its 1 / (1 - z^-1)) seen from E(n) through the delay of row n-1;
    # every added term is at most as long as den, so adding it to den's first taps is the sum.
    if CHAIN_ORDER[s.axis] == 2:
        num, first, second = _chain_terms(2, ts_s, scheme)  # δ1(n-1), δ2(n-1) times (1-z^-1)^2
        den = np.convolve(num, ar)
        den[: first.size] += -float(fb.get("vel_err", 0.0)) * first
        den[: second.size] += -float(fb.get("pos_err", 0.0)) * second
    else:
        num, integ = _chain_terms(1, ts_s, scheme)
        den = np.convolve(num, ar)
        den[: integ.size] += -float(fb.get("ang_err", 0.0)) * integ
    return num, den


def free_run_errors(
    eps: FloatArray,
    s: AxisStructure,
    theta: FloatArray,
    ts_s: float,
    scale: float,
    scheme: str = CHAIN_SCHEME,
) -> FloatArray:
    """Free-run output errors from the one-step errors (see :func:`free_run_polynomials`).

    ``eps[j]`` is the one-step error of target j; the run starts from the measured state
    (zero error). Returns NaN everywhere when the simulation diverges.
    """
    num, den = free_run_polynomials(s, theta, ts_s, scheme)
    with np.errstate(all="ignore"):
        e = np.asarray(lfilter(num, den, eps), dtype=np.float64)
    limit = _DIVERGED * max(scale, 1e-12)
    if not np.isfinite(e).all() or float(np.max(np.abs(e), initial=0.0)) > limit:
        return np.full(eps.shape[0], np.nan)
    return e


def free_run_blocks(
    eps: FloatArray,
    blocks: Blocks,
    s: AxisStructure,
    theta: FloatArray,
    ts_s: float,
    scales: FloatArray,
    scheme: str = CHAIN_SCHEME,
) -> FloatArray:
    """:func:`free_run_errors` of every stretch of stacked one-step errors, in one filter call.

    Stretch ``b`` (rows of ``blocks``) starts from its own measured state and has the output
    scale ``scales[b]``; a stretch whose simulation diverges is NaN, the others are unaffected.
    The stretches are filtered as the rows of one zero-padded array (a causal filter: the
    padding after a stretch's end does not reach its samples).
    """
    num, den = free_run_polynomials(s, theta, ts_s, scheme)
    with np.errstate(all="ignore"):
        padded = np.asarray(lfilter(num, den, blocks.padded(eps), axis=-1), dtype=np.float64)
        e = blocks.stacked(padded)
        peak = np.maximum.reduceat(np.abs(e), blocks.starts)
    ok = peak <= _DIVERGED * np.maximum(scales, 1e-12)  # False for NaN and inf as well
    if not ok.all():
        e[np.repeat(~ok, blocks.lengths)] = np.nan
    return e


def predict_regression(reg: Regression, theta: FloatArray) -> Prediction:
    """One-step and free-run predictions of ``reg``'s structure with parameters ``theta``."""
    yhat = reg.phi @ theta
    e = free_run_blocks(yhat - reg.y, reg.blocks, reg.structure, theta, reg.ts_s, reg.y_scales)
    return Prediction(reg.y, yhat, reg.y + e, reg.t_s)


def predict(
    sets: Sequence[SignalSet], s: AxisStructure, theta: FloatArray, start: int | None = None
) -> Prediction:
    """One-step and free-run predictions of ``s`` with parameters ``theta`` on every set.

    Raises
    ------
    ValueError
        When no set has a sample to evaluate.
    """
    return predict_regression(regression_of(sets, s, start), theta)
