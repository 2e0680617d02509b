"""A pick-up with the arm reached out, flown by the whole stack (native firmware + daemon).

The payload is announced ahead (PAYLOAD_EVENT at its time): feedforward stays on across it,
the weight enters the altitude loop at the event, and the firmware's online estimate finds a
payload it was told nothing about. Short flights: the pick-up at 4 s, 2.5 s after it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from uavarm.sim.flight.physics_only import FlightResult
from uavarm.sim.scenario.config import load_scenario, with_payload_error, with_payload_source
from uavarm.sim.wholestack.compensation import make_step_factory
from uavarm.sim.wholestack.flight import fly

ROOT = Path(__file__).resolve().parents[2]
PICKUP = ROOT / "configs" / "pickup_reach_0p4.toml"
PICK_S = 4.0
END_S = 6.5


def _fly(method: str, log: Path, payload_error: float | None = None,
         source: str | None = None) -> FlightResult:
    scenario = with_payload_source(with_payload_error(load_scenario(PICKUP), payload_error),
                                   source)  # fmt: skip
    return fly(scenario, duration_s=END_S, seed=1, compensation=method,
               step_factory=make_step_factory(method, None), log_dir=log)  # fmt: skip


def _rows(log: Path, stream: str) -> list[dict[str, str]]:
    with (log / f"{stream}.csv").open() as fh:
        return list(csv.DictReader(fh))


def _window(r: FlightResult, key: str, from_s: float) -> np.ndarray:
    t = r.series["t_s"]
    values: np.ndarray = r.series[key][t >= from_s]
    return values


def test_an_announced_pick_up_keeps_feedforward_on_and_the_altitude_level(tmp_path: Path) -> None:
    none = _fly("none", tmp_path / "none")
    ff = _fly("feedforward", tmp_path / "ff")
    assert ff.rejected_moves == 0
    # No switch-off across the pick-up (it switched off for 2.6 s before issue 18).
    statuses = {row["status"].split(":")[0] for row in _rows(tmp_path / "ff", "correction")}
    assert "off_residual" not in statuses and "off" not in statuses
    events = {row["kind"] for row in _rows(tmp_path / "ff", "events")}
    assert "switch_off" not in events
    # The new moment of the payload is cancelled: x and y well under a quarter of none's.
    for axis in ("err_x_m", "err_y_m"):
        rms_none = float(np.sqrt(np.mean(_window(none, axis, 1.0) ** 2)))
        rms_ff = float(np.sqrt(np.mean(_window(ff, axis, 1.0) ** 2)))
        assert rms_ff < 0.25 * rms_none, axis
    # The weight entered at the event: the thrust addition (PX4 keeps its thrust across a
    # hover-thrust change) and the mass parameter, and the altitude stays within 1 cm.
    thrust = _window(ff, "corr_thrust_n", PICK_S + 0.1)
    assert np.allclose(thrust, 0.4 * 9.80665, rtol=0.02)
    assert float(np.max(np.abs(_window(ff, "err_z_m", PICK_S)))) < 0.01
    assert float(np.max(np.abs(_window(none, "err_z_m", PICK_S)))) > 0.05  # none: it sags
    assert float(ff.series["mass_parameter_kg"][-1]) > float(ff.series["mass_parameter_kg"][0])
    # The daemon logged the firmware's PAYLOAD: the event ahead, then the payload in use.
    payload = _rows(tmp_path / "ff", "payload")
    pending = [row for row in payload if row["events_pending"] == "1"]
    assert pending and abs(float(pending[0]["next_event_t_us"]) - PICK_S * 1e6) < 2000
    assert float(payload[-1]["in_use_kg"]) == np.float32(0.4)


def test_a_payload_nobody_weighed_is_estimated_from_the_servo_load(tmp_path: Path) -> None:
    # The firmware is told 0 kg at the pick-up; its estimate from joint 2's Present Load (the
    # virtual servo's motor torque, with its noise) takes over within about a second.
    log = tmp_path / "blind"
    _fly("feedforward", log, payload_error=-1.0, source="estimated_when_confident")
    payload = _rows(log, "payload")
    after = [row for row in payload if float(row["t_us"]) >= (PICK_S + 1.5) * 1e6]
    assert after
    est = float(after[-1]["estimate_kg"])
    assert abs(est - 0.4) < 0.03
    assert abs(float(after[-1]["in_use_kg"]) - 0.4) < 0.03  # adopted into the wrench model
    assert float(after[-1]["configured_kg"]) == 0.0  # what it was told


def test_a_payload_told_0_kg_is_corrected_from_the_hover_thrust_before_the_arm_moves(
    tmp_path: Path,
) -> None:
    # The arm hangs straight down (no holding torque to read); the thrust that holds the
    # vehicle says 0.5 kg more than the firmware was told, and the daemon corrects it.
    scenario = with_payload_source(
        with_payload_error(load_scenario(ROOT / "configs" / "thesis_x_swing.toml"), -1.0),
        "estimated_when_confident",
    )
    log = tmp_path / "hover"
    fly(scenario, duration_s=2.0, seed=1, compensation="feedforward",
        step_factory=make_step_factory("feedforward", None), log_dir=log)  # fmt: skip
    sent = [row for row in _rows(log, "events") if row["kind"] == "payload"]
    assert len(sent) == 1 and sent[0]["text"].startswith("CORRECT 0.5")
    last = _rows(log, "payload")[-1]
    assert abs(float(last["in_use_kg"]) - 0.5) < 0.02
    assert last["events_applied"] == "0"  # a correction, not new weight
    assert all(float(row["thrust_n"]) == 0.0 for row in _rows(log, "correction"))
