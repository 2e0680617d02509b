"""Output-error refinement: parameters that minimise the free-run simulation error.

Least squares on the one-step equations (eq. 43) is biased when the output is noisy: the
acceleration is a second derivative of a noisy position, and after smoothing its noise is
correlated from sample to sample, so the regressors ẍ(k) and Δẋ(k) carry noise correlated with
the target ẍ(k+1). The free-run error depends on the measured output only as the target (and
the starting point), not through the regressors, so minimising it (Gauss–Newton,
``scipy.optimize.least_squares``, started from the least-squares solution) removes that bias.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares

from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.evaluate import free_run_blocks
from uavarm.host.ident.regression import Regression, regression_of
from uavarm.host.ident.signals import SignalSet
from uavarm.host.ident.structure import AxisStructure

# Residual given to the optimiser for a diverged simulation (it backs off from it).
_DIVERGED_RESIDUAL = 1e3


def output_error_estimate(reg: Regression, theta0: FloatArray, max_nfev: int = 60) -> FloatArray:
    """Parameters minimising the summed squared free-run error of ``reg``'s stretches."""
    s = reg.structure
    diverged = reg.blocks.per_row(_DIVERGED_RESIDUAL * reg.y_scales)

    def residual(theta: FloatArray) -> FloatArray:
        e = free_run_blocks(reg.phi @ theta - reg.y, reg.blocks, s, theta, reg.ts_s, reg.y_scales)
        out: FloatArray = np.where(np.isnan(e), diverged, e)
        return out

    sol = least_squares(
        residual, np.asarray(theta0, dtype=np.float64), x_scale="jac", max_nfev=max_nfev
    )
    x: FloatArray = np.asarray(sol.x, dtype=np.float64)
    return x


def refine_output_error(
    sets: Sequence[SignalSet],
    s: AxisStructure,
    theta0: FloatArray,
    start: int | None = None,
    max_nfev: int = 60,
) -> FloatArray:
    """Parameters minimising the summed squared free-run error over ``sets``.

    Raises
    ------
    ValueError
        When no set has a row.
    """
    return output_error_estimate(regression_of(sets, s, start), theta0, max_nfev)
