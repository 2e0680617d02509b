"""Scenarios that cannot fly are refused at load, and moves refused in flight fail the run.

Load level: joint targets beyond the joint limits, payloads the airframe cannot lift,
unknown sections and keys, values of the wrong type: each is a one-line
:class:`~uavarm.config.ConfigError` that names the file, the place and the numbers. Run
level: a move the goal driver or the firmware refuses makes ``uavarm sim`` exit 1 and name it.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from uavarm.cli import main
from uavarm.config import ArmParams, ConfigError
from uavarm.sim.flight.physics_only import run_physics_only
from uavarm.sim.scenario import config as scenario_config
from uavarm.sim.scenario.config import load_scenario, scenario_from_table
from uavarm.sim.scenario.maneuvers import CartesianMove, nearest_reachable_m, reach_problems

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
# configs/ holds scenarios, and the daemon's example configuration (not a scenario).
SCENARIO_FILES = sorted(p for p in CONFIGS.glob("*.toml") if p.name != "daemon.example.toml")
NATIVE_FIRMWARE = REPO / ".pio" / "build" / "native" / "program"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _write(path: Path, sections: dict[str, dict[str, Any]], moves: list[dict[str, Any]]) -> Path:
    lines: list[str] = []
    for section, table in sections.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    for move in moves:
        lines.append("[[maneuver]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in move.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def _refusal(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    return message


def _table_refusal(table: dict[str, Any]) -> str:
    with pytest.raises(ConfigError) as info:
        scenario_from_table(table)
    message = str(info.value)
    assert "\n" not in message
    return message


# -- the shipped scenarios --------------------------------------------------------------------


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.duration_s > 0.0
    assert scenario.maneuvers


# -- joint limits -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("move", "expect"),
    [
        ({"theta1_deg": 300.0}, "joint 1 target 300 deg is beyond its limit 150 deg"),
        ({"theta1_deg": -151.0}, "joint 1 target -151 deg is beyond its limit -150 deg"),
        ({"theta2_deg": 90.0}, "joint 2 target 90 deg is beyond its limit 123.75 deg"),
        ({"theta2_deg": 240.0}, "joint 2 target 240 deg is beyond its limit 236.25 deg"),
    ],
)
def test_a_joint_target_beyond_its_limit_is_refused_at_load(
    tmp_path: Path, move: dict[str, float], expect: str
) -> None:
    moves = [
        {"kind": "joint", "t": 1.0, "theta2_deg": 150.0, "duration": 1.0},
        {"kind": "joint", "t": 3.0, "duration": 1.0, **move},
    ]
    message = _refusal(_write(tmp_path / "far.toml", {}, moves))
    assert "[[maneuver]] 2 (joint at t = 3 s)" in message
    assert expect in message


def test_joint_targets_on_the_limits_load() -> None:
    s = scenario_from_table(
        {
            "maneuver": [
                {"kind": "joint", "t": 1.0, "theta1_deg": 150.0, "theta2_deg": 123.75},
                {"kind": "joint", "t": 3.0, "theta1_deg": -150.0, "theta2_deg": 236.25},
            ]
        }
    )
    assert len(s.maneuvers) == 2


def test_limits_follow_the_configured_arm() -> None:
    arm = {"joint1": {"servo_id": 1, "min_rad": -0.5, "max_rad": 0.5}}
    move = {"kind": "joint", "t": 1.0, "theta1_deg": 45.0}
    message = _table_refusal({"arm": arm, "maneuver": [move]})
    assert "joint 1 target 45 deg is beyond its limit 28.6479 deg" in message


def test_a_random_range_beyond_the_limits_is_refused() -> None:
    move = {"kind": "random", "t": 1.0, "until": 9.0, "theta2_deg": [100.0, 200.0]}
    message = _table_refusal({"maneuver": [move]})
    assert "[[maneuver]] 1 (random at t = 1 s)" in message
    assert "joint 2 range 100 to 200 deg goes beyond its limits 123.75 to 236.25 deg" in message


@pytest.mark.parametrize("target", [[math.nan, 0.0, -0.2], [0.1, math.inf, -0.2]])
def test_a_cartesian_target_must_be_finite(target: list[float]) -> None:
    message = _table_refusal({"maneuver": [{"kind": "cartesian", "t": 1.0, "target_m": target}]})
    assert "[[maneuver]] 1 (cartesian)" in message and "target_m" in message


def test_a_cartesian_target_off_the_reach_sphere_is_refused_with_the_distance(
    tmp_path: Path,
) -> None:
    # |target| = 0.2474 m, l2 = 0.25 m: 2.6 mm inside, more than the firmware's 1 mm.
    moves = [
        {"kind": "joint", "t": 0.5, "theta2_deg": 150.0},
        {"kind": "cartesian", "t": 4.0, "target_m": [-0.12, 0.12, -0.18]},
    ]
    message = _refusal(_write(tmp_path / "short.toml", {}, moves))
    assert "[[maneuver]] 2 (cartesian at t = 4 s)" in message
    assert "is 0.2474 m from joint 2, 2.6 mm inside the reach sphere" in message
    assert "(l2_m = 0.25 m, +-1 mm)" in message
    assert "nearest reachable point (-0.1213, 0.1213, -0.1819) m" in message


def test_a_target_beyond_the_sphere_and_one_above_the_joint_plane_are_refused() -> None:
    far = {"kind": "cartesian", "t": 1.0, "target_m": [0.3, 0.0, -0.3]}
    message = _table_refusal({"maneuver": [far]})
    assert "174.3 mm outside the reach sphere" in message
    assert "nearest reachable point (0.1768, 0, -0.1768) m" in message
    above = {"kind": "cartesian", "t": 1.0, "target_m": [0.2, 0.0, 0.15]}  # on the sphere
    message = _table_refusal({"maneuver": [above]})
    assert "150.0 mm above the joint-2 plane" in message
    # Joint 2 reaches 56.25 deg from straight down: the cap's rim is the nearest point.
    assert "nearest reachable point (0.2079, 0, -0.1389) m" in message


def test_a_target_on_the_sphere_beyond_the_joint_limits_is_refused() -> None:
    side = {"kind": "cartesian", "t": 1.0, "target_m": [0.0, 0.2165, -0.125]}  # 60 deg out
    message = _table_refusal({"maneuver": [side]})
    assert "neither joint solution is inside the joint limits" in message
    assert "nearest reachable point (0, 0.2079, -0.1389) m" in message


def test_the_reach_follows_the_configured_link_length() -> None:
    move = {"kind": "cartesian", "t": 1.0, "target_m": [0.0, 0.0, -0.25]}
    message = _table_refusal({"arm": {"l2_m": 0.28}, "maneuver": [move]})
    assert "30.0 mm inside the reach sphere (l2_m = 0.28 m" in message
    assert "nearest reachable point (0, 0, -0.28) m" in message


@pytest.mark.parametrize(
    "target",
    [[0.0, 0.0, -0.25], [0.0, 0.0, -0.2509], [0.0, 0.0, -0.2491], [0.1021, -0.1021, -0.2041]],
    ids=["on", "0.9mm-out", "0.9mm-in", "on-aside"],
)
def test_targets_within_the_firmwares_tolerance_load(target: list[float]) -> None:
    move = {"kind": "cartesian", "t": 1.0, "target_m": target}
    assert len(scenario_from_table({"maneuver": [move]}).maneuvers) == 1


def test_the_nearest_reachable_point_is_reachable() -> None:
    arm = ArmParams()
    for target in ((0.1, -0.2, -0.3), (0.01, 0.02, 0.2), (0.0, 0.0, 0.0), (-0.3, 0.1, 0.1)):
        point = nearest_reachable_m(arm, target)
        assert reach_problems(arm, CartesianMove(1.0, point)) == []
    # Inside the cap the nearest point is the radial projection.
    x, y, z = nearest_reachable_m(arm, (0.1, -0.05, -0.2))
    k = 0.25 / math.sqrt(0.1**2 + 0.05**2 + 0.2**2)
    assert (x, y, z) == pytest.approx((0.1 * k, -0.05 * k, -0.2 * k), abs=1e-4)


# -- what the airframe can lift ---------------------------------------------------------------


def test_a_pick_up_the_uav_cannot_lift_is_refused_with_the_numbers(tmp_path: Path) -> None:
    moves = [
        {"kind": "joint", "t": 1.0, "theta2_deg": 150.0},
        {"kind": "payload", "t": 4.0, "mass_kg": 50.0},
    ]
    stiff = {"arm": {"m3_kg": 0.0}, "controller": {"profile": "stiff"}}
    message = _refusal(_write(tmp_path / "heavy.toml", stiff, moves))
    assert "[[maneuver]] 2 (payload at t = 4 s)" in message
    # 2.6 kg UAV + 0.185 kg arm + 50 kg; 6 x 10 N rotors, cos(30 deg) of them usable (the stiff
    # profile's max_tilt_deg).
    assert "52.78 kg" in message and "517.8 N" in message
    assert "60 N" in message and "51.96 N" in message and "30 deg" in message


def test_a_start_payload_the_uav_cannot_lift_names_the_arm_section() -> None:
    message = _table_refusal({"arm": {"m3_kg": 3.0}})
    assert message.startswith("[arm] m3_kg:")


@pytest.mark.parametrize(("payload_kg", "flies"), [(2.5, True), (2.6, False)])
def test_the_lift_limit_keeps_the_tilt_reserve(payload_kg: float, flies: bool) -> None:
    # 60 N * cos(30 deg) / g = 5.297 kg; minus UAV and arm: 2.51 kg of payload at most.
    table = {
        "arm": {"m3_kg": 0.0},
        "controller": {"profile": "stiff"},
        "maneuver": [{"kind": "payload", "t": 1.0, "mass_kg": payload_kg}],
    }
    if flies:
        scenario_from_table(table)
    else:
        assert "payload at most 2.51 kg" in _table_refusal(table)


def test_a_larger_tilt_limit_needs_more_reserve() -> None:
    table: dict[str, Any] = {"arm": {"m3_kg": 1.0}}
    scenario_from_table(table)
    table["controller"] = {"profile": "stiff", "max_tilt_deg": 60.0}  # half of it is reserve
    assert "60 deg of tilt" in _table_refusal(table)


def test_the_lift_limit_uses_the_profiles_tilt_limit() -> None:
    # PX4's MPC_TILTMAX_AIR (45 deg), ArduPilot's ANGLE_MAX (30 deg): 60 N * cos(45 deg) / g
    # = 4.325 kg, less UAV and arm: 1.54 kg of payload at most on px4.
    table: dict[str, Any] = {
        "arm": {"m3_kg": 0.0},
        "maneuver": [{"kind": "payload", "t": 1.0, "mass_kg": 3.0}],
    }
    message = _table_refusal(table)
    assert "45 deg of tilt" in message and "payload at most 1.54 kg" in message
    table["controller"] = {"profile": "ardupilot"}
    assert "30 deg of tilt" in _table_refusal(table)
    table["controller"] = {"profile": "px4", "px4": {"mpc_tiltmax_air": 30.0}}
    assert "30 deg of tilt" in _table_refusal(table)


def test_a_payload_the_servos_cannot_hold_is_not_refused() -> None:
    # 1.5 kg at 0.25 m needs 3.7 N m at joint 2, 1.4 N m at the horn through the 8/3 stage:
    # beyond an XL-320's stall torque, but the airframe lifts it. That limit is measured.
    s = scenario_from_table(
        {"arm": {"m3_kg": 0.0}, "maneuver": [{"kind": "payload", "t": 1.0, "mass_kg": 1.5}]}
    )
    assert s.maneuvers[0].mass_kg == pytest.approx(1.5)  # type: ignore[union-attr]


def test_a_release_after_a_heavy_pick_up_is_still_the_heavy_flight() -> None:
    moves = [
        {"kind": "payload", "t": 1.0, "mass_kg": 20.0},
        {"kind": "payload", "t": 2.0, "mass_kg": 0.0},
    ]
    assert "[[maneuver]] 1 (payload at t = 1 s)" in _table_refusal({"maneuver": moves})


@pytest.mark.parametrize("mass", [-0.1, math.nan, math.inf, "heavy"])
def test_a_negative_or_not_finite_payload_is_refused(tmp_path: Path, mass: Any) -> None:
    moves = [{"kind": "payload", "t": 1.0, "mass_kg": mass}]
    message = _refusal(_write(tmp_path / "payload.toml", {}, moves))
    assert "[[maneuver]] 1 (payload)" in message and "mass_kg" in message


# -- unknown sections and keys ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "named"),
    [
        ({"bogus": {"a": 1}}, "[bogus]"),
        ({"controler": {"kp_xy": 1.0}}, "did you mean 'controller'"),
        ({"maneuvers": [{"kind": "joint", "t": 1.0}]}, "[[maneuvers]]"),
        ({"stray": 1.0}, "'stray'"),
        ({"uav": {"wings": 2}}, "wings"),
        ({"uav": {"extra": {"a": 1}}}, "extra"),  # a nested table [uav.extra]
        ({"controller": {"kp": 1.0}}, "kp"),
        ({"sensors": {"lidar_noise_m": 0.1}}, "lidar_noise_m"),
        ({"sim": {"speedup": 2}}, "speedup"),
        ({"sim": {"engine": {"kind": "ode"}}}, "engine"),
        ({"arm": {"colour": 1}}, "colour"),
        ({"arm": {"joint1": {"limit_deg": 10.0}}}, "limit_deg"),
        ({"maneuver": [{"kind": "joint", "t": 1.0, "theta2_deg": 150.0, "speed": 2}]}, "speed"),
        ({"maneuver": [{"kind": "goal", "t": 1.0, "pos_m": [0, 0, 2], "opts": {"a": 1}}]}, "opts"),
    ],
)
def test_unknown_sections_and_keys_are_refused(table: dict[str, Any], named: str) -> None:
    assert named in _table_refusal(table)


def test_the_daemon_sections_may_share_the_file() -> None:
    table = {"daemon": {"rate_hz": 100.0}, "link": {"heartbeat_hz": 20.0}, "correction": {}}
    assert scenario_from_table(table).name == "default"


# -- wrong types ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "named"),
    [
        ({"uav": {"mass_kg": "heavy"}}, "mass_kg"),
        ({"uav": {"rotor_count": 6.5}}, "rotor_count"),
        ({"uav": {"body_size_m": ["wide", 0.2, 0.1]}}, "body_size_m"),
        ({"uav": {"body_size_m": [0.2, 0.2]}}, "body_size_m"),
        ({"controller": {"kp_xy": "3"}}, "kp_xy"),
        ({"sensors": {"rate_hz": True}}, "rate_hz"),
        ({"sim": {"start_trimmed": 1}}, "start_trimmed"),
        ({"sim": {"duration_s": "long"}}, "duration_s"),
        ({"sim": {"theta2_deg": [180.0]}}, "theta2_deg"),
        ({"arm": {"m3_kg": "heavy"}}, "m3_kg"),  # [arm] is uavarm.config's
        ({"arm": {"m3_kg": -0.5}}, "m3_kg"),
        ({"arm": {"m3_kg": math.nan}}, "m3_kg"),
        ({"arm": {"joint1": {"min_rad": "low"}}}, "min_rad"),
        ({"name": 5}, "name"),
        ({"maneuver": [{"kind": 5, "t": 1.0}]}, "kind"),
        ({"maneuver": [{"kind": ["joint"], "t": 1.0}]}, "kind"),
        ({"maneuver": [{"kind": "joint", "t": "soon", "theta2_deg": 150.0}]}, "'t'"),
        ({"maneuver": [{"kind": "joint", "t": 1.0, "theta2_deg": "150"}]}, "theta2_deg"),
        ({"maneuver": [{"kind": "cartesian", "t": 1.0, "target_m": ["a", 0, 0]}]}, "target_m"),
        ({"maneuver": [{"kind": "goal", "t": 1.0, "pos_m": [1.0, True, 2.0]}]}, "pos_m"),
        (
            {"maneuver": [{"kind": "random", "t": 1.0, "until": 5.0, "theta2_deg": ["a", 1]}]},
            "theta2_deg",
        ),
        (
            {
                "maneuver": [
                    {
                        "kind": "random",
                        "t": 1.0,
                        "until": 5.0,
                        "theta2_deg": [150, 200],
                        "seed": "x",
                    }
                ]
            },
            "seed",
        ),
    ],
)
def test_wrong_types_are_refused_with_the_key_named(table: dict[str, Any], named: str) -> None:
    assert named in _table_refusal(table)


# -- the command line -------------------------------------------------------------------------


def _sim(config: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "uavarm", "sim", "--config", str(config), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)


@pytest.mark.parametrize(
    ("sections", "moves", "expect"),
    [
        ({}, [{"kind": "joint", "t": 1.0, "theta1_deg": 300.0}], "joint 1 target 300 deg"),
        ({}, [{"kind": "payload", "t": 1.0, "mass_kg": 50.0}], "needs 517.8 N to hover"),
        ({"uav": {"mass_kg": "heavy"}}, [], "mass_kg"),
        ({"bogus": {"a": 1}}, [], "[bogus]"),
        (
            {},
            [{"kind": "cartesian", "t": 1.0, "target_m": [0.0, 0.18, -0.17]}],
            "2.4 mm inside the reach sphere",
        ),
    ],
    ids=["joint-limit", "too-heavy", "wrong-type", "unknown-section", "off-sphere"],
)
def test_the_cli_refuses_a_scenario_that_cannot_fly_in_one_line(
    tmp_path: Path, sections: dict[str, dict[str, Any]], moves: list[dict[str, Any]], expect: str
) -> None:
    bad = _write(tmp_path / "bad.toml", sections, moves)
    done = _sim(bad, "--physics-only")
    # 2: the CLI's shared ConfigError handling (uavarm/cli.py, run_guarded).
    assert done.returncode in (1, 2)
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert str(bad) in lines[0] and expect in lines[0]
    assert done.stdout == ""


# -- moves refused in flight ------------------------------------------------------------------

# Above frame M: no joint solution inside the limits, so both the physics-only goal driver
# and the firmware refuse it when it is due. Load refuses it first; these tests switch that
# check off to reach the in-flight path (a refusal load cannot foresee, such as a firmware
# configured otherwise, ends the same way).
UNREACHABLE = [
    {"kind": "joint", "t": 0.5, "theta2_deg": 160.0, "duration": 0.5},
    {"kind": "cartesian", "t": 1.0, "target_m": [0.2, 0.0, 0.05], "duration": 0.5},
]


@pytest.fixture
def reach_unchecked(monkeypatch: pytest.MonkeyPatch) -> None:
    """Load scenarios without the reach check (the firmware still refuses such a target)."""
    monkeypatch.setattr(scenario_config, "reach_problems", lambda arm, maneuver: [])


def test_the_unreachable_move_is_refused_at_load() -> None:
    message = _table_refusal({"sim": {"duration_s": 1.5}, "maneuver": UNREACHABLE})
    assert "[[maneuver]] 2 (cartesian at t = 1 s)" in message
    assert "43.8 mm inside the reach sphere" in message


@pytest.mark.usefixtures("reach_unchecked")
def test_a_move_refused_in_flight_is_named_in_the_result() -> None:
    s = scenario_from_table({"sim": {"duration_s": 1.5}, "maneuver": UNREACHABLE})
    result = run_physics_only(s)
    assert result.rejected_moves == 1
    assert len(result.rejected) == 1
    assert "cartesian move at t = 1 s" in result.rejected[0]
    assert result.summary_dict()["rejected"] == list(result.rejected)


def test_a_flight_without_refusals_names_none() -> None:
    s = scenario_from_table({"sim": {"duration_s": 1.5}, "maneuver": UNREACHABLE[:1]})
    result = run_physics_only(s)
    assert result.rejected_moves == 0 and result.rejected == ()


def _sim_in_process(config: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[
    int, str, str
]:
    code = main(["sim", "--config", str(config), *extra])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.usefixtures("reach_unchecked")
def test_the_cli_fails_a_physics_only_flight_with_a_refused_move(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _write(tmp_path / "up.toml", {"sim": {"duration_s": 1.5}}, UNREACHABLE)
    code, out, err = _sim_in_process(config, capsys, "--physics-only", "--json")
    assert code == 1
    assert '"rejected_moves": 1' in out  # the summary is still printed
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "refused in flight" in lines[0]
    assert "cartesian move at t = 1 s" in lines[0]


@pytest.mark.skipif(not NATIVE_FIRMWARE.exists(), reason="native firmware not built")
@pytest.mark.usefixtures("reach_unchecked")
def test_the_cli_fails_a_whole_stack_flight_with_a_nacked_move(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _write(tmp_path / "up.toml", {"sim": {"duration_s": 1.5}}, UNREACHABLE)
    code, _out, err = _sim_in_process(config, capsys, "--json")
    assert code == 1
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "refused in flight" in lines[0]
    assert "SET_CARTESIAN_TARGET ([0.2, 0, 0.05] m)" in lines[0] and "NACKED" in lines[0]
