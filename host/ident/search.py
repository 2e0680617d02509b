"""Structure search: more output and input lags, an input delay, feedback and bias terms.

Every candidate of the grid is fitted by least squares on the ``fit`` chunks, re-estimated by
instrumental variables (:mod:`uavarm.host.ident.iv`, robust to output noise) and scored by its
free-run fit % on the ``select`` chunks (the free run is what prediction does; a one-step
score flatters models with strong output lags); it keeps the better of the two. The best
``refine_top`` are then refined by output error (:mod:`uavarm.host.ident.oe`) on the same
``fit`` chunks and scored again, again keeping the better. All candidates are evaluated on the same
target samples (a common start index), so their scores compare. Among the candidates within
``tolerance`` of the best, the one with the fewest parameters wins (then the higher
score): extra lags that buy less than the tolerance are noise fitting.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.evaluate import predict_regression
from uavarm.host.ident.fit import solve
from uavarm.host.ident.iv import iv_estimate
from uavarm.host.ident.model import CandidateScore, SearchSummary
from uavarm.host.ident.oe import output_error_estimate
from uavarm.host.ident.regression import Regression, RegressorBank
from uavarm.host.ident.signals import SignalSet
from uavarm.host.ident.split import SplitData
from uavarm.host.ident.structure import AXIS_INPUTS, AxisStructure, stacked_regressors

_DEFAULT_FEEDBACK: Mapping[str, tuple[tuple[str, ...], ...]] = {
    "x": (("vel_err",), ("vel_err", "pos_err")),
    "y": (("vel_err",), ("vel_err", "pos_err")),
    "z": (("vel_err",), ("vel_err", "pos_err")),
    "yaw": (("ang_err",),),
}


@dataclass(frozen=True)
class SearchSpace:
    """The grid of structures tried per axis, and how many are refined by output error."""

    max_output_lags: int = 3
    max_input_lags: int = 3
    max_delay: int = 10
    bias: tuple[bool, ...] = (False, True)
    feedback: Mapping[str, tuple[tuple[str, ...], ...]] = field(
        default_factory=lambda: dict(_DEFAULT_FEEDBACK)
    )
    refine_top: int = 12

    def __post_init__(self) -> None:
        if self.max_output_lags < 1 or self.max_input_lags < 1 or self.max_delay < 0:
            raise ValueError("max lags must be >= 1 and max_delay >= 0")
        if self.refine_top < 0:
            raise ValueError("refine_top must be >= 0")

    @property
    def history(self) -> int:
        """The common start index: the longest history of any candidate."""
        return max(self.max_output_lags - 1, self.max_delay + self.max_input_lags - 1)


def candidates(axis: str, space: SearchSpace) -> list[AxisStructure]:
    """Every structure of the grid for ``axis``."""
    return [
        AxisStructure(axis, na, fb, AXIS_INPUTS[axis], nb, nk, bias)
        for na, nb, nk, fb, bias in itertools.product(
            range(1, space.max_output_lags + 1),
            range(1, space.max_input_lags + 1),
            range(space.max_delay + 1),
            space.feedback[axis],
            space.bias,
        )
    ]


def fit_lstsq(
    s: AxisStructure, sets: Sequence[SignalSet], start: int | None = None
) -> FloatArray | None:
    """Least-squares parameters of ``s`` on ``sets``; None when the data do not determine them."""
    phi, y = stacked_regressors(sets, [s], start)
    if phi.shape[0] < 10 * s.n_parameters:
        return None
    sol = solve(phi, y)
    return sol.theta if sol.full_rank else None


def _bank_lstsq(bank: RegressorBank, s: AxisStructure) -> FloatArray | None:
    """:func:`fit_lstsq` of ``s`` on the bank's sets and start, from the bank's QR."""
    if bank.rows < 10 * s.n_parameters:
        return None
    sol = bank.solve(s)
    return sol.theta if sol.full_rank else None


def _score(reg: Regression, theta: FloatArray, estimator: str) -> CandidateScore:
    pred = predict_regression(reg, theta)
    return CandidateScore(reg.structure, pred.one_step_fit_pct, pred.free_run_fit_pct, estimator)


@dataclass(frozen=True, eq=False)
class RankedCandidate:
    """A candidate's select score and the parameters it was scored with."""

    score: CandidateScore
    theta: FloatArray


def choose(
    scores: Sequence[CandidateScore], tolerance: float, floor_pct: float = 0.01
) -> tuple[CandidateScore, CandidateScore]:
    """Best-scoring candidate and the chosen (most parsimonious within the tolerance) one.

    A candidate is near the best when its unexplained part, 100 - fit %, exceeds the best's by
    at most the fraction ``tolerance`` plus ``floor_pct`` points (0.3 points at a fit of 90 %;
    the floor keeps rounding-level differences of near-perfect fits from counting).
    """
    best = max(scores, key=lambda c: c.select_free_run_pct)
    allowed = (100.0 - best.select_free_run_pct) * (1.0 + tolerance) + floor_pct
    near = [c for c in scores if 100.0 - c.select_free_run_pct <= allowed]
    chosen = min(near, key=lambda c: (c.structure.n_parameters, -c.select_free_run_pct))
    return best, chosen


def rank_candidates(axis: str, data: SplitData, space: SearchSpace) -> list[RankedCandidate]:
    """Fit and score every candidate of the grid (see the module docstring).

    Returns the candidates that could be fitted, in the order of their least-squares or IV
    score (best first), the best ``space.refine_top`` of them refined by output error where
    that scored better. The grid's columns are built once per role (:class:`RegressorBank`)
    and one QR of the fit columns serves every candidate's least squares.
    """
    start = space.history
    grid = candidates(axis, space)
    if all(sig.n - 1 - start <= 0 for sig in data.fit):
        return []  # no row to fit on: no candidate is determined
    fit = RegressorBank(data.fit, grid, start)
    select = RegressorBank(data.select, grid, start)
    scored: list[RankedCandidate] = []
    for s in grid:
        theta = _bank_lstsq(fit, s)
        if theta is None:
            continue
        on_select = select.regression(s)
        sc = _score(on_select, theta, "lstsq")
        theta_iv = iv_estimate(fit.regression(s), theta)
        if theta_iv is not None:
            iv = _score(on_select, theta_iv, "lstsq+iv")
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
            refined = output_error_estimate(fit.regression(c.score.structure), c.theta)
            oe = _score(select.regression(c.score.structure), refined, c.score.estimator + "+oe")
            if oe.select_free_run_pct > c.score.select_free_run_pct:
                c = RankedCandidate(oe, refined)
        final.append(c)
    return final


def search_axis(
    axis: str, data: SplitData, space: SearchSpace, tolerance: float = 0.03, keep_top: int = 8
) -> SearchSummary | None:
    """Search the grid for one axis; None when no candidate could be fitted."""
    final = [c.score for c in rank_candidates(axis, data, space)]
    if not final:
        return None
    best, chosen = choose(final, tolerance)
    top = tuple(sorted(final, key=lambda c: -c.select_free_run_pct)[:keep_top])
    return SearchSummary(
        axis=axis,
        criterion=(
            "free-run NRMSE fit % on the select chunks (least squares or instrumental "
            f"variables, the best {space.refine_top} refined by output error); fewest "
            "parameters with an "
            f"unexplained part within {100.0 * tolerance:g} % of the best's"
        ),
        tolerance=tolerance,
        candidates=len(candidates(axis, space)),
        best=best,
        chosen=chosen,
        top=top,
    )
