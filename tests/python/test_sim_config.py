"""The simulator's TOML sections, the shipped scenarios and the maneuver helpers."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from uavarm.config import ArmParams, ConfigError
from uavarm.sim.scenario.config import load_scenario, scenario_from_table
from uavarm.sim.scenario.maneuvers import (
    CartesianMove,
    JointMove,
    PayloadEvent,
    RandomExcitation,
    inverse_kinematics,
)

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
SIM_CONFIGS = sorted(p for p in CONFIGS.glob("*.toml") if "maneuver" in p.read_text())


def test_shipped_scenarios_parse() -> None:
    names = {p.stem for p in SIM_CONFIGS}
    assert {"thesis_x_swing", "thesis_yaw_sweep"} <= names
    for path in SIM_CONFIGS:
        s = load_scenario(path)
        assert s.maneuvers, path
        assert s.duration_s > 0.0


def test_defaults_without_sections() -> None:
    s = scenario_from_table({})
    assert s.arm == ArmParams()
    assert s.sim.physics_rate_hz >= 500.0
    assert 2.5 <= s.uav.mass_kg <= 3.0
    jxx, jyy, jzz = s.uav.inertia_kgm2
    assert 0.0 < jxx <= jzz and jyy == pytest.approx(jxx)


@pytest.mark.parametrize(
    "table",
    [
        {"uav": {"wings": 2}},
        {"bogus": 1},
        {"controler": {"kp_xy": 1.0}},  # a typo of [controller]
        {"uav": {"mass_kg": "heavy"}},
        {"uav": {"mass_kg": 0.3}},
        {"sim": {"physics_rate_hz": 200.0}},
        {"sim": {"physics_rate_hz": 700.0}},  # 100 Hz control does not divide it
        {"sim": {"duration_s": -1.0}},
        {"sim": {"theta2_deg": 90.0}},  # outside joint 2's limits
        {"maneuver": [{"kind": "dance", "t": 1.0}]},
        {"maneuver": [{"kind": "joint", "t": 1.0}]},
        {"maneuver": [{"kind": "joint", "t": -1.0, "theta2_deg": 150.0}]},
        {"maneuver": [{"kind": "joint", "t": 1.0, "theta2_deg": 150.0, "speed": 2}]},
        {"maneuver": [{"kind": "payload", "t": 1.0, "mass_kg": -0.1}]},
        {"maneuver": [{"kind": "random", "t": 5.0, "until": 2.0, "theta1_deg": [0, 1]}]},
        {"maneuver": {"kind": "joint"}},
    ],
)
def test_bad_input_is_a_clear_error(table: dict) -> None:
    with pytest.raises(ConfigError):
        scenario_from_table(table)


def test_other_tools_sections_are_left_alone() -> None:
    s = scenario_from_table({"daemon": {"rate_hz": 100}, "link": {"port": "auto"}})
    assert s.name == "default"


def test_maneuver_kinds_parse() -> None:
    s = scenario_from_table(
        {
            "maneuver": [
                {"kind": "joint", "t": 1.0, "theta2_deg": 150.0, "duration": 1.0},
                {"kind": "cartesian", "t": 2.0, "target_m": [0.1118, 0.0, -0.2236]},  # |p| = l2
                {"kind": "payload", "t": 3.0, "mass_kg": 0.3},
                {"kind": "goal", "t": 4.0, "pos_m": [1.0, 0.0, 2.0], "yaw_deg": 30.0},
                {"kind": "random", "t": 5.0, "until": 9.0, "theta2_deg": [140.0, 220.0]},
            ]
        }
    )
    kinds = [type(m).__name__ for m in s.maneuvers]
    assert kinds == ["JointMove", "CartesianMove", "PayloadEvent", "UavGoal", "RandomExcitation"]
    assert s.maneuvers[0] == JointMove(1.0, None, math.radians(150.0), 1.0)
    assert s.maneuvers[2] == PayloadEvent(3.0, 0.3, 0.0)


def test_random_excitation_is_deterministic_per_seed_and_in_range() -> None:
    r = RandomExcitation(1.0, 20.0, None, (math.radians(140), math.radians(220)), seed=3)
    a, b, c = r.expand(5), r.expand(5), r.expand(6)
    assert a == b
    assert a != c
    assert a[0].t_s == 1.0 and a[-1].t_s < 20.0
    for m in a:
        assert m.theta1_rad is None
        assert math.radians(140) <= m.theta2_rad <= math.radians(220)
        assert 0.5 <= m.duration_s <= 2.0


def test_inverse_kinematics_inverts_thesis_eq3_on_both_branches() -> None:
    arm = ArmParams()
    for th1, th2 in ((0.3, math.radians(150)), (-1.0, math.radians(200)), (0.0, math.pi)):
        l2 = arm.l2_m
        target = (
            l2 * math.cos(th1) * math.sin(th2),
            l2 * math.sin(th1) * math.sin(th2),
            l2 * math.cos(th2),
        )
        got = inverse_kinematics(arm, target, (th1, th2))
        assert got == pytest.approx((th1, th2), abs=1e-9)
    # Straight behind (-x): joint 1 would need pi (outside +-150 deg): the mirrored branch.
    th1, th2 = inverse_kinematics(arm, (-0.1, 0.0, -0.2), (0.0, math.pi))
    assert th1 == pytest.approx(0.0, abs=1e-12)
    assert th2 > math.pi
    with pytest.raises(ValueError):
        inverse_kinematics(arm, (0.2, 0.0, 0.05), (0.0, math.pi))  # above M: out of reach


def test_cartesian_move_type() -> None:
    assert CartesianMove(1.0, (0.1, 0.0, -0.2)).duration_s is None
