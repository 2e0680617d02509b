"""Instrumental variables: a cheap, noise-robust re-estimate for ranking structures.

Least squares on noisy outputs is biased because the output lags in the regressors carry the
same (smoothed, hence correlated) noise as the target. Replacing those columns by the model's
own free-run simulation of the output, which is driven by the inputs and not by the output
noise, gives instruments uncorrelated with that noise; solving ``Z^T Φ θ = Z^T y`` then removes
most of the bias (the simulated-output instruments of the classic IV methods). Two passes,
each started from the previous estimate, cost two free runs and one small solve.

The instruments differ from the regressors only in the output-lag columns, by the free-run
error delayed into each lag (``Z = Φ + D``), so ``Z^T Φ = Φ^T Φ + D^T Φ`` with ``Φ^T Φ`` known
beforehand: a pass multiplies the rows by a few columns, not by the whole matrix.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import lstsq

from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.evaluate import free_run_blocks
from uavarm.host.ident.regression import Regression, regression_of
from uavarm.host.ident.signals import SignalSet
from uavarm.host.ident.structure import AxisStructure


def iv_estimate(reg: Regression, theta0: FloatArray, passes: int = 2) -> FloatArray | None:
    """IV estimate of ``reg`` started from ``theta0``; None on divergence or singular Z^T Φ."""
    s = reg.structure
    na = s.output_lags
    theta = np.asarray(theta0, dtype=np.float64)
    outer_scale = np.outer(reg.scale, reg.scale)
    for _ in range(passes):
        e = free_run_blocks(reg.phi @ theta - reg.y, reg.blocks, s, theta, reg.ts_s, reg.y_scales)
        if not np.isfinite(e).all():
            return None
        # Output lag i of the simulation: the measured one plus the free-run error i+1 rows back
        # (zero up to the stretch's measured start point).
        d = np.column_stack([reg.blocks.shifted(e, i + 1) for i in range(na)])
        z_t_phi = reg.gram.copy()
        z_t_phi[:na] += d.T @ reg.phi
        z_t_y = reg.phi_t_y.copy()
        z_t_y[:na] += d.T @ reg.y
        sol, _res, rank, _sv = lstsq(z_t_phi / outer_scale, z_t_y / reg.scale)
        if rank < theta.size:
            return None
        theta = np.asarray(sol, dtype=np.float64) / reg.scale
    return theta


def refine_iv(
    sets: Sequence[SignalSet],
    s: AxisStructure,
    theta0: FloatArray,
    start: int | None = None,
    passes: int = 2,
) -> FloatArray | None:
    """IV estimate started from ``theta0``; None when a simulation diverges or Z^T Φ is singular."""
    try:
        reg = regression_of(sets, s, start)
    except ValueError:  # no rows at all
        return None
    return iv_estimate(reg, theta0, passes)
