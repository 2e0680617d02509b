"""What the simulated firmware is told about the payload, and the virtual servos' Present Load."""

from __future__ import annotations

import math
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from uavarm.config import ConfigError
from uavarm.protocol import messages as m
from uavarm.sim.scenario.config import (
    scenario_from_table,
    told_m3_kg,
    told_payload_kg,
    with_payload_error,
    with_payload_source,
)
from uavarm.sim.scenario.maneuvers import PayloadEvent
from uavarm.sim.servos.xl320 import STALL_TORQUE_NM, XL320Dynamics
from uavarm.sim.wholestack.flight import firmware_params, payload_command
from uavarm.sim.wholestack.run import FlightOptions

ROOT = Path(__file__).resolve().parents[2]
PICKUP = ROOT / "configs" / "pickup_reach_0p4.toml"


def _table(**arm: float) -> dict[str, object]:
    return {
        "arm": {"m3_kg": 0.3, **arm},
        "maneuver": [
            {"kind": "payload", "t": 2.0, "mass_kg": 0.4},
            {"kind": "payload", "t": 5.0, "mass_kg": 0.2, "told_kg": 0.25},
        ],
    }


def test_m3_told_kg_and_told_kg_are_what_the_firmware_gets() -> None:
    s = scenario_from_table(_table(m3_told_kg=0.1))
    assert s.arm.m3_kg == 0.3  # the truth stays the simulator's
    assert told_m3_kg(s) == 0.1
    first, second = (e for e in s.maneuvers if isinstance(e, PayloadEvent))
    assert told_payload_kg(s, first.mass_kg, first.told_kg) == 0.4
    assert told_payload_kg(s, second.mass_kg, second.told_kg) == 0.25
    params = dict(firmware_params(s))
    assert params[int(m.ParamId.M3_KG)] == pytest.approx(0.1)
    assert params[int(m.ParamId.PAYLOAD_SOURCE)] == int(m.PayloadSource.CONFIGURED)
    # The default: told the truth.
    plain = scenario_from_table(_table())
    assert told_m3_kg(plain) == 0.3
    assert dict(firmware_params(plain))[int(m.ParamId.M3_KG)] == pytest.approx(0.3)


def test_payload_error_scales_everything_the_firmware_is_told() -> None:
    s = with_payload_error(scenario_from_table(_table(m3_told_kg=0.1)), -0.3)
    assert told_m3_kg(s) == pytest.approx(0.21)  # over m3_told_kg
    second = [e for e in s.maneuvers if isinstance(e, PayloadEvent)][1]
    assert told_payload_kg(s, second.mass_kg, second.told_kg) == pytest.approx(0.14)
    zero = with_payload_error(s, -1.0)
    assert told_m3_kg(zero) == 0.0
    assert with_payload_error(s, None) is s
    est = with_payload_source(s, "estimated_when_confident")
    assert dict(firmware_params(est))[int(m.ParamId.PAYLOAD_SOURCE)] == int(
        m.PayloadSource.ESTIMATED_WHEN_CONFIDENT
    )
    flown = FlightOptions(payload_error=0.3, payload_source="estimated").scenario(
        scenario_from_table(_table())
    )
    assert told_m3_kg(flown) == pytest.approx(0.39)
    assert flown.sim.payload_source == "estimated"


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t: t["arm"].update(m3_told_kg=-0.1), "m3_told_kg"),
        (lambda t: t["maneuver"][0].update(told_kg=-1.0), "told_kg"),
        (lambda t: t.update(sim={"payload_source": "guessed"}), "payload_source"),
        (lambda t: t.update(sim={"payload_notice_s": -1.0}), "payload_notice_s"),
        (lambda t: t.update(sim={"servo_load_noise_units": -1.0}), "servo_load_noise_units"),
    ],
)
def test_bad_payload_knowledge_is_refused_at_load(mutate, message) -> None:  # type: ignore[no-untyped-def]
    table = _table()
    mutate(table)
    with pytest.raises(ConfigError, match=message):
        scenario_from_table(table)


def test_payload_error_below_minus_one_is_refused() -> None:
    with pytest.raises(ConfigError, match="payload error"):
        with_payload_error(scenario_from_table(_table()), -1.5)


def test_payload_events_are_announced_at_their_firmware_time() -> None:
    ev = PayloadEvent(3.0, 0.4)
    pick = payload_command(ev, 0.4, 0.0, fw_t_us=123456, delay_us=900_000)
    assert pick.kind == m.PayloadEventKind.PICK_UP
    assert (pick.timing, pick.t_us, pick.mass_kg) == (m.PayloadTiming.AT_TIME, 123456, 0.4)
    release = payload_command(PayloadEvent(6.0, 0.0), 0.0, 0.4, None, 250_000)
    assert release.kind == m.PayloadEventKind.RELEASE
    assert (release.timing, release.t_us) == (m.PayloadTiming.AFTER_DELAY, 250_000)
    # Told 0 kg of a pick-up: still the event (its time restarts the firmware's estimate).
    blind = payload_command(ev, 0.0, 0.0, 55, 0)
    assert blind.kind == m.PayloadEventKind.CHANGE and blind.mass_kg == 0.0
    assert payload_command(ev, 0.2, 0.4, None, -5).t_us == 0  # late: at once


def test_present_load_is_the_motor_torque_in_register_units_with_seeded_noise() -> None:
    torque = 0.1  # N m at the horn
    quiet = XL320Dynamics()
    quiet._motor_torque_nm = torque  # the physics' torque, as step_driven leaves it
    expect = round(torque / STALL_TORQUE_NM * 1023.0)
    assert quiet.present_load_raw == expect
    reads = []
    for seed in (1, 1, 2):
        d = XL320Dynamics()
        d.set_load_noise(5.0, seed)
        values = []
        for k in range(400):
            d._motor_torque_nm = torque
            d._revision = k  # one refresh per physics step
            values.append(d.present_load_raw & 1023)
        reads.append(values)
    assert reads[0] == reads[1]  # repeatable for a seed
    assert reads[0] != reads[2]
    assert statistics.mean(reads[0]) == pytest.approx(expect, abs=1.0)
    assert 4.0 < statistics.stdev(reads[0]) < 6.0
    d = XL320Dynamics()
    d._motor_torque_nm = -torque
    assert d.present_load_raw == expect | 1024  # clockwise: bit 10
    with pytest.raises(ValueError, match="load noise"):
        d.set_load_noise(math.nan, 0)


def test_cli_refuses_a_payload_error_below_minus_one() -> None:
    cmd = [sys.executable, "-m", "uavarm", "sim", "--config", str(PICKUP), "--payload-error",
           "-2", "--duration", "1"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert r.returncode == 2
    assert "payload error" in r.stderr
