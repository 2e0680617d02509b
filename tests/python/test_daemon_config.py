import math
from pathlib import Path

import pytest

from uavarm.config import ArmParams, ConfigError
from uavarm.host.cycle import Correction, Snapshot, UavStateEstimate
from uavarm.host.daemon.config import (
    DaemonConfig,
    StopPolicy,
    config_from_table,
    load_daemon_config,
    with_overrides,
)
from uavarm.host.daemon.plugin import DEFAULT_FACTORY, build_step

REPO = Path(__file__).resolve().parents[2]


def test_example_config_is_valid_and_holds_the_defaults() -> None:
    cfg = load_daemon_config(REPO / "configs" / "daemon.example.toml")
    default = DaemonConfig()
    for name in ("port", "flight_stack", "rate_hz", "stale_ms", "on_stop", "heartbeat_hz"):
        assert getattr(cfg, name) == getattr(default, name), name
    assert cfg.log_dir == str(REPO / "configs" / "flight-logs")


def test_file_values_and_command_line_overrides(tmp_path: Path) -> None:
    path = tmp_path / "d.toml"
    path.write_text(
        '[daemon]\nport = "/dev/ttyACM3"\nmodel = "m.json"\non_stop = "torque_off"\n'
        "rate_hz = 50\n[link]\nheartbeat_hz = 25\ncommand_retries = 5\n"
        '[correction]\nmethod = "thesis"\n[arm]\nl2_m = 0.3\n'
    )
    cfg = load_daemon_config(path)
    assert cfg.port == "/dev/ttyACM3" and cfg.model == str(tmp_path / "m.json")
    assert cfg.on_stop is StopPolicy.TORQUE_OFF and cfg.rate_hz == 50.0
    assert cfg.heartbeat_hz == 25.0 and cfg.command_retries == 5
    assert cfg.correction == {"method": "thesis"}
    over = with_overrides(cfg, port="auto", on_stop="none", rate_hz=None)
    assert over.port == "auto" and over.on_stop is StopPolicy.NONE and over.rate_hz == 50.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[daemon]\nprot = 'x'\n", "unknown key"),
        ("[daemon]\nrate_hz = 'fast'\n", "expected a number"),
        ("[daemon]\nrate_hz = 0\n", "rate_hz = 0.0 is out of range"),
        ("[daemon]\non_stop = 'drop'\n", "not one of hold, torque_off, none"),
        ("[link]\ncommand_retries = 1.5\n", "expected an integer"),
        ("[daemon]\nbaudrate = 1200\n", "baudrate"),
        ("[daemon]\ncycle_on_wrench = 1\n", "expected true or false"),
        ("daemon = 3\n", r"\[daemon\] must be a table"),
        ("[daemonn]\nport = 'x'\n", r"unknown section \[daemonn\]"),
        ("[daemon.extra]\nport = 'x'\n", r"\[daemon\]: unknown key\(s\) extra"),
        ("port = 'x'\n[daemon]\n", r"key 'port' outside any section"),
        ("model = 'm.json'\n", r"key 'model' outside any section; the daemon's sections"),
        ("[arm]\nl2_m = 'long'\n", r"arm\.l2_m"),
        ("[arm]\nlength = 1\n", r"arm: unknown key\(s\) length"),
        ("correction = 1\n", r"\[correction\] must be a table"),
    ],
)
def test_bad_values_are_clear_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "d.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_daemon_config(path)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_daemon_config(tmp_path / "none.toml")


class ConstantMass:
    """A plug-in step: nothing but a fixed mass parameter."""

    def __init__(self, mass_kg: float) -> None:
        self.mass_kg = mass_kg

    def __call__(self, snapshot: Snapshot) -> Correction:
        return Correction(mass_kg=self.mass_kg, method="test")


def make_test_step(options: dict[str, object], model: str | None, arm: ArmParams) -> ConstantMass:
    assert options == {"gain": 2}
    return ConstantMass(float(len(model or "")) + arm.m3_kg)


def test_correction_factory_is_loaded_from_the_config() -> None:
    step = build_step({"factory": f"{__name__}:make_test_step", "gain": 2}, "abc")
    assert isinstance(step, ConstantMass) and step.mass_kg == 3.5  # the default arm's payload
    plug_in = {"factory": f"{__name__}:make_test_step", "gain": 2}
    light = build_step(plug_in, "abc", ArmParams(m3_kg=0.25))
    assert isinstance(light, ConstantMass) and light.mass_kg == 3.25
    # Without a factory: the project's own, whose default method is feedforward.
    assert DEFAULT_FACTORY == "uavarm.host.correct.step:factory"
    hovering = Snapshot(0, state=UavStateEstimate(0))
    default = build_step({}, None)
    assert default(hovering).method == "feedforward"
    assert math.isnan(default(hovering).mass_kg)  # no uav_mass_kg: no mass parameter
    fixed = build_step({"method": "none", "uav_mass_kg": 2.5}, None, ArmParams(m3_kg=0.25))
    none = fixed(hovering)
    assert none.method == "none" and none.roll_rad == none.pitch_rad == none.yaw_rad == 0.0
    assert math.isnan(none.mass_kg)  # no compensation at all: no mass parameter either
    mass = build_step({"method": "mass_only", "uav_mass_kg": 2.5}, None, ArmParams(m3_kg=0.25))
    only = mass(hovering)
    assert only.method == "mass_only" and only.roll_rad == only.pitch_rad == 0.0
    assert only.mass_kg == pytest.approx(2.5 + 0.125 + 0.06 + 0.25)  # UAV + [arm] m1 m2 m3
    with pytest.raises(ConfigError, match=r"package\.module:function"):
        build_step({"factory": "nocolon"}, None)
    with pytest.raises(ConfigError, match="cannot import"):
        build_step({"factory": "no_such_module_xyz:f"}, None)
    with pytest.raises(ConfigError, match="has no function"):
        build_step({"factory": f"{__name__}:nothing_here"}, None)


def test_table_without_sections_gives_defaults() -> None:
    assert config_from_table({}) == DaemonConfig()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"method": "magic"}, r"\[correction\] unknown correction method 'magic'"),
        ({"method": "oracle"}, "exists only in the simulator"),
        ({"method": 3}, r"\[correction\] method: expected text"),
        ({"method": "thesis"}, r"\[correction\] method thesis needs an identified model"),
        ({"mode": "thesis"}, r"\[correction\] unknown key\(s\) mode"),
        ({"mass_kg": 2.5}, r"\[correction\] unknown key\(s\) mass_kg"),
        ({"uav_mass_kg": "heavy"}, r"\[correction\] uav_mass_kg: expected a number"),
        ({"uav_mass_kg": -1.0}, "uav_mass_kg must be positive"),
        ({"residual_switch": 1}, "residual_switch: expected true or false"),
        ({"factory": 7}, r"\[correction\] factory: expected text"),
    ],
)
def test_bad_correction_tables_are_refused(table: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        build_step(table, None)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "not JSON"),
        ('{"format": "uavarm-disturbance-model", "format_', "not JSON"),
        ('{"format": "something-else"}', "not a disturbance model"),
    ],
)
@pytest.mark.parametrize("method", ["feedforward", "none", "thesis"])
def test_a_broken_model_file_is_refused_whatever_the_method(
    tmp_path: Path, content: str, message: str, method: str
) -> None:
    model = tmp_path / "model.json"
    model.write_text(content)
    with pytest.raises(ConfigError, match=f"model {model}: .*{message}"):
        build_step({"method": method}, str(model))
