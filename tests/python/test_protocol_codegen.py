"""The generator: checked-in outputs are current, a schema edit without regenerating is
detected, the schema hash covers what it should, schema errors are clear, parameter defaults
follow uavarm/config.py."""

import math
import shutil
import subprocess
import sys
import tomllib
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
                codegen.INC_OUT, codegen.WIRE_OUT, codegen.RUNTIME_PY, codegen.RUNTIME_CPP):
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
    ],
)
def test_schema_errors_are_clear(mutate, message):
    d = schema_data()
    mutate(d)
    with pytest.raises(SchemaError, match=message):
        parse_schema(d)


def test_param_defaults_follow_the_arm_config():
    arm = ArmParams()
    p = {spec.name: spec.default for spec in M.PARAMS}

    def f32_close(a: float, b: float) -> bool:
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-7)

    for name in ("l1_m", "l2_m", "m1_kg", "m2_kg", "m3_kg", "payload_radius_m", "link_radius_m"):
        assert f32_close(p[name], getattr(arm, name)), name
    for i, name in enumerate(("base_width_m", "base_depth_m", "base_height_m")):
        assert f32_close(p[name], arm.base_size_m[i]), name
    for j, joint in (("j1", arm.joint1), ("j2", arm.joint2)):
        assert p[f"{j}_servo_id"] == joint.servo_id
        assert f32_close(p[f"{j}_gear_ratio"], joint.gear_ratio)
        assert f32_close(p[f"{j}_center_rad"], joint.center_rad)
        assert p[f"{j}_direction"] == joint.direction
        assert f32_close(p[f"{j}_min_rad"], joint.min_rad)
        assert f32_close(p[f"{j}_max_rad"], joint.max_rad)
    assert p["heartbeat_timeout_ms"] == 250
    assert p["preview_samples"] * p["preview_dt_ms"] >= 300  # >= 300 ms of preview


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
