"""The generator: checked-in outputs are current, a schema edit without regenerating is
detected, the schema hash covers what it should, schema errors are clear, parameter defaults
follow uavarm/config.py."""

import dataclasses
import math
import shutil
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from uavarm.config import ArmParams
from uavarm.protocol import codegen
from uavarm.protocol import messages as M
from uavarm.protocol.schema import SCHEMA_PATH, SchemaError, load_schema, parse_schema

ROOT = Path(__file__).resolve().parents[2]


def schema_data() -> dict:
    with SCHEMA_PATH.open("rb") as fh:
        return tomllib.load(fh)


def test_checked_in_outputs_are_current():
    # Run as `make protocol`'s command line does, in a fresh interpreter.
    result = subprocess.run(
        [sys.executable, "-m", "uavarm.protocol.codegen", "--check"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "current" in result.stdout


@pytest.fixture
def repo_copy(tmp_path):
    """The generator's inputs and outputs copied to a scratch root."""
    for rel in ("protocol/schema.toml", "docs/protocol.md", codegen.PY_OUT, codegen.CPP_OUT,
                codegen.INC_OUT, codegen.WIRE_OUT, codegen.PARAMS_OUT, codegen.RUNTIME_PY,
                codegen.RUNTIME_CPP):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    shutil.copytree(ROOT / codegen.VECTOR_DIR, tmp_path / codegen.VECTOR_DIR)
    return tmp_path


def test_schema_change_without_regenerating_is_detected(repo_copy, capsys):
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 0
    schema = repo_copy / "protocol/schema.toml"
    text = schema.read_text()
    edited = text.replace('{ name = "enable", type = "u8"', '{ name = "enable", type = "u16"')
    assert edited != text
    schema.write_text(edited)
    capsys.readouterr()
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 1
    err = capsys.readouterr().err
    for rel in (codegen.PY_OUT, codegen.CPP_OUT, codegen.INC_OUT, "protocol/vectors/torque.hex",
                "docs/protocol.md"):
        assert rel in err
    # Regenerating makes it current again; a vector for a removed message is flagged.
    assert codegen.main(["--root", str(repo_copy)]) == 0
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 0
    (repo_copy / "protocol/vectors/gone.hex").write_text("00\n")
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 1
    assert "gone.hex" in capsys.readouterr().err


def test_hand_edit_of_a_generated_file_is_detected(repo_copy, capsys):
    header = repo_copy / codegen.CPP_OUT
    header.write_text(header.read_text().replace("kSchemaHash = 0x", "kSchemaHash = 0x1"))
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 1
    assert codegen.CPP_OUT in capsys.readouterr().err


def test_runtime_edit_without_regenerating_is_detected(repo_copy, capsys):
    # The C++ runtime is copied next to the generated header; the Python one is imported,
    # and messages.py names the version it was generated against.
    wire = repo_copy / codegen.RUNTIME_CPP
    wire.write_text(wire.read_text().replace("namespace uavarm::proto::wire {",
                                             "namespace uavarm::proto::wire {\n// edited"))
    prelude = repo_copy / codegen.RUNTIME_PY
    prelude.write_text(prelude.read_text() + "\n# edited\n")
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 1
    err = capsys.readouterr().err
    assert codegen.WIRE_OUT in err and codegen.PY_OUT in err
    assert codegen.CPP_OUT not in err  # the header only includes the copy
    assert codegen.main(["--root", str(repo_copy)]) == 0
    assert "// edited" in (repo_copy / codegen.WIRE_OUT).read_text()
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 0
    (repo_copy / codegen.RUNTIME_CPP).unlink()
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 2
    assert "runtime source missing" in capsys.readouterr().err


def test_runtime_sources_are_what_the_outputs_use():
    wire = (ROOT / codegen.RUNTIME_CPP).read_text()
    copy = (ROOT / codegen.WIRE_OUT).read_text()
    assert copy.endswith(wire) and "COPIED" in copy.splitlines()[0]
    assert '#include "uavarm_wire.hpp"' in (ROOT / codegen.CPP_OUT).read_text()
    assert "namespace wire" not in (ROOT / codegen.CPP_OUT).read_text()  # not pasted in
    prelude = (ROOT / codegen.RUNTIME_PY).read_text()
    messages = (ROOT / codegen.PY_OUT).read_text()
    assert f"prelude.py sha256 {codegen.digest(prelude)}" in messages
    assert "class Message" not in messages  # imported, not pasted in
    assert M.Message.__module__ == "uavarm.protocol.runtime.prelude"


def test_broken_schema_is_reported_not_raised(repo_copy, capsys):
    (repo_copy / "protocol/schema.toml").write_text("[protocol\n")
    assert codegen.main(["--check", "--root", str(repo_copy)]) == 2
    assert "schema.toml" in capsys.readouterr().err


def test_hash_is_in_both_outputs_and_the_docs():
    schema = load_schema()
    h = f"0x{schema.schema_hash:08X}"
    assert schema.schema_hash == M.SCHEMA_HASH
    assert f"kSchemaHash = {h}u" in (ROOT / codegen.CPP_OUT).read_text()
    assert h in (ROOT / "docs/protocol.md").read_text()


def test_hash_covers_wire_meaning_not_prose():
    base = parse_schema(schema_data()).schema_hash
    doc = schema_data()
    doc["message"][0]["doc"] = "reworded"
    doc["message"][0]["fields"][0]["unit"] = "furlong"
    doc["param"][0]["default"] = 0.07
    assert parse_schema(doc).schema_hash == base
    for mutate in (
        lambda d: d["message"][2]["fields"][0].update(type="f32[3]"),
        lambda d: d["message"][2]["fields"][0].update(name="angle_rad"),
        lambda d: d["message"][2].update(id=0x3F),
        lambda d: d["message"][2].update(name="SET_JOINTS"),
        lambda d: d["enum"][0]["values"][1].update(value=9),
        lambda d: d["param"][0].update(id=0x70),
        lambda d: d["protocol"].update(version=2),
    ):
        d = schema_data()
        mutate(d)
        assert parse_schema(d).schema_hash != base


def _message(d: dict, name: str) -> dict:
    """The schema's message called ``name`` (by name: a message added moves the indices)."""
    return next(m for m in d["message"] if m["name"] == name)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["message"][1].update(id=d["message"][0]["id"]), "duplicate message ids"),
        (lambda d: d["message"][1]["fields"][0].update(type="f64"), "unknown type"),
        (lambda d: d["message"][1]["fields"][0].update(type="f32[200]"), "max_body_bytes"),
        (lambda d: d["message"][3]["fields"][1].update(enum="Nope"), "unknown enum"),
        (lambda d: d["message"][1].update(direction="fw_to_host"), "ids are"),
        (lambda d: d["param"][0].update(default=9.0), "min <= default <= max"),
        (lambda d: d["message"][1]["fields"][0].update(colour="red"), "unknown key"),
        (lambda d: d["param"][0].update(struct="nowhere"), "struct must be one of"),
        (lambda d: d["param"][0].update(field="l1 m"), "dotted path"),
        (lambda d: d["param"][1].update(field="l1_m"), "another's destination"),
        (lambda d: d["param"][0].update(policy="sometimes"), "policy must be one of"),
        (lambda d: d["param"][0].pop("policy"), "missing key 'policy'"),
        (lambda d: d["param"][0].update(less_than="l1_m"), "no other param"),
        (lambda d: d["param"][1].update(nonzero=True), "0 within min..max"),
        (lambda d: d["struct"][0]["fields"][0].update(type="f32[200]"), "max_body_bytes"),
        (lambda d: _message(d, "WRENCH")["fields"][1].update(struct="Nope"), "unknown struct"),
    ],
)
def test_schema_errors_are_clear(mutate, message):
    d = schema_data()
    mutate(d)
    with pytest.raises(SchemaError, match=message):
        parse_schema(d)


def _paths(obj: object, prefix: str = "") -> list[str]:
    """Every scalar field of a dataclass, dotted (``joint1.min_rad``)."""
    out = []
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out += _paths(value, f"{prefix}{f.name}.")
        else:
            out.append(f"{prefix}{f.name}")
    return out


def test_the_arm_config_is_the_schemas_arm_parameters():
    # Every ArmParams field is one [[param]] struct = "arm" and the other way round, and its
    # default is exactly the schema's (not a float32 of it: the simulator's arm is that).
    arm = ArmParams()
    fields = M.PARAM_FIELDS["arm"]
    assert sorted(_paths(arm)) == sorted(fields)
    for path, spec in fields.items():
        assert M.field_value(arm, path) == spec.default, path
        assert type(M.field_value(arm, path)) is (float if spec.type == M.ParamType.F32 else int)
    assert arm.joint2.gear_ratio == 8.0 / 3.0 and arm.joint1.min_rad == -math.radians(150.0)
    assert M.PARAMS_BY_NAME["heartbeat_timeout_ms"].default == 250
    p = {spec.name: spec.default for spec in M.PARAMS}
    assert p["preview_samples"] * p["preview_dt_ms"] >= 300  # >= 300 ms of preview


def test_every_parameter_has_one_destination_and_a_policy():
    schema = load_schema()
    assert {p.struct for p in schema.params} == set(M.PARAM_FIELDS)
    assert sum(len(v) for v in M.PARAM_FIELDS.values()) == len(M.PARAMS)
    for spec in M.PARAMS:
        assert M.PARAM_FIELDS[spec.struct][spec.field] is spec
        assert spec.policy in ("any_time", "torque_off_only")
    # The servo settings only with torque off; the ordered pairs and the non-zero directions.
    assert {s.name for s in M.PARAMS if s.policy == "torque_off_only"} == {
        f"j{j}_{n}" for j in (1, 2) for n in ("servo_id", "gear_ratio", "center_rad", "direction")}
    assert {(s.name, s.less_than) for s in M.PARAMS if s.less_than} == {
        ("j1_min_rad", "j1_max_rad"), ("j2_min_rad", "j2_max_rad")}
    assert {s.name for s in M.PARAMS if s.nonzero} == {"j1_direction", "j2_direction"}


def test_param_values_configure_a_struct_by_the_generated_mapping():
    arm = replace(ArmParams(), m3_kg=0.25, payload_radius_m=0.02)
    sent = dict(M.param_values(M.PARAM_FIELDS["arm"], arm, policy="any_time"))
    assert sent[M.ParamId.M3_KG] == 0.25 and sent[M.ParamId.PAYLOAD_RADIUS_M] == 0.02
    assert sent[M.ParamId.J1_MIN_RAD] == arm.joint1.min_rad
    assert M.ParamId.J1_SERVO_ID not in sent  # torque_off_only
    every = M.param_values(M.PARAM_FIELDS["arm"], arm)
    assert [pid for pid, _ in every] == sorted(p.id for p in M.PARAMS if p.struct == "arm")
    assert M.param_defaults(M.PARAM_FIELDS["motion"]) == {
        "max_vel_rad_s[0]": 2.0, "max_acc_rad_s2[0]": 8.0,
        "max_vel_rad_s[1]": 1.0, "max_acc_rad_s2[1]": 4.0}


def test_cpp_loaders_write_each_parameter_once_with_the_schemas_defaults():
    header = (ROOT / codegen.PARAMS_OUT).read_text()
    schema = load_schema()
    for struct in ("arm", "motion", "uav", "app"):
        body = header.split(f"constexpr void load_{struct}(", 1)[1].split("\n}\n", 1)[0]
        want = [p for p in schema.params if p.struct == struct]
        assert body.count("    out.") == len(want)
        for p in want:
            assert f"    out.{p.field} = " in body and f"  // {p.name}" in body
    defaults = header.split("constexpr float kDefaults[kParamCount] = {", 1)[1].split("};")[0]
    assert len(defaults.strip().splitlines()) == len(schema.params)


def test_handshake_layout_is_frozen():
    # HELLO and HELLO_REPLY must stay readable by every other schema version.
    assert (M.Hello.MSG_ID, [(f.name, f.scalar, f.count) for f in M.Hello.FIELDS]) == (
        0x01, [("host_schema_hash", "u32", 0), ("host_time_us", "u32", 0)])
    assert M.HelloReply.MSG_ID == 0x81
    assert [(f.name, f.scalar, f.count) for f in M.HelloReply.FIELDS][:5] == [
        ("hello_seq", "u16", 0), ("result", "u8", 0), ("schema_hash", "u32", 0),
        ("protocol_version", "u8", 0), ("fw_version", "u8", 3)]


def test_preview_chunks_fit_and_cover_the_maximum():
    assert len(M.WrenchPreview().force_b_n) == M.PREVIEW_CHUNK_SAMPLES * 3
    assert M.WrenchPreview.BODY_BYTES <= M.MAX_BODY_BYTES
    assert M.MAX_WIRE_BYTES <= 512
    assert M.PARAMS_BY_NAME["preview_samples"].max == M.PREVIEW_MAX_SAMPLES
