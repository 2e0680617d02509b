"""The model file: JSON with a format version, units, frames, structures, fits and the logs.

:func:`model_to_dict` / :func:`save_model` write it; :func:`model_from_dict` /
:func:`load_model` read it back and validate every field, raising :class:`ModelFileError` with
the offending key. A fit that diverged (``-inf``) is stored as ``null``.

Beyond the format, :func:`check_model` refuses a model no correction may run on (each limit
below says why it is where it is):

- ``ts_s`` within :data:`TS_RANGE_S` (1 ms .. 1 s): the telemetry comes at 100 Hz; a sample
  time far below it makes the prediction horizons millions of steps long (``ts_s = 1e-9`` ran
  out of memory), far above it cannot describe a disturbance that lasts a second or two;
- lags and delays within :data:`MAX_LAGS` and :data:`MAX_DELAY_S` (the structure search tries
  up to 3 lags and 10 samples of delay; the state grows with each);
- every identified system stable: the poles of the output recursion (the roots of
  ``z^na - a1 z^(na-1) - ... - a_na``, :func:`numpy.roots`) strictly inside the unit circle,
  and the closed-loop state-space form the predictions run (:mod:`uavarm.host.predict`) with
  no eigenvalue outside it (an integrator at exactly 1 is the position a model without a
  position term leaves open);
- every coefficient finite and within :data:`MAX_COEFFICIENT` (a physical one is far smaller:
  see its comment);
- the identified q within :data:`Q_RANGE_RAD_PER_MPS2` (q is 1 / (T/m); see its comment).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.host.ident.errors import ModelFileError
from uavarm.host.ident.model import (
    AxisModel,
    AxisQuality,
    CandidateScore,
    DisturbanceModel,
    LogRef,
    QEstimate,
    SearchSummary,
    ThesisModels,
)
from uavarm.host.ident.savgol import DERIVATIVE_SOURCES, SgSettings
from uavarm.host.ident.structure import AXES, OUTPUT_NAMES, OUTPUT_UNITS, AxisStructure
from uavarm.host.predict.statespace import realize

FORMAT = "uavarm-disturbance-model"
FORMAT_VERSION = 1

UNITS = {
    "ts_s": "s",
    "acc_h_x, acc_h_y, acc_h_z": "m/s^2 (outputs of x, y, z)",
    "yaw_rate": "rad/s (output of yaw)",
    "vel_err": "m/s",
    "pos_err": "m",
    "ang_err": "rad",
    "force_b_*": "N",
    "torque_b_*": "N m",
    "q_rad_per_mps2": "rad per m/s^2",
    "fit_pct": "percent, NRMSE fit 100 (1 - |y - yhat| / |y - mean y|)",
    "one_step_residual_rms": "units of the axis output",
}
FRAMES = {
    "W": "world, ENU, z up",
    "B": "UAV body, x forward, y left, z up; the arm's wrench is in B, torque about B's origin",
    "H": "heading: W turned by yaw about z; outputs and errors of x, y, z are in H",
    "attitude": "Z-Y-X Euler angles (yaw, pitch, roll), R_WB = Rz(yaw) Ry(pitch) Rx(roll)",
}


# Sample time of a usable model (s). The firmware sends telemetry at 100 Hz; see the docstring.
TS_RANGE_S = (1e-3, 1.0)
# Output and input lags of a usable structure, and its longest input delay (s).
MAX_LAGS = 16
MAX_DELAY_S = 1.0
# Largest |coefficient| accepted. A physical one is far smaller at any ts in TS_RANGE_S: the
# output recursion's a_i are bounded by stability (|a_i| <= C(na, i) <= 2^16); a force gain
# b is the next sample's acceleration per N, 1/m for a vehicle of m kg (5 for 0.2 kg); a
# torque gain, the next yaw rate per N m, is ts / J_zz (1 for ts = 1 ms, J_zz = 1e-3 kg m^2);
# a feedback gain c, the next acceleration per m/s or m of error, is a control gain times
# ts (below 100 for any loop a multicopter flies). 1e4 is 100 times the largest of these.
MAX_COEFFICIENT = 1e4
# q = 1 / (T/m): hovering, the thrust acceleration T/m is g, so q = 1/g (0.102 rad per m/s^2);
# the thesis's closed-loop tuning found 1/6.35 (1.5/g). A factor 4 either way spans any
# multicopter's thrust-to-weight ratio (none flies on less than g/4 of thrust acceleration or
# turns more than 4 g into tilt); outside it, q is a fit that went wrong.
Q_RANGE_RAD_PER_MPS2 = (0.25 / 9.80665, 4.0 / 9.80665)
# Eigenvalues of the closed-loop form may reach the unit circle by this much (rounding of the
# integrator at exactly 1).
_UNIT_CIRCLE_TOL = 1e-9


def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _structure_dict(s: AxisStructure) -> dict[str, Any]:
    return {
        "axis": s.axis,
        "output": OUTPUT_NAMES[s.axis],
        "output_unit": OUTPUT_UNITS[s.axis],
        "output_lags": s.output_lags,
        "feedback": list(s.feedback),
        "inputs": list(s.inputs),
        "input_lags": s.input_lags,
        "delay": s.delay,
        "delay_s_per_sample": "delay x ts_s",
        "bias": s.bias,
    }


def _quality_dict(q: AxisQuality | None) -> dict[str, Any] | None:
    if q is None:
        return None
    return {
        "one_step_fit_pct": _num(q.one_step_fit_pct),
        "free_run_fit_pct": _num(q.free_run_fit_pct),
        "one_step_residual_rms": q.one_step_residual_rms,
        "samples": q.samples,
        "data": q.data,
    }


def _axis_dict(m: AxisModel | None) -> dict[str, Any] | None:
    if m is None:
        return None
    return {
        "structure": _structure_dict(m.structure),
        "parameter_names": list(m.structure.parameter_names()),
        "parameters": list(m.parameters),
        "estimator": m.estimator,
        "fit": _quality_dict(m.quality),
    }


def _score_dict(c: CandidateScore) -> dict[str, Any]:
    return {
        "structure": _structure_dict(c.structure),
        "select_one_step_pct": _num(c.select_one_step_pct),
        "select_free_run_pct": _num(c.select_free_run_pct),
        "estimator": c.estimator,
    }


def model_to_dict(m: DisturbanceModel, generator: str = "uavarm identify") -> dict[str, Any]:
    """Return the JSON-ready content of a model file."""
    sg = m.sg
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "generator": generator,
        "created_utc": m.created_utc,
        "units": UNITS,
        "frames": FRAMES,
        "ts_s": m.ts_s,
        "savgol": {
            "window": sg.window,
            "order": sg.order,
            "window_s": sg.window_s,
            "cutoff_hz": sg.cutoff_hz,
            "derivatives_from": sg.derivatives_from,
            "chosen_by": sg.chosen_by,
        },
        "wrench_source": m.wrench_source,
        "split": dict(m.split),
        "axes": {a: _axis_dict(am) for a, am in m.axes.items()},
        "skipped": dict(m.skipped),
        "thesis": {
            "shared_xy": None
            if m.thesis.shared_xy is None
            else {
                "parameter_names": ["p1", "p2", "p3", "p4"],
                "meaning": "eq. 42: acc(k+1) = p1 acc(k) + p2 vel_err(k) + p3 F(k) + p4 M(k); "
                "x: F = force_b_x, M = torque_b_y; y: F = force_b_y, M = torque_b_x",
                "parameters": list(m.thesis.shared_xy),
                "fit": {a: _quality_dict(q) for a, q in m.thesis.shared_fit.items()},
            },
            "x": _axis_dict(m.thesis.x),
            "y": _axis_dict(m.thesis.y),
            "yaw": _axis_dict(m.thesis.yaw),
        },
        "q": None
        if m.q is None
        else {
            "q_rad_per_mps2": m.q.q_rad_per_mps2,
            "per_axis": dict(m.q.per_axis),
            "fit_pct": _num(m.q.fit_pct),
            "samples": m.q.samples,
            "thesis_value": m.q.thesis_value,
            "physical_value": m.q.physical_value,
        },
        "search": {
            a: {
                "criterion": s.criterion,
                "tolerance": s.tolerance,
                "candidates": s.candidates,
                "best": _score_dict(s.best),
                "chosen": _score_dict(s.chosen),
                "top": [_score_dict(c) for c in s.top],
            }
            for a, s in m.search.items()
        },
        "logs": [
            {
                "path": r.path,
                "sha256": r.sha256,
                "samples": r.samples,
                "duration_s": r.duration_s,
                "flight": dict(r.flight),
                "notes": list(r.notes),
            }
            for r in m.logs
        ],
    }


def save_model(m: DisturbanceModel, path: str | Path, generator: str = "uavarm identify") -> Path:
    """Write the model file atomically (a reader never sees half a file)."""
    out = Path(path)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(model_to_dict(m, generator), indent=2, allow_nan=False) + "\n")
    os.replace(tmp, out)
    return out


# ---------------------------------------------------------------------------------- reading


def _get(d: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(d, Mapping):
        raise ModelFileError(f"{where}: expected an object")
    if key not in d:
        raise ModelFileError(f"{where}: missing key {key!r}")
    return d[key]


def _float(x: Any, where: str, finite: bool = True) -> float:
    if x is None and not finite:
        return -math.inf
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise ModelFileError(f"{where}: expected a number, got {x!r}")
    v = float(x)
    if finite and not math.isfinite(v):
        raise ModelFileError(f"{where}: not a finite number")
    return v


def _int(x: Any, where: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int):
        raise ModelFileError(f"{where}: expected an integer, got {x!r}")
    return x


def _str(x: Any, where: str) -> str:
    if not isinstance(x, str):
        raise ModelFileError(f"{where}: expected a string, got {x!r}")
    return x


def _str_list(x: Any, where: str) -> tuple[str, ...]:
    if not isinstance(x, list):
        raise ModelFileError(f"{where}: expected a list")
    return tuple(_str(v, f"{where}[{i}]") for i, v in enumerate(x))


def _structure(d: Any, where: str) -> AxisStructure:
    bias = _get(d, "bias", where)
    if not isinstance(bias, bool):
        raise ModelFileError(f"{where}.bias: expected true or false")
    try:
        return AxisStructure(
            axis=_str(_get(d, "axis", where), f"{where}.axis"),
            output_lags=_int(_get(d, "output_lags", where), f"{where}.output_lags"),
            feedback=_str_list(_get(d, "feedback", where), f"{where}.feedback"),
            inputs=_str_list(_get(d, "inputs", where), f"{where}.inputs"),
            input_lags=_int(_get(d, "input_lags", where), f"{where}.input_lags"),
            delay=_int(_get(d, "delay", where), f"{where}.delay"),
            bias=bias,
        )
    except ValueError as exc:
        if isinstance(exc, ModelFileError):
            raise
        raise ModelFileError(f"{where}: {exc}") from exc


def _quality(d: Any, where: str) -> AxisQuality | None:
    if d is None:
        return None
    return AxisQuality(
        one_step_fit_pct=_float(
            _get(d, "one_step_fit_pct", where), f"{where}.one_step_fit_pct", False
        ),
        free_run_fit_pct=_float(
            _get(d, "free_run_fit_pct", where), f"{where}.free_run_fit_pct", False
        ),
        one_step_residual_rms=_float(
            _get(d, "one_step_residual_rms", where), f"{where}.one_step_residual_rms"
        ),
        samples=_int(_get(d, "samples", where), f"{where}.samples"),
        data=_str(_get(d, "data", where), f"{where}.data"),
    )


def _axis(d: Any, where: str) -> AxisModel | None:
    if d is None:
        return None
    s = _structure(_get(d, "structure", where), f"{where}.structure")
    names = _str_list(_get(d, "parameter_names", where), f"{where}.parameter_names")
    if names != s.parameter_names():
        raise ModelFileError(
            f"{where}.parameter_names: {list(names)} do not match the structure "
            f"({list(s.parameter_names())})"
        )
    raw = _get(d, "parameters", where)
    if not isinstance(raw, list) or len(raw) != len(names):
        raise ModelFileError(f"{where}.parameters: expected {len(names)} numbers")
    params = tuple(_float(v, f"{where}.parameters[{i}]") for i, v in enumerate(raw))
    estimator = _str(_get(d, "estimator", where), f"{where}.estimator")
    return AxisModel(s, params, _quality(_get(d, "fit", where), f"{where}.fit"), estimator)


def _score(d: Any, where: str) -> CandidateScore:
    return CandidateScore(
        _structure(_get(d, "structure", where), f"{where}.structure"),
        _float(_get(d, "select_one_step_pct", where), f"{where}.select_one_step_pct", False),
        _float(_get(d, "select_free_run_pct", where), f"{where}.select_free_run_pct", False),
        _str(_get(d, "estimator", where), f"{where}.estimator"),
    )


def model_from_dict(d: Any, where: str = "model") -> DisturbanceModel:
    """Validate and convert a model file's content.

    Raises
    ------
    ModelFileError
        On a wrong format, an unsupported version or any malformed field.
    """
    fmt = _get(d, "format", where)
    if fmt != FORMAT:
        raise ModelFileError(f"{where}: not a disturbance model (format {fmt!r}, want {FORMAT!r})")
    version = _get(d, "format_version", where)
    if version != FORMAT_VERSION:
        raise ModelFileError(
            f"{where}: format_version {version!r} is not supported (this uavarm reads "
            f"{FORMAT_VERSION}); re-run uavarm identify"
        )
    ts_s = _float(_get(d, "ts_s", where), f"{where}.ts_s")
    if ts_s <= 0.0:
        raise ModelFileError(f"{where}.ts_s must be positive")
    sgd = _get(d, "savgol", where)
    derivatives_from = _str(_get(sgd, "derivatives_from", "savgol"), "savgol.derivatives_from")
    if derivatives_from not in DERIVATIVE_SOURCES:
        raise ModelFileError(f"savgol.derivatives_from must be one of {DERIVATIVE_SOURCES}")
    sg = SgSettings(
        window=_int(_get(sgd, "window", "savgol"), "savgol.window"),
        order=_int(_get(sgd, "order", "savgol"), "savgol.order"),
        ts_s=ts_s,
        cutoff_hz=_float(_get(sgd, "cutoff_hz", "savgol"), "savgol.cutoff_hz"),
        derivatives_from=derivatives_from,
        chosen_by=_str(_get(sgd, "chosen_by", "savgol"), "savgol.chosen_by"),
    )
    if sg.window < 5 or sg.window % 2 == 0 or not 2 <= sg.order < sg.window - 1:
        raise ModelFileError("savgol: window must be odd >= 5 and order in [2, window - 2]")

    axes_d = _get(d, "axes", where)
    if not isinstance(axes_d, Mapping) or not axes_d:
        raise ModelFileError(f"{where}.axes: expected a non-empty object")
    axes: dict[str, AxisModel] = {}
    for name, ad in axes_d.items():
        if name not in AXES:
            raise ModelFileError(f"{where}.axes: unknown axis {name!r}")
        am = _axis(ad, f"axes.{name}")
        if am is None or am.axis != name:
            raise ModelFileError(f"axes.{name}: missing, or its structure is for another axis")
        axes[name] = am

    th = _get(d, "thesis", where)
    shared_d = _get(th, "shared_xy", "thesis")
    shared: tuple[float, ...] | None = None
    shared_fit: dict[str, AxisQuality] = {}
    if shared_d is not None:
        raw = _get(shared_d, "parameters", "thesis.shared_xy")
        if not isinstance(raw, list) or len(raw) != 4:
            raise ModelFileError("thesis.shared_xy.parameters: expected 4 numbers")
        shared = tuple(_float(v, f"thesis.shared_xy.parameters[{i}]") for i, v in enumerate(raw))
        for a, qd in _get(shared_d, "fit", "thesis.shared_xy").items():
            qa = _quality(qd, f"thesis.shared_xy.fit.{a}")
            if qa is not None:
                shared_fit[a] = qa
    thesis = ThesisModels(
        shared,
        shared_fit,
        _axis(_get(th, "x", "thesis"), "thesis.x"),
        _axis(_get(th, "y", "thesis"), "thesis.y"),
        _axis(_get(th, "yaw", "thesis"), "thesis.yaw"),
    )

    qd = _get(d, "q", where)
    q = None
    if qd is not None:
        per = _get(qd, "per_axis", "q")
        q = QEstimate(
            q_rad_per_mps2=_float(_get(qd, "q_rad_per_mps2", "q"), "q.q_rad_per_mps2"),
            per_axis={str(k): _float(v, f"q.per_axis.{k}") for k, v in per.items()},
            fit_pct=_float(_get(qd, "fit_pct", "q"), "q.fit_pct", False),
            samples=_int(_get(qd, "samples", "q"), "q.samples"),
            thesis_value=_float(_get(qd, "thesis_value", "q"), "q.thesis_value"),
            physical_value=_float(_get(qd, "physical_value", "q"), "q.physical_value"),
        )

    search: dict[str, SearchSummary] = {}
    for a, sd in _get(d, "search", where).items():
        w = f"search.{a}"
        search[a] = SearchSummary(
            axis=a,
            criterion=_str(_get(sd, "criterion", w), f"{w}.criterion"),
            tolerance=_float(_get(sd, "tolerance", w), f"{w}.tolerance"),
            candidates=_int(_get(sd, "candidates", w), f"{w}.candidates"),
            best=_score(_get(sd, "best", w), f"{w}.best"),
            chosen=_score(_get(sd, "chosen", w), f"{w}.chosen"),
            top=tuple(_score(c, f"{w}.top[{i}]") for i, c in enumerate(_get(sd, "top", w))),
        )

    logs_d = _get(d, "logs", where)
    if not isinstance(logs_d, list):
        raise ModelFileError(f"{where}.logs: expected a list")
    logs = tuple(
        LogRef(
            path=_str(_get(ld, "path", f"logs[{i}]"), f"logs[{i}].path"),
            sha256=_str(_get(ld, "sha256", f"logs[{i}]"), f"logs[{i}].sha256"),
            samples=_int(_get(ld, "samples", f"logs[{i}]"), f"logs[{i}].samples"),
            duration_s=_float(_get(ld, "duration_s", f"logs[{i}]"), f"logs[{i}].duration_s"),
            flight=dict(_get(ld, "flight", f"logs[{i}]")),
            notes=_str_list(_get(ld, "notes", f"logs[{i}]"), f"logs[{i}].notes"),
        )
        for i, ld in enumerate(logs_d)
    )
    skipped = _get(d, "skipped", where)
    model = DisturbanceModel(
        ts_s=ts_s,
        sg=sg,
        axes=axes,
        thesis=thesis,
        q=q,
        search=search,
        logs=logs,
        wrench_source=_str(_get(d, "wrench_source", where), f"{where}.wrench_source"),
        split=dict(_get(d, "split", where)),
        skipped={str(k): str(v) for k, v in skipped.items()},
        created_utc=_str(_get(d, "created_utc", where), f"{where}.created_utc"),
    )
    check_model(model)
    return model


# ---------------------------------------------------------------------------------- plausibility


def _check_axis(
    m: AxisModel, ts_s: float, where: str, names: tuple[str, ...] | None = None
) -> None:
    """Refuse an axis model whose structure, coefficients or dynamics no correction may use.

    ``names`` are the coefficients' names in the file when they differ from the structure's
    (the thesis's shared p1 .. p4).
    """
    s = m.structure
    if s.output_lags > MAX_LAGS or s.input_lags > MAX_LAGS:
        raise ModelFileError(
            f"{where}.structure: {s.output_lags} output and {s.input_lags} input lags; "
            f"at most {MAX_LAGS} each"
        )
    if s.delay * ts_s > MAX_DELAY_S:
        raise ModelFileError(
            f"{where}.structure.delay: {s.delay} samples ({s.delay * ts_s:g} s); "
            f"at most {MAX_DELAY_S:g} s"
        )
    for name, value in zip(names or m.structure.parameter_names(), m.parameters, strict=True):
        if not math.isfinite(value) or abs(value) > MAX_COEFFICIENT:
            raise ModelFileError(
                f"{where}.parameters: {name} = {value:g} is not a plausible coefficient "
                f"(|value| <= {MAX_COEFFICIENT:g})"
            )
    a = m.parameters[: s.output_lags]
    poles = np.roots(np.concatenate(([1.0], -np.asarray(a, dtype=np.float64))))
    worst = float(np.max(np.abs(poles))) if poles.size else 0.0
    if worst >= 1.0:
        pole = complex(poles[int(np.argmax(np.abs(poles)))])
        shown = f"{pole.real:g}" if abs(pole.imag) < 1e-12 else f"{pole:g}"
        shown_names = names or m.structure.parameter_names()
        coefficients = ", ".join(f"{shown_names[i]} = {v:g}" for i, v in enumerate(a))
        raise ModelFileError(
            f"{where}: unstable ({coefficients}: pole {shown}, |pole| {worst:g} >= 1)"
        )
    radius = float(np.max(np.abs(np.linalg.eigvals(realize(m, ts_s).a))))
    if radius > 1.0 + _UNIT_CIRCLE_TOL:
        raise ModelFileError(
            f"{where}: unstable in closed loop (its feedback terms give an eigenvalue of "
            f"magnitude {radius:g} > 1: the predicted deviation grows without bound)"
        )


def check_model(m: DisturbanceModel) -> None:
    """Refuse a model no correction may run on (see the module docstring for each limit).

    Raises
    ------
    ModelFileError
        Naming the field: a sample time out of range, an unstable system, an implausible
        coefficient or q.
    """
    lo, hi = TS_RANGE_S
    if not lo <= m.ts_s <= hi:
        raise ModelFileError(
            f"ts_s = {m.ts_s:g} s is outside {lo:g} .. {hi:g} s "
            "(the telemetry comes at 100 Hz)"
        )
    for name, axis in m.axes.items():
        _check_axis(axis, m.ts_s, f"axes.{name}")
    if m.thesis.shared_xy is not None:
        shared = m.thesis_axis("x")
        assert shared is not None
        _check_axis(shared, m.ts_s, "thesis.shared_xy", ("p1", "p2", "p3", "p4"))
    for name in ("x", "y", "yaw"):
        own = getattr(m.thesis, name)
        if own is not None:
            _check_axis(own, m.ts_s, f"thesis.{name}")
    if m.q is not None:
        qlo, qhi = Q_RANGE_RAD_PER_MPS2
        q = m.q.q_rad_per_mps2
        if not qlo <= q <= qhi:
            raise ModelFileError(
                f"q.q_rad_per_mps2 = {q:g} is outside {qlo:.4f} .. {qhi:.4f} rad per m/s^2 "
                "(q = 1/(T/m), about 1/g = 0.102 hovering)"
            )


def load_model(path: str | Path) -> DisturbanceModel:
    """Read and validate a model file.

    Raises
    ------
    ModelFileError
        When the file is missing, not JSON, or not a valid model (the message names the field).
    """
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError as exc:
        raise ModelFileError(f"{p}: no such model file") from exc
    except OSError as exc:
        raise ModelFileError(f"{p}: {exc}") from exc
    try:
        content = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{p}: not JSON ({exc})") from exc
    try:
        return model_from_dict(content, str(p))
    except (AttributeError, TypeError) as exc:  # e.g. a list where an object belongs
        raise ModelFileError(f"{p}: malformed ({exc})") from exc
