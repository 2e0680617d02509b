"""Issue 20, host side: safety under faults and hostile input (the fault campaign's host rows).

Every test here is one row of docs/faults.md's "Host" table: the fault injected, what detects
it, and the outcome asserted. ``make test`` runs them in their short form; ``make faults`` sets
``UAVARM_FAULTS_LONG=1`` for the long form (more loopback runs, longer flights).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uavarm.host.correct.shaping import RateLimiter, clamp, clamp_tilt
from uavarm.host.ident import ModelFileError, load_model, save_model
from uavarm.host.ident.synthetic import truth_model

pytestmark = pytest.mark.faults

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "configs" / "thesis_x_swing.toml"
LONG = os.environ.get("UAVARM_FAULTS_LONG") == "1"
NAN = math.nan
INF = math.inf


# ------------------------------------------------------------------ finding 1: shaping and NaN


@pytest.mark.parametrize("bad", [NAN, INF, -INF])
def test_shaping_turns_a_non_finite_input_into_zero_never_into_a_limit(bad: float) -> None:
    limit = math.radians(5.0)
    assert clamp_tilt(bad, 0.01, limit) == (0.0, 0.0)
    assert clamp_tilt(0.01, bad, limit) == (0.0, 0.0)
    assert clamp(NAN, limit) == 0.0
    assert abs(clamp(bad, limit)) <= limit
    lim = RateLimiter(math.radians(90.0))
    lim.value = 0.02
    outputs = [lim.step(bad, 0.01) for _ in range(100)]
    assert all(math.isfinite(v) for v in outputs)
    assert outputs[-1] == 0.0  # a NaN target ramps down to zero, never up to +span each cycle
    assert lim.step(0.01, NAN) == 0.0  # a NaN time step moves nothing


# ------------------------------------------------------------------ finding 2: model files


def _model_file(tmp_path: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    path = save_model(truth_model(), tmp_path / "model.json")
    content = json.loads(path.read_text())
    edit(content)
    path.write_text(json.dumps(content))
    return path


def _set_param(axis: str, name: str, value: float):  # type: ignore[no-untyped-def]
    def edit(c: dict) -> None:  # type: ignore[type-arg]
        a = c["axes"][axis]
        a["parameters"][a["parameter_names"].index(name)] = value

    return edit


def _set_shared(index: int, value: float):  # type: ignore[no-untyped-def]
    def edit(c: dict) -> None:  # type: ignore[type-arg]
        c["thesis"]["shared_xy"]["parameters"][index] = value

    return edit


def _set(path: tuple[str, ...], value: float):  # type: ignore[no-untyped-def]
    def edit(c: dict) -> None:  # type: ignore[type-arg]
        d = c
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value

    return edit


BAD_MODELS = [
    # (what, edit, the field the refusal names)
    ("a pole outside the unit circle (a1 = 1.5)", _set_param("y", "a1", 1.5), "axes.y"),
    ("the thesis form unstable (p1 = 1.5)", _set_shared(0, 1.5), "thesis.shared_xy"),
    ("a pole at 1.78 (a1 = 2.1)", _set_param("x", "a1", 2.1), "axes.x"),
    ("velocity feedback of the wrong sign", _set_param("y", "c_vel_err", 5.0), "axes.y"),
    ("a 1e155 force gain", _set_param("x", "b_force_b_x_lag3", 1e155), "b_force_b_x_lag3"),
    ("a 1e155 thesis gain", _set_shared(2, 1e155), "thesis.shared_xy.parameters: p3"),
    ("q = 1e6", _set(("q", "q_rad_per_mps2"), 1e6), "q.q_rad_per_mps2"),
    ("q = 0.001", _set(("q", "q_rad_per_mps2"), 0.001), "q.q_rad_per_mps2"),
    ("ts_s = 1e-9 (ran out of memory)", _set(("ts_s",), 1e-9), "ts_s"),
    ("ts_s = 10 s", _set(("ts_s",), 10.0), "ts_s"),
]


@pytest.mark.parametrize(("what", "edit", "field"), BAD_MODELS, ids=[b[0] for b in BAD_MODELS])
def test_an_unstable_or_absurd_model_file_is_refused_at_load_naming_the_field(
    tmp_path: Path, what: str, edit, field: str  # type: ignore[no-untyped-def]
) -> None:
    path = _model_file(tmp_path, edit)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    message = str(info.value)
    assert field in message and "\n" not in message


def test_the_identified_truth_model_still_loads(tmp_path: Path) -> None:
    assert load_model(save_model(truth_model(), tmp_path / "m.json")) == truth_model()


@pytest.mark.parametrize("command", ["daemon", "sim"])
def test_the_daemon_and_the_simulator_refuse_an_unstable_model_in_one_line_exit_2(
    tmp_path: Path, command: str
) -> None:
    path = _model_file(tmp_path, _set_param("y", "a1", 1.5))
    if command == "daemon":
        args = ["daemon", "--model", str(path), "--port", str(tmp_path / "no-port"),
                "--log-dir", str(tmp_path / "logs"), "--flight-stack", "udp://127.0.0.1:0"]
    else:
        args = ["sim", "--config", str(SWING), "--compensation", "thesis", "--model", str(path),
                "--duration", "1"]
    proc = subprocess.run([sys.executable, "-m", "uavarm", *args], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"uavarm {command}: ") and "axes.y" in lines[0]
    assert "unstable" in lines[0]
