"""The model file: round trip, validation, and the ``uavarm identify`` command."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from uavarm.cli import main
from uavarm.host.ident import (
    FORMAT_VERSION,
    IdentOptions,
    ModelFileError,
    SearchSpace,
    identify,
    load_dataset,
    load_model,
    model_to_dict,
    save_model,
)
from uavarm.host.ident.modelfile import model_from_dict
from uavarm.host.ident.synthetic import SyntheticFlight, write_log

_QUICK = [
    "--max-delay",
    "2",
    "--max-output-lags",
    "1",
    "--max-input-lags",
    "1",
    "--refine-top",
    "2",
]


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    d = tmp_path_factory.mktemp("logs")
    return [write_log(d / f"f{s}", SyntheticFlight(duration_s=30.0, seed=s)) for s in (41, 42)]


@pytest.fixture(scope="module")
def model(logs: list[Path]):
    space = SearchSpace(max_output_lags=1, max_input_lags=1, max_delay=2, refine_top=2)
    return identify(load_dataset(logs), IdentOptions(space=space)).model


def test_round_trip(model, tmp_path: Path) -> None:
    path = save_model(model, tmp_path / "m.json")
    assert load_model(path) == model


def test_file_records_version_units_structure_and_logs(
    model, logs: list[Path], tmp_path: Path
) -> None:
    content = json.loads(save_model(model, tmp_path / "m.json").read_text())
    assert content["format"] == "uavarm-disturbance-model"
    assert content["format_version"] == FORMAT_VERSION
    assert "force_b_*" in content["units"] and content["ts_s"] == 0.01
    assert {"window", "order", "cutoff_hz", "chosen_by"} <= set(content["savgol"])
    x = content["axes"]["x"]
    assert x["structure"]["inputs"] == ["force_b_x", "torque_b_y"]
    assert {"output_lags", "input_lags", "delay", "feedback", "bias"} <= set(x["structure"])
    assert len(x["parameters"]) == len(x["parameter_names"])
    assert x["fit"]["data"] == "test" and "free_run_fit_pct" in x["fit"]
    assert [Path(entry["path"]) for entry in content["logs"]] == [p.resolve() for p in logs]
    assert all(len(entry["sha256"]) == 64 for entry in content["logs"])
    assert len(content["thesis"]["shared_xy"]["parameters"]) == 4


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format_version=99), "format_version 99"),
        (lambda d: d.update(format="something-else"), "not a disturbance model"),
        (lambda d: d.pop("axes"), "missing key 'axes'"),
        (lambda d: d.update(ts_s=-0.01), "ts_s must be positive"),
        (lambda d: d["axes"]["x"]["parameters"].pop(), "parameters: expected"),
        (lambda d: d["axes"]["x"]["parameter_names"].reverse(), "do not match"),
        (lambda d: d["axes"]["x"]["structure"].update(delay=-1), "delay"),
        (lambda d: d["axes"]["x"]["parameters"].__setitem__(0, "one"), "expected a number"),
        (lambda d: d["axes"].update(w={}), "unknown axis 'w'"),
    ],
)
def test_validation(model, edit, message: str) -> None:
    content = copy.deepcopy(model_to_dict(model))
    edit(content)
    with pytest.raises(ModelFileError, match=message):
        model_from_dict(content)


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="no such model file"):
        load_model(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ModelFileError, match="not JSON"):
        load_model(bad)
    bad.write_text("[]")
    with pytest.raises(ModelFileError):
        load_model(bad)


def test_cli_identify_json_and_figures(logs: list[Path], tmp_path: Path, capsys) -> None:
    out = tmp_path / "model.json"
    figs = tmp_path / "figs"
    code = main(
        ["identify", *map(str, logs), "--out", str(out), "--figures", str(figs), "--json", *_QUICK]
    )
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["model_file"] == str(out)
    assert set(printed["axes"]) >= {"x", "y", "yaw"}
    assert load_model(out).axes.keys() == printed["axes"].keys()
    assert sorted(p.name for p in figs.iterdir()) == sorted(
        f"ident_{a}.png" for a in printed["axes"]
    )


def test_cli_identify_table(logs: list[Path], tmp_path: Path, capsys) -> None:
    code = main(
        ["identify", str(logs[0]), str(logs[1]), "--out", str(tmp_path / "m.json"), *_QUICK]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "fit % on held-out test data" in text and "q = " in text


def test_cli_bad_log_exits_2_with_a_message(tmp_path: Path, capsys) -> None:
    short = write_log(tmp_path / "short", SyntheticFlight(duration_s=2.0))
    code = main(["identify", str(short), "--out", str(tmp_path / "m.json")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("uavarm identify: ") and "too short" in err
    assert not (tmp_path / "m.json").exists()


def test_cli_unheld_out_log_is_refused(tmp_path: Path, capsys) -> None:
    # Long enough to load, too short to hold out select and test chunks.
    log = write_log(tmp_path / "f", SyntheticFlight(duration_s=12.0))
    code = main(["identify", str(log), "--out", str(tmp_path / "m.json")])
    assert code == 2
    assert "too short to hold data out" in capsys.readouterr().err
