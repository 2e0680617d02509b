"""One structure's regression over several stretches, and a bank of columns for a whole grid.

A :class:`Regression` holds the rows of :func:`~uavarm.host.ident.structure.regressors` of every
stretch stacked (stretch after stretch, :class:`Blocks` says where each one lies), with what
least squares, instrumental variables, output error and the free-run score need of them: the
per-stretch output scales, ``Φ^T Φ``, ``Φ^T y`` and the column RMS used for scaling.

The structure search fits hundreds of structures of one axis on the same target rows (a common
start index), and every regressor column any of them uses is one of a few dozen: the output at
lags 0..2, the feedback terms, each wrench input at lags 0..12, the bias. A
:class:`RegressorBank` builds those columns once per role (fit, select), with ``Φ^T Φ`` and one
QR factorisation of the scaled matrix; a structure's regression is then a column selection, and
its least-squares solution a solve with the selected columns of ``R`` (``Φ_S = Q R_S``, so
``|Φ_S θ - y|^2 = |R_S θ - Q^T y|^2 + |y - Q Q^T y|^2``): the same minimiser, singular values and
rank decision as a solve on ``Φ_S`` itself, at the cost of a few dozen rows instead of thousands.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import lstsq, qr

from uavarm.host.ident.arrays import FloatArray
from uavarm.host.ident.fit import LstsqResult
from uavarm.host.ident.signals import SignalSet
from uavarm.host.ident.structure import AxisStructure, feedback_of, output_of, regressors

IndexArray = npt.NDArray[np.intp]


@dataclass(frozen=True, eq=False)
class Blocks:
    """Where each stretch's rows lie in a stacked array, and a padded layout for batch filters.

    Stretch ``b`` holds rows ``starts[b] .. starts[b] + lengths[b] - 1``. ``padded_index`` maps
    the stacked rows into a ``(count, longest)`` array, row-major (stretch ``b`` in row ``b``,
    from column 0, zeros after its end); ``position`` is each row's index inside its stretch.
    """

    lengths: IndexArray
    starts: IndexArray
    longest: int
    padded_index: IndexArray
    position: IndexArray

    @classmethod
    def of(cls, lengths: Iterable[int]) -> Blocks:
        """Layout of stretches of these lengths (each at least one row).

        Raises
        ------
        ValueError
            For an empty stretch or none at all.
        """
        n = np.asarray(list(lengths), dtype=np.intp)
        if n.size == 0 or (n <= 0).any():
            raise ValueError("blocks need at least one stretch, each with at least one row")
        starts = np.concatenate(([0], np.cumsum(n)[:-1])).astype(np.intp)
        longest = int(n.max())
        position = np.arange(int(n.sum()), dtype=np.intp) - np.repeat(starts, n)
        padded = np.repeat(np.arange(n.size, dtype=np.intp) * longest, n) + position
        return cls(n, starts, longest, padded, position)

    @property
    def count(self) -> int:
        """Number of stretches."""
        return int(self.lengths.size)

    @property
    def rows(self) -> int:
        """Number of rows of all stretches."""
        return int(self.position.size)

    def padded(self, values: FloatArray) -> FloatArray:
        """Return stacked ``values`` as a ``(count, longest)`` array, zeros after each end."""
        out = np.zeros(self.count * self.longest)
        out[self.padded_index] = values
        return out.reshape(self.count, self.longest)

    def stacked(self, padded: FloatArray) -> FloatArray:
        """Return the rows of a ``(count, longest)`` array that belong to the stretches."""
        out: FloatArray = padded.reshape(-1)[self.padded_index]
        return out

    def per_row(self, per_block: FloatArray) -> FloatArray:
        """Return a per-stretch value repeated for each of its rows."""
        out: FloatArray = np.repeat(per_block, self.lengths)
        return out

    def shifted(self, values: FloatArray, lag: int) -> FloatArray:
        """Return ``values`` delayed by ``lag`` rows inside each stretch (zeros at its start)."""
        out = np.zeros_like(values)
        if lag < values.shape[0]:
            out[lag:] = values[: values.shape[0] - lag]
        out[self.position < lag] = 0.0
        return out


def output_scale(y: FloatArray) -> float:
    """Scale of one stretch's targets for the divergence test: their std, or 1 if constant."""
    return float(np.std(y)) or 1.0


def column_rms(phi: FloatArray) -> FloatArray:
    """RMS of each column, 1 for an all-zero one (the scaling of :func:`fit.solve`)."""
    scale: FloatArray = np.sqrt(np.mean(phi * phi, axis=0))
    scale[scale == 0.0] = 1.0
    return scale


@dataclass(frozen=True, eq=False)
class Regression:
    """Rows of one structure over several stretches, stacked, with their normal-equation parts."""

    structure: AxisStructure
    phi: FloatArray  # (rows, n_parameters), structure.parameter_names() order
    y: FloatArray  # (rows,) the targets y(k+1)
    t_s: FloatArray  # (rows,) time of each target
    blocks: Blocks
    y_scales: FloatArray  # (stretches,) output_scale of each stretch's targets
    ts_s: float
    gram: FloatArray  # phi^T phi
    phi_t_y: FloatArray  # phi^T y
    scale: FloatArray  # column_rms(phi)

    @property
    def rows(self) -> int:
        """Number of target rows."""
        return int(self.y.shape[0])


def _ts_of(sets: Sequence[SignalSet]) -> float:
    ts = {s.ts_s for s in sets}
    if len(ts) > 1:
        raise ValueError(f"stretches with different sample periods: {sorted(ts)}")
    return sets[0].ts_s if sets else 0.0


def regression_of(
    sets: Sequence[SignalSet], s: AxisStructure, start: int | None = None
) -> Regression:
    """Stack :func:`regressors` of every set with rows (``start`` None: ``s.history``).

    Raises
    ------
    ValueError
        When no set has a row, or the sets have different sample periods.
    """
    k0 = s.history if start is None else start
    phis: list[FloatArray] = []
    ys: list[FloatArray] = []
    ts: list[FloatArray] = []
    for sig in sets:
        phi, y = regressors(sig, s, k0)
        if y.size == 0:
            continue
        phis.append(phi)
        ys.append(y)
        ts.append(sig.t_s[k0 + 1 : k0 + 1 + y.size])
    if not ys:
        raise ValueError("no samples to evaluate")
    phi_all = np.concatenate(phis)
    y_all = np.concatenate(ys)
    return Regression(
        structure=s,
        phi=phi_all,
        y=y_all,
        t_s=np.concatenate(ts),
        blocks=Blocks.of(y.size for y in ys),
        y_scales=np.array([output_scale(y) for y in ys]),
        ts_s=_ts_of(sets),
        gram=phi_all.T @ phi_all,
        phi_t_y=phi_all.T @ y_all,
        scale=column_rms(phi_all),
    )


@dataclass(frozen=True)
class Column:
    """One regressor column: an output lag, a feedback term, a lagged input, or the bias."""

    kind: str  # "output", "feedback", "input", "bias"
    name: str = ""
    lag: int = 0


def columns_of(s: AxisStructure) -> tuple[Column, ...]:
    """Return the columns of ``s`` in parameter order (as :func:`regressors` lays them out)."""
    cols = [Column("output", "", i) for i in range(s.output_lags)]
    cols += [Column("feedback", f) for f in s.feedback]
    for u in s.inputs:
        cols += [Column("input", u, s.delay + i) for i in range(s.input_lags)]
    if s.bias:
        cols.append(Column("bias"))
    return tuple(cols)


def _column_values(sig: SignalSet, axis: str, c: Column, k: IndexArray) -> FloatArray:
    if c.kind == "output":
        return output_of(sig, axis)[k - c.lag]
    if c.kind == "feedback":
        return feedback_of(sig, axis, c.name)[k]
    if c.kind == "input":
        return sig.channel(c.name)[k - c.lag]
    return np.ones(k.size)


class RegressorBank:
    """Every column of a grid of structures of one axis over the same rows (see the module doc).

    Parameters
    ----------
    sets
        The stretches (e.g. the fit chunks).
    structures
        The grid; every one must belong to the same axis and have a history of at most
        ``start``.
    start
        The common start index: rows ``k = start .. n-2`` of each stretch predict ``y(k+1)``.

    Raises
    ------
    ValueError
        For structures of several axes, a history above ``start``, non-finite data, no row at
        all, or sets with different sample periods.
    """

    def __init__(
        self, sets: Sequence[SignalSet], structures: Sequence[AxisStructure], start: int
    ) -> None:
        axes = {s.axis for s in structures}
        if len(axes) != 1:
            raise ValueError(f"a bank holds one axis, not {sorted(axes)}")
        (axis,) = axes
        if any(s.history > start for s in structures):
            raise ValueError(f"start {start} is below a structure's history")
        columns: dict[Column, int] = {}
        self._index: dict[AxisStructure, IndexArray] = {}
        for s in structures:
            cols = columns_of(s)
            for c in cols:
                columns.setdefault(c, len(columns))
            self._index[s] = np.array([columns[c] for c in cols], dtype=np.intp)
        self.axis = axis
        self.start = start
        self.columns = tuple(columns)
        blocks_phi: list[FloatArray] = []
        ys: list[FloatArray] = []
        ts: list[FloatArray] = []
        for sig in sets:
            n = output_of(sig, axis).shape[0]
            if n - 1 - start <= 0:
                continue
            k = np.arange(start, n - 1)
            blocks_phi.append(np.column_stack([_column_values(sig, axis, c, k) for c in columns]))
            ys.append(output_of(sig, axis)[k + 1])
            ts.append(sig.t_s[k + 1])
        if not ys:
            raise ValueError("no samples to evaluate")
        self.phi = np.concatenate(blocks_phi)
        self.y = np.concatenate(ys)
        if not (np.isfinite(self.phi).all() and np.isfinite(self.y).all()):
            raise ValueError("non-finite values in the regression data")
        self.t_s = np.concatenate(ts)
        self.blocks = Blocks.of(y.size for y in ys)
        self.y_scales = np.array([output_scale(y) for y in ys])
        self.ts_s = _ts_of(sets)
        self.gram = self.phi.T @ self.phi
        self.phi_t_y = self.phi.T @ self.y
        self.scale = column_rms(self.phi)
        # One economic QR of the scaled columns serves every structure's least squares.
        q, self._r = qr(self.phi / self.scale, mode="economic")
        self._qty = q.T @ self.y
        self._outside_sq = max(float(self.y @ self.y - self._qty @ self._qty), 0.0)

    @property
    def rows(self) -> int:
        """Number of target rows."""
        return int(self.y.shape[0])

    def index(self, s: AxisStructure) -> IndexArray:
        """Bank columns of ``s`` in its parameter order.

        Raises
        ------
        KeyError
            When ``s`` is not one of the bank's structures.
        """
        return self._index[s]

    def regression(self, s: AxisStructure) -> Regression:
        """Return the regression of ``s`` (equal to :func:`regression_of` on the bank's sets)."""
        idx = self.index(s)
        return Regression(
            structure=s,
            phi=self.phi[:, idx],
            y=self.y,
            t_s=self.t_s,
            blocks=self.blocks,
            y_scales=self.y_scales,
            ts_s=self.ts_s,
            gram=self.gram[np.ix_(idx, idx)],
            phi_t_y=self.phi_t_y[idx],
            scale=self.scale[idx],
        )

    def solve(self, s: AxisStructure) -> LstsqResult:
        """Least squares of ``s`` as :func:`fit.solve` computes it, from the shared QR.

        Raises
        ------
        ValueError
            With fewer rows than parameters.
        """
        idx = self.index(s)
        p = idx.size
        if self.rows < p:
            raise ValueError(f"{self.rows} equations for {p} parameters")
        r_s = self._r[:, idx]
        sol, _res, rank, sv = lstsq(r_s, self._qty, lapack_driver="gelsd")
        theta = np.asarray(sol / self.scale[idx], dtype=np.float64)
        inside = self._qty - r_s @ sol
        resid_sq = self._outside_sq + float(inside @ inside)
        return LstsqResult(
            theta=theta,
            rank=int(rank),
            n_rows=self.rows,
            condition=float(sv[0] / sv[-1]) if sv[-1] > 0.0 else float("inf"),
            residual_rms=float(np.sqrt(resid_sq / self.rows)),
        )
