"""``uavarm sim flight --physics-only``: JSON summary, output files, clear errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from uavarm.cli import main
from uavarm.sim.flight.recorder import COLUMNS

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "thesis_x_swing.toml"


def _run(argv: list[str]) -> int:
    return main(["sim", *argv])


def test_json_summary_is_deterministic(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--physics-only", "--config", str(CONFIG), "--duration", "3", "--seed", "4", "--json"]
    assert _run(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert _run(argv) == 0
    second = json.loads(capsys.readouterr().out)
    assert first["errors"] == second["errors"]
    assert first["mode"] == "physics-only" and first["compensation"] == "none"
    assert first["duration_s"] == pytest.approx(3.0)
    for axis in ("x_m", "y_m", "z_m", "yaw_rad"):
        assert first["errors"][f"rms_{axis}"] <= first["errors"][f"peak_{axis}"]


def test_out_dir_holds_every_signal_at_100_hz(tmp_path: Path) -> None:
    out = tmp_path / "run"
    argv = ["--mode", "physics-only", "--config", str(CONFIG), "--duration", "2"]
    assert _run([*argv, "--compensation", "oracle", "--out", str(out)]) == 0
    with (out / "flight.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) - 1 == 200
    summary = json.loads((out / "summary.json").read_text())
    assert summary["compensation"] == "oracle"


def test_bad_requests_fail_cleanly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["--physics-only", "--duration", "1"]
    assert _run([*base, "--config", str(tmp_path / "missing.toml")]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("[uav]\nmass_kg = 'heavy'\n")
    assert _run([*base, "--config", str(bad)]) == 2
    assert _run([*base, "--config", str(CONFIG), "--compensation", "thesis"]) == 2
    assert _run(["--physics-only", "--config", str(CONFIG), "--duration", "-3"]) == 2
    err = capsys.readouterr().err
    assert "--config" in err and "not found" in err and "whole stack" in err



def test_flight_is_the_default_part(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--physics-only", "--config", str(CONFIG), "--duration", "1", "--json"]
    assert _run(argv) == 0
    default = json.loads(capsys.readouterr().out)
    assert _run(["flight", *argv]) == 0
    named = json.loads(capsys.readouterr().out)
    assert default["errors"] == named["errors"]
