"""The structure search as written for speed against the search written out plainly.

The fast search builds every column of the grid once per role (``RegressorBank``), solves each
candidate's least squares from one QR of the fit columns, forms the instruments' normal
equations from ``Φ^T Φ`` and filters all stretches in one call. The reference here does what the
docstring of ``uavarm.host.ident.search`` says, candidate by candidate: its own regressor rows
per stretch, ``scipy.linalg.lstsq`` on them, instruments built column by column, free runs and
output-error residuals stretch by stretch. Both must rank the same candidates, with the same
estimators, parameters and scores. Output error stops where its cost changes by less than its
``ftol`` (1e-8 relative): rounding-level differences in its start or residual (a matrix product
over all stretches at once instead of one per stretch) move where it stops along flat
directions of the cost, so its results are compared by cost and to that tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest
from scipy.linalg import lstsq
from scipy.optimize import least_squares

from uavarm.host.ident import IdentOptions, LoadOptions, SearchSpace, identify, load_dataset
from uavarm.host.ident.evaluate import free_run_blocks, free_run_errors, nrmse_fit_pct
from uavarm.host.ident.fit import solve
from uavarm.host.ident.model import CandidateScore
from uavarm.host.ident.regression import Blocks, RegressorBank, regression_of
from uavarm.host.ident.search import (
    RankedCandidate,
    candidates,
    choose,
    rank_candidates,
    search_axis,
)
from uavarm.host.ident.signals import SignalSet
from uavarm.host.ident.split import SplitData
from uavarm.host.ident.structure import AxisStructure, output_of, regressors, stacked_regressors
from uavarm.host.ident.synthetic import SyntheticFlight, write_log

_SPACE = SearchSpace(max_output_lags=2, max_input_lags=2, max_delay=4, refine_top=4)


def _ref_lstsq(s: AxisStructure, sets: Sequence[SignalSet], start: int) -> np.ndarray | None:
    phi, y = stacked_regressors(sets, [s], start)
    if phi.shape[0] < 10 * s.n_parameters:
        return None
    scale = np.sqrt(np.mean(phi * phi, axis=0))
    scale[scale == 0.0] = 1.0
    sol, _res, rank, _sv = lstsq(phi / scale, y, lapack_driver="gelsd")
    return sol / scale if rank == s.n_parameters else None


def _ref_score(
    s: AxisStructure, theta: np.ndarray, sets: Sequence[SignalSet], start: int, estimator: str
) -> CandidateScore:
    ys, one, free = [], [], []
    for sig in sets:
        phi, y = regressors(sig, s, start)
        yhat = phi @ theta
        e = free_run_errors(yhat - y, s, theta, sig.ts_s, float(np.std(y)) or 1.0)
        ys.append(y)
        one.append(yhat)
        free.append(y + e)
    y_all = np.concatenate(ys)
    return CandidateScore(
        s,
        nrmse_fit_pct(y_all, np.concatenate(one)),
        nrmse_fit_pct(y_all, np.concatenate(free)),
        estimator,
    )


def _ref_iv(
    sets: Sequence[SignalSet], s: AxisStructure, theta0: np.ndarray, start: int
) -> np.ndarray | None:
    theta = theta0
    for _ in range(2):
        phis, zs, ys = [], [], []
        for sig in sets:
            phi, y = regressors(sig, s, start)
            e = free_run_errors(phi @ theta - y, s, theta, sig.ts_s, float(np.std(y)) or 1.0)
            if not np.isfinite(e).all():
                return None
            simulated = output_of(sig, s.axis).copy()
            simulated[start + 1 : start + 1 + y.size] += e
            k = np.arange(start, start + y.size)
            z = phi.copy()
            for i in range(s.output_lags):
                z[:, i] = simulated[k - i]
            phis.append(phi)
            zs.append(z)
            ys.append(y)
        phi_all, z_all, y_all = np.concatenate(phis), np.concatenate(zs), np.concatenate(ys)
        scale = np.sqrt(np.mean(phi_all * phi_all, axis=0))
        scale[scale == 0.0] = 1.0
        zs_, ps_ = z_all / scale, phi_all / scale
        sol, _res, rank, _sv = lstsq(zs_.T @ ps_, zs_.T @ y_all)
        if rank < theta.size:
            return None
        theta = sol / scale
    return theta


def _ref_oe_residual(
    sets: Sequence[SignalSet], s: AxisStructure, start: int
) -> Callable[[np.ndarray], np.ndarray]:
    rows = [regressors(sig, s, start) for sig in sets]

    def residual(theta: np.ndarray) -> np.ndarray:
        out = []
        for (phi, y), sig in zip(rows, sets, strict=True):
            scale = float(np.std(y)) or 1.0
            e = free_run_errors(phi @ theta - y, s, theta, sig.ts_s, scale)
            out.append(np.nan_to_num(e, nan=1e3 * scale))
        return np.concatenate(out)

    return residual


def _ref_oe(
    sets: Sequence[SignalSet], s: AxisStructure, theta0: np.ndarray, start: int
) -> np.ndarray:
    residual = _ref_oe_residual(sets, s, start)
    return least_squares(residual, theta0, x_scale="jac", max_nfev=60).x


def _ref_rank(axis: str, data: SplitData, space: SearchSpace) -> list[RankedCandidate]:
    start = space.history
    scored: list[RankedCandidate] = []
    for s in candidates(axis, space):
        theta = _ref_lstsq(s, data.fit, start)
        if theta is None:
            continue
        sc = _ref_score(s, theta, data.select, start, "lstsq")
        theta_iv = _ref_iv(data.fit, s, theta, start)
        if theta_iv is not None:
            iv = _ref_score(s, theta_iv, data.select, start, "lstsq+iv")
            if iv.select_free_run_pct > sc.select_free_run_pct or not math.isfinite(
                sc.select_free_run_pct
            ):
                sc, theta = iv, theta_iv
        if math.isfinite(sc.select_free_run_pct):
            scored.append(RankedCandidate(sc, theta))
    scored.sort(key=lambda c: -c.score.select_free_run_pct)
    final: list[RankedCandidate] = []
    for i, c in enumerate(scored):
        if i < space.refine_top:
            refined = _ref_oe(data.fit, c.score.structure, c.theta, start)
            oe = _ref_score(
                c.score.structure, refined, data.select, start, c.score.estimator + "+oe"
            )
            if oe.select_free_run_pct > c.score.select_free_run_pct:
                c = RankedCandidate(oe, refined)
        final.append(c)
    return final


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> SplitData:
    """A synthetic 60 s flight at the default noise, split as identification splits it."""
    d = tmp_path_factory.mktemp("fastsearch")
    log = write_log(d / "f", SyntheticFlight(duration_s=60.0, seed=23, torque_z_amp_nm=0.03))
    return identify(load_dataset([log], LoadOptions()), IdentOptions(space=_SPACE)).data


@pytest.mark.parametrize("axis", ["x", "y", "z", "yaw"])
def test_fast_search_ranks_like_the_plain_one(data: SplitData, axis: str) -> None:
    fast = rank_candidates(axis, data, _SPACE)
    plain = _ref_rank(axis, data, _SPACE)
    assert [c.score.structure for c in fast] == [c.score.structure for c in plain]
    assert [c.score.estimator for c in fast] == [c.score.estimator for c in plain]
    # Least squares and IV agree to rounding, amplified by the conditioning of the problem (up
    # to 1e7 for the scaled normal equations of the weakly excited z). Output error agrees to
    # what its own stopping rule resolves: the same cost to a few times its ftol; along flat
    # directions of the cost (z again) the parameters then differ by up to about 1e-3.
    for f, p in zip(fast, plain, strict=True):
        what = f.score.structure.describe()
        off = np.linalg.norm(f.theta - p.theta) / np.linalg.norm(p.theta)
        if f.score.estimator.endswith("+oe"):
            cost = _ref_oe_residual(data.fit, f.score.structure, _SPACE.history)
            assert np.sum(cost(f.theta) ** 2) == pytest.approx(np.sum(cost(p.theta) ** 2), rel=1e-7)
            assert off < 1e-2, what
            pct = 0.01
        else:
            assert off < 1e-5, what
            pct = 1e-5
        assert f.score.select_free_run_pct == pytest.approx(p.score.select_free_run_pct, abs=pct)
        assert f.score.select_one_step_pct == pytest.approx(p.score.select_one_step_pct, abs=pct)
    # The search keeps lstsq and IV for most candidates and refines the best by output error.
    assert sum(c.score.estimator.endswith("+oe") for c in fast) <= _SPACE.refine_top
    # Hence the same choice.
    summary = search_axis(axis, data, _SPACE)
    assert summary is not None
    best, chosen = choose([c.score for c in plain], summary.tolerance)
    assert summary.chosen.structure == chosen.structure
    assert summary.chosen.estimator == chosen.estimator
    assert summary.best.structure == best.structure


def test_the_grid_exercises_every_estimator(data: SplitData) -> None:
    kinds = {c.score.estimator for axis in ("x", "y") for c in rank_candidates(axis, data, _SPACE)}
    assert {"lstsq", "lstsq+iv"} <= kinds
    assert any(k.endswith("+oe") for k in kinds)


def test_a_bank_regression_is_the_plain_one(data: SplitData) -> None:
    grid = candidates("x", _SPACE)
    bank = RegressorBank(data.fit, grid, _SPACE.history)
    for s in (grid[0], grid[len(grid) // 2], grid[-1]):
        got = bank.regression(s)
        want = regression_of(data.fit, s, _SPACE.history)
        assert np.array_equal(got.phi, want.phi)
        assert np.array_equal(got.y, want.y)
        assert np.array_equal(got.t_s, want.t_s)
        assert np.array_equal(got.y_scales, want.y_scales)
        assert np.allclose(got.gram, want.gram, rtol=1e-12, atol=0.0)
        assert np.allclose(got.phi_t_y, want.phi_t_y, rtol=1e-12, atol=1e-12)
        plain = solve(*stacked_regressors(data.fit, [s], _SPACE.history))
        shared = bank.solve(s)
        assert shared.rank == plain.rank and shared.n_rows == plain.n_rows
        assert np.allclose(shared.theta, plain.theta, rtol=1e-9, atol=1e-12)
        assert shared.residual_rms == pytest.approx(plain.residual_rms, rel=1e-9)
        assert shared.condition == pytest.approx(plain.condition, rel=1e-6)


def test_batched_free_runs_equal_one_run_per_stretch() -> None:
    rng = np.random.default_rng(5)
    s = AxisStructure("x", 2, ("vel_err", "pos_err"), ("force_b_x", "torque_b_y"), 1, 0)
    theta = np.array([1.2, -0.3, -2.0, -4.0, 0.1, 0.2])
    lengths = [40, 7, 25]
    eps = rng.normal(size=sum(lengths))
    scales = np.array([1.0, 0.5, 2.0])
    blocks = Blocks.of(lengths)
    got = free_run_blocks(eps, blocks, s, theta, 0.01, scales)
    starts = np.cumsum([0, *lengths])
    want = np.concatenate(
        [
            free_run_errors(eps[a:b], s, theta, 0.01, sc)
            for a, b, sc in zip(starts[:-1], starts[1:], scales, strict=True)
        ]
    )
    assert np.array_equal(got, want)
    # An unstable model diverges in the long stretch only: that one is NaN, the others stay.
    unstable = theta.copy()
    unstable[0] = 1.9
    unstable[1] = 0.0
    scales = np.array([1e-9, 1.0, 1e6])
    got = free_run_blocks(eps, blocks, s, unstable, 0.01, scales)
    assert np.isnan(got[:40]).all() and np.isfinite(got[40:]).all()
    want = [
        free_run_errors(eps[a:b], s, unstable, 0.01, sc)
        for a, b, sc in zip(starts[:-1], starts[1:], scales, strict=True)
    ]
    assert np.isnan(want[0]).all()
    assert np.array_equal(got[40:], np.concatenate(want[1:]))


def test_shifts_stay_inside_their_stretch() -> None:
    blocks = Blocks.of([3, 2])
    shifted = blocks.shifted(np.arange(1.0, 6.0), 1)
    assert shifted.tolist() == [0.0, 1.0, 2.0, 0.0, 4.0]
    assert blocks.stacked(blocks.padded(np.arange(5.0))).tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ValueError):
        Blocks.of([3, 0])
