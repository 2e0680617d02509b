"""Pinned physics-only flights: a speed-up must not change what the simulator computes.

The values are what these short flights gave before the issue-22 speed-ups of the simulator
(commit 0c446cb: allocation, physics step, sensors and controllers made faster). They are
compared with a tight tolerance: rounding-level differences (a reordered sum, one formula
for another that is equal in exact arithmetic) stay near 1e-13 relative, so anything past
1e-9 is a changed model, not a faster one.

A change that is meant to change the flights (a model, a controller, a default) updates the
table: ``python tests/python/test_sim_pinned_flights.py`` prints it for the current code.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from uavarm.sim.flight.physics_only import FlightResult, run_physics_only
from uavarm.sim.scenario.config import load_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
REL = 1e-9
ABS = 1e-12

# (scenario, profile, compensation, seed, duration s) -> final state and error summary.
PINNED: dict[tuple[str, str, str, int, float], dict[str, float]] = {
    ("thesis_x_swing", "px4", "none", 0, 4.0): {
        "x_m": 0.23994213266002126,
        "y_m": 0.001780145636622328,
        "z_m": 2.0021198364363935,
        "roll_rad": 0.00012283018717256398,
        "pitch_rad": -0.0367699295967192,
        "yaw_rad": 0.002654429273377494,
        "theta1_rad": 0.0009230803315529648,
        "theta2_rad": 2.4091241717316905,
        "rms_x_m": 0.09423277197268577,
        "rms_y_m": 0.0007693164137616742,
        "rms_z_m": 0.0025906853697358627,
        "rms_yaw_rad": 0.0023326035033472948,
        "peak_x_m": 0.23994213266002126,
        "peak_z_m": 0.0061753935337669486,
    },
    ("thesis_x_swing", "px4", "oracle", 0, 4.0): {
        "x_m": 0.011175451740318976,
        "y_m": 0.0020842526356835748,
        "z_m": 1.9990519425872455,
        "roll_rad": 0.0005341940189073713,
        "pitch_rad": -0.00016458388851097716,
        "yaw_rad": 0.0029203167244427224,
        "theta1_rad": 0.0008569684783633031,
        "theta2_rad": 2.40932586339306,
        "rms_x_m": 0.01098526625250509,
        "rms_y_m": 0.0008812214681987566,
        "rms_z_m": 0.0024781503021091647,
        "rms_yaw_rad": 0.0023458568940420005,
        "peak_x_m": 0.024337518226108204,
        "peak_z_m": 0.006442363542923157,
    },
    ("combined_moves", "stiff", "none", 1, 5.0): {
        "x_m": -0.02038397215458864,
        "y_m": 0.008232079262454367,
        "z_m": 1.99932802608067,
        "roll_rad": 0.004138105456030413,
        "pitch_rad": -0.013676200761308599,
        "yaw_rad": 0.002213049307254912,
        "theta1_rad": 1.9973600392009052,
        "theta2_rad": 2.4306744478080433,
        "rms_x_m": 0.019726812519330738,
        "rms_y_m": 0.01830312475075776,
        "rms_z_m": 0.0008689524360666608,
        "rms_yaw_rad": 0.0009310389540017754,
        "peak_x_m": 0.04103688633282261,
        "peak_z_m": 0.002331994241751678,
    },
    ("combined_moves", "ardupilot", "none", 2, 5.0): {
        "x_m": -0.08866389386225765,
        "y_m": 0.021128522997955434,
        "z_m": 1.9983634908839842,
        "roll_rad": -0.008873532148029457,
        "pitch_rad": -0.042436350231347876,
        "yaw_rad": -0.07329454503282626,
        "theta1_rad": 1.992861490215093,
        "theta2_rad": 2.4310378802217993,
        "rms_x_m": 0.09051725606376525,
        "rms_y_m": 0.10374952669760842,
        "rms_z_m": 0.002216326325434864,
        "rms_yaw_rad": 0.023752214914362458,
        "peak_x_m": 0.1762606600836144,
        "peak_z_m": 0.004039125963517964,
    },
    ("payload_pickup", "px4", "none", 3, 6.0): {
        "x_m": 0.0746775776055863,
        "y_m": 0.0075932627410466936,
        "z_m": 1.8601180209947545,
        "roll_rad": 0.0003212965730970428,
        "pitch_rad": -0.025821411055681597,
        "yaw_rad": -0.0018509060999510835,
        "theta1_rad": -0.00039196506946164887,
        "theta2_rad": 2.9978726265120006,
        "rms_x_m": 0.04438863417797952,
        "rms_y_m": 0.0060546657248207025,
        "rms_z_m": 0.06969091945896161,
        "rms_yaw_rad": 0.0012133225684682254,
        "peak_x_m": 0.10989640879360615,
        "peak_z_m": 0.15416086215055547,
    },
}


def fly(name: str, profile: str, compensation: str, seed: int, duration_s: float) -> FlightResult:
    """Fly one pinned case."""
    sc = load_scenario(CONFIGS / f"{name}.toml")
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, profile=profile))
    return run_physics_only(sc, duration_s=duration_s, seed=seed, compensation=compensation)


def outputs(result: FlightResult) -> dict[str, float]:
    """The pinned outputs of a flight: final pose and joints, RMS and peak errors."""
    s = result.series
    e = result.summary
    out = {k: float(s[k][-1]) for k in (
        "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "theta1_rad", "theta2_rad",
    )}  # fmt: skip
    out.update(
        rms_x_m=e.x_m.rms, rms_y_m=e.y_m.rms, rms_z_m=e.z_m.rms, rms_yaw_rad=e.yaw_rad.rms,
        peak_x_m=e.x_m.peak, peak_z_m=e.z_m.peak,
    )  # fmt: skip
    return out


@pytest.mark.parametrize("case", list(PINNED), ids=lambda c: "-".join(map(str, c)))
def test_flight_matches_the_pinned_values(case: tuple[str, str, str, int, float]) -> None:
    got = outputs(fly(*case))
    want = PINNED[case]
    assert set(got) == set(want)
    off = {k: (got[k], want[k]) for k in want if got[k] != pytest.approx(want[k], rel=REL, abs=ABS)}
    assert not off, f"{case}: outputs moved past {REL:g} relative (got, pinned): {off}"


if __name__ == "__main__":  # print the table for the current code
    for case in PINNED:
        name, profile, compensation, seed, duration_s = case
        print(f'    ("{name}", "{profile}", "{compensation}", {seed}, {duration_s!r}): {{')
        for k, v in outputs(fly(*case)).items():
            print(f'        "{k}": {v!r},')
        print("    },")
