"""The whole stack in lockstep: simulator + native firmware process + host daemon.

`make test` builds the native firmware (pio run -e native) before pytest runs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from uavarm.sim.scenario.config import load_scenario
from uavarm.sim.wholestack.compensation import make_step_factory
from uavarm.sim.wholestack.flight import fly

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "configs" / "thesis_x_swing.toml"


def test_cli_summary_has_every_axis_and_repeats_exactly_for_a_seed() -> None:
    cmd = [sys.executable, "-m", "uavarm", "sim", "--config", str(SWING), "--compensation",
           "none", "--duration", "5", "--seed", "4", "--json"]
    first = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    second = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    assert first["mode"] == "whole-stack"
    errors = first["errors"]
    for axis in ("x_m", "y_m", "z_m", "yaw_rad"):
        assert errors[f"rms_{axis}"] >= 0.0
        assert errors[f"peak_{axis}"] >= errors[f"rms_{axis}"]
    assert errors == second["errors"]
    # The swing at t = 2 s pushes the UAV in x by centimetres, as in the thesis.
    assert 0.02 < errors["peak_x_m"] < 0.3


def test_arm_moves_are_carried_out_by_the_firmware_and_the_daemon_logs_the_flight(
    tmp_path: Path,
) -> None:
    scenario = load_scenario(SWING)
    log = tmp_path / "flight"
    result = fly(scenario, duration_s=4.0, seed=1, step_factory=make_step_factory("none", None),
                 log_dir=log)
    assert result.rejected_moves == 0
    # The daemon's flight log has every stream, with telemetry at the firmware's rates.
    for stream in ("uav_state", "wrench", "joint_state", "preview", "correction", "events"):
        assert (log / f"{stream}.csv").is_file()
    rows = (log / "joint_state.csv").read_text().splitlines()
    assert 300 < len(rows) < 500  # 100 Hz over 4 s
    # The arm really swung (from the firmware's own JOINT_STATE): joint 2 left 180 deg.
    header = rows[0].split(",")
    col = header.index("angle_meas_rad_j2")
    angles = [float(r.split(",")[col]) for r in rows[1:]]
    assert min(angles) < 2.6  # 135 deg target from 180 deg (3.14 rad)
