"""``uavarm compare``: a real physics-only comparison through the CLI, a short whole-stack
flight, and the shape of the tables, the JSON and the results document."""

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import pytest

from uavarm.cli import main
from uavarm.host.cycle import Correction, CorrectionStatus
from uavarm.sim.experiments.compare import collect, failed_entry
from uavarm.sim.experiments.limits import (
    PickupResult,
    Sweep,
    collect_sweep,
)
from uavarm.sim.experiments.methods import (
    MethodSpec,
    WithoutMassUpdate,
    parse_methods,
    step_factory,
)
from uavarm.sim.experiments.report import ReportInputs, render
from uavarm.sim.experiments.runs import RunOutcome, RunSpec, execute
from uavarm.sim.experiments.tables import markdown_summary, rich_tables, summary_rows
from uavarm.sim.scenario import config as scenario_config
from uavarm.sim.scenario.config import scenario_from_table

REPO = Path(__file__).resolve().parents[2]
PROGRAM = REPO / ".pio" / "build" / "native" / "program"
REQUIRED = (
    "rms_x_m", "rms_y_m", "rms_z_m", "rms_yaw_rad", "peak_x_m", "peak_y_m", "peak_yaw_rad",
    "settle_s", "ee_rms_m", "ratio_to_none_rms_x_m", "ratio_to_none_ee_rms_m",
)  # fmt: skip
SWING = """
name = "short_swing"
[arm]
m3_kg = 0.5
[sim]
duration_s = 4.0
[[maneuver]]
kind = "joint"
t = 0.5
theta2_deg = 140.0
duration = 0.8
"""


def test_compare_cli_physics_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "swing.toml"
    cfg.write_text(SWING)
    argv = [
        "compare", "--physics-only", "--methods", "none,oracle", "--config", str(cfg),
        "--seeds", "1", "--jobs", "1", "--cache", str(tmp_path / "cache"), "--json",
        "--no-progress", "--out", str(tmp_path / "out"),
    ]  # fmt: skip
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["methods"]) == {"none", "oracle"}
    for m in data["methods"].values():
        assert all(k in m for k in REQUIRED)
        assert m["runs"] == 1
    none, oracle = data["methods"]["none"], data["methods"]["oracle"]
    # The swing displaces the UAV by centimetres; the oracle removes most of it.
    assert none["peak_x_m"] > 0.03
    assert oracle["ratio_to_none_rms_x_m"] < 0.5
    assert oracle["ee_rms_m"] < 0.5 * none["ee_rms_m"]
    assert data["scenarios"]["short_swing"]["methods"]["none"]["rms_x_m"] == none["rms_x_m"]
    assert (tmp_path / "out" / "compare_short_swing.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "out" / "compare.json").read_text())["methods"] == data["methods"]
    # Asking for a method this mode cannot fly: the rest runs, exit status 3.
    argv[3] = "none,thesis"
    assert main(argv) == 3
    data = json.loads(capsys.readouterr().out)
    assert "thesis" in data["unavailable"] and set(data["methods"]) == {"none"}


def test_compare_cli_rejects_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--methods", "none,bogus"]) == 2
    assert "unknown method bogus" in capsys.readouterr().err
    assert main(["compare", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["compare", "--seeds", "0"]) == 2
    out = tmp_path / "results.md"
    assert main(["limits", "--methods", "bogus", "--out", str(out)]) == 2
    assert main(["limits", "--model", str(tmp_path / "none.json"), "--out", str(out),
                 "--cache", str(tmp_path / "c")]) == 2  # fmt: skip
    assert "none.json" in capsys.readouterr().err
    assert not out.exists()  # nothing flown, nothing written


def test_methods_parse_and_plain_none_needs_no_module() -> None:
    assert [m.name for m in parse_methods("none, oracle")] == ["none", "oracle"]
    with pytest.raises(ValueError, match="twice"):
        parse_methods("none,none")
    assert MethodSpec("none", label="x").name == "x"
    assert MethodSpec("none").key() != MethodSpec("none", {"mass_update": True}).key()
    try:
        import uavarm.sim.wholestack.compensation  # noqa: F401
    except ModuleNotFoundError:
        assert step_factory(MethodSpec("none"), None) is None
        assert step_factory(MethodSpec("none", {"mass_update": False}), None) is None


def test_mass_update_off_withholds_only_the_mass() -> None:
    inner = lambda snapshot: Correction(  # noqa: E731
        pitch_rad=0.02, yaw_rad=0.01, mass_kg=3.1, method="none", status=CorrectionStatus.ACTIVE
    )
    out = WithoutMassUpdate(inner)(None)  # type: ignore[arg-type]
    assert math.isnan(out.mass_kg)
    assert (out.pitch_rad, out.yaw_rad, out.status) == (0.02, 0.01, CorrectionStatus.ACTIVE)


@pytest.mark.skipif(not PROGRAM.is_file(), reason="native firmware not built (make native)")
def test_none_leaves_the_mass_parameter_and_mass_only_follows_a_pick_up() -> None:
    from uavarm.sim.wholestack.flight import fly

    sc = scenario_from_table(
        {
            "name": "pickup",
            "arm": {"m3_kg": 0.0},
            "maneuver": [{"kind": "payload", "t": 0.5, "mass_kg": 0.5}],
        }
    )
    final: dict[str, float] = {}
    for method in ("none", "mass_only"):
        factory = step_factory(MethodSpec(method), None)
        r = fly(sc, duration_s=3.0, seed=1, compensation=method, step_factory=factory)
        masses = r.series["mass_parameter_kg"]
        final[method] = float(masses[-1])
        if method == "none":  # the take-off mass throughout: nothing sets it
            assert float(masses.min()) == pytest.approx(float(masses.max()))
    take_off = 2.6 + 0.125 + 0.06  # UAV + arm, no payload
    assert final["none"] == pytest.approx(take_off, abs=1e-6)
    assert final["mass_only"] == pytest.approx(take_off + 0.5, abs=0.02)


@pytest.mark.skipif(not PROGRAM.is_file(), reason="native firmware not built (make native)")
def test_short_whole_stack_flight_agrees_with_physics_only() -> None:
    sc = scenario_from_table(
        {
            "name": "short_swing",
            "arm": {"m3_kg": 0.5},
            "maneuver": [{"kind": "joint", "t": 0.5, "theta2_deg": 140.0, "duration": 0.8}],
        }
    )
    ws = execute(RunSpec(sc, MethodSpec("none"), 3, duration_s=4.0), "k")
    po = execute(RunSpec(sc, MethodSpec("none"), 3, mode="physics-only", duration_s=4.0), "k")
    assert ws.ok and po.ok, (ws.error, po.error)
    assert ws.metrics is not None and po.metrics is not None
    # The firmware plans its own minimum-jerk move; the physics-only driver a similar one.
    assert ws.metrics.peak_x_m == pytest.approx(po.metrics.peak_x_m, rel=0.25)
    assert ws.metrics.ee_rms_m == pytest.approx(po.metrics.ee_rms_m, rel=0.25)
    assert ws.metrics.joint_speed_peak_rad_s[1] > 0.5
    assert ws.rejected_moves == 0


# Above frame M: the goal driver and the firmware refuse it in flight. Load refuses it first;
# the tests below switch that check off to reach the in-flight path.
REFUSED_REACH = """
name = "refused_reach"
[sim]
duration_s = 2.0
[[maneuver]]
kind = "joint"
t = 0.3
theta2_deg = 160.0
duration = 0.4
[[maneuver]]
kind = "cartesian"
t = 0.8
target_m = [0.2, 0.0, 0.05]
duration = 0.4
"""


@pytest.fixture
def reach_unchecked(monkeypatch: pytest.MonkeyPatch) -> None:
    """Load scenarios without the reach check (the flight still refuses such a target)."""
    monkeypatch.setattr(scenario_config, "reach_problems", lambda arm, maneuver: [])


@pytest.mark.usefixtures("reach_unchecked")
def test_a_refused_maneuver_fails_the_run_in_compare(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "refused.toml"
    cfg.write_text(REFUSED_REACH)
    argv = [
        "compare", "--physics-only", "--methods", "none,oracle", "--config", str(cfg),
        "--seeds", "1", "--jobs", "1", "--cache", str(tmp_path / "cache"), "--json",
        "--no-progress",
    ]  # fmt: skip
    assert main(argv) == 1
    data = json.loads(capsys.readouterr().out)
    # Not pooled as if the move had happened: no method has a run to summarise.
    assert all(m.get("runs", 0) == 0 for m in data["methods"].values())
    failed = {f["method"]: f for f in data["failed"]}
    assert set(failed) == {"none", "oracle"}
    for f in failed.values():
        assert f["rejected_moves"] == 1 and len(f["refused"]) == 1
        assert "cartesian move at t = 0.8 s" in f["refused"][0]
        assert "1 maneuver(s) refused in flight" in f["error"]
    # Text: the same runs reported failed, with the refusal; never cached as finished.
    assert main([a for a in argv if a != "--json"]) == 1
    out = capsys.readouterr().out
    assert "failed:" in out and "refused in flight" in out and "cartesian move" in out


@pytest.mark.skipif(not PROGRAM.is_file(), reason="native firmware not built (make native)")
@pytest.mark.usefixtures("reach_unchecked")
def test_a_maneuver_the_firmware_nacks_fails_the_whole_stack_run() -> None:
    sc = scenario_from_table(tomllib.loads(REFUSED_REACH))
    out = execute(RunSpec(sc, MethodSpec("none"), 1, duration_s=2.0), "k")
    assert not out.ok and out.metrics is None
    assert out.rejected_moves == 1
    assert "SET_CARTESIAN_TARGET" in out.refused[0] and "NACKED" in out.refused[0]
    entry = failed_entry(out)
    assert entry["rejected_moves"] == 1 and entry["refused"] == list(out.refused)
    assert out.summary()["refused"] == list(out.refused)


def synthetic(
    methods: dict[str, float], group: str = "compare", point: float = 0.0, scenario_name: str = "s"
) -> list[RunOutcome]:
    from uavarm.sim.experiments.metrics import RunMetrics

    sc = scenario_from_table({"name": scenario_name})
    out = []
    for name, scale in methods.items():
        for seed in (1, 2):
            m = RunMetrics(
                rms_x_m=0.05 * scale, rms_y_m=0.04 * scale, rms_z_m=0.002,
                rms_yaw_rad=0.001 * scale, peak_x_m=0.1 * scale, peak_y_m=0.08 * scale,
                peak_z_m=0.005, peak_yaw_rad=0.003 * scale, rms_pos_m=0.06 * scale,
                ee_rms_m=0.07 * scale, ee_peak_m=0.15 * scale, ee_total_rms_m=0.07 * scale,
                ee_total_peak_m=0.15 * scale, settle_s=2.0 * scale, settle_yaw_s=0.0,
                settle_z_s=0.0, window_start_s=1.0, window_end_s=10.0, motion_end_s=7.0,
                planned_end_s=7.0,
                flight_end_s=13.0, samples=900, joint_speed_peak_rad_s=(0.5, 1.0),
                joint_lag_peak_rad=(0.01, 0.02),
                correction_tilt_peak_rad=0.0 if name == "none" else 0.05 * scale,
                correction_yaw_peak_rad=0.0, quiet_rms_pos_m=0.002, quiet_ee_rms_m=0.0025,
            )  # fmt: skip
            spec = RunSpec(sc, MethodSpec(name), seed, group=group, point=point)
            out.append(RunOutcome(spec, f"{name}{seed}", m))
    return out


def test_tables_json_and_document_shape() -> None:
    scales = {"none": 1.0, "thesis": 0.7, "mirrored": 1.0, "feedforward": 0.2, "oracle": 0.1}
    methods = tuple(MethodSpec(n) for n in scales)
    result = collect(synthetic(scales), methods, (1, 2))
    rows = summary_rows(result.methods)
    assert [r[0] for r in rows] == list(scales)
    assert rows[3][12] == "-80 %"  # feedforward x vs none
    md = markdown_summary(result.methods)
    assert md.count("\n") == 1 + len(scales)
    assert len(rich_tables("t", result.methods)) == 2
    data = json.loads(json.dumps(result.to_json(), allow_nan=False))
    assert data["methods"]["feedforward"]["ratio_to_none_rms_x_m"] == pytest.approx(0.2)
    assert data["methods"]["thesis"]["ratio_to_none_settle_s"] == pytest.approx(0.7)

    base = scenario_from_table({"name": "s"})
    sweep = Sweep("payload", "payload", "kg", (0.0, 0.5), (base, base))
    sweep_outs = synthetic(scales, "sweep:payload", 0.0) + synthetic(
        {k: 2 * v for k, v in scales.items()}, "sweep:payload", 0.5
    )
    sw = collect_sweep(sweep, sweep_outs, list(scales))
    assert sw.series("ee_rms_m")["none"] == pytest.approx([0.07, 0.14])
    doc = render(
        ReportInputs(
            command="uavarm limits --out docs/results.md",
            date_utc="2025-01-01 00:00 UTC",
            commit="abc1234",
            compare=result,
            variants=None,
            variant_scenarios=(),
            sweeps=(sw,),
            pickup=PickupResult({}),
            pickup_final_mass_kg={},
            model=None,
            figures={"compare_s": "figures/compare_s.png"},
            flights=20,
            cached=5,
        )
    )
    assert doc.startswith("# Results")
    assert "**Generated** by `uavarm limits --out docs/results.md`" in doc
    assert "commit `abc1234`" in doc and "Do not edit by hand" in doc
    # Issue 17's target: 90 % in x and y, 75 % in yaw; -80 % meets yaw only.
    assert "Target of issue 17" in doc and "**not met**" in doc
    assert "x -80 % (NOT met)" in doc and "yaw -80 % (met)" in doc
    assert "![s: error over time" in doc and "figures/compare_s.png" in doc
    assert "| 0.5 kg |" in doc
    worse = collect(synthetic({**scales, "feedforward": 0.3}), methods, (1, 2))
    doc2 = render(
        ReportInputs(
            command="c",
            date_utc="d",
            commit="e",
            compare=worse,
            variants=None,
            variant_scenarios=(),
            sweeps=(),
            pickup=PickupResult({}),
            pickup_final_mass_kg={},
            model=None,
            figures={},
            flights=1,
            cached=0,
        )
    )
    assert "**not met**" in doc2 and "NOT met" in doc2
    assert not math.isnan(worse.methods["feedforward"].rms["rms_x_m"])


def test_limits_sections_are_computed_from_the_sweeps() -> None:
    from uavarm.sim.experiments.report import limits_section, pickup_section
    from uavarm.sim.experiments.variants import with_attitude_time_constant, with_noise_factor

    scales = {"none": 1.0, "feedforward": 0.1, "oracle": 0.08}
    methods = tuple(MethodSpec(n) for n in scales)
    base = scenario_from_table(
        {"name": "s", "maneuver": [{"kind": "payload", "t": 1.0, "mass_kg": 0.5}]}
    )
    noise = Sweep(
        "noise",
        "sensor noise",
        "x",
        (0.0, 1.0, 10.0),
        tuple(with_noise_factor(base, v) for v in (0.0, 1.0, 10.0)),
    )
    outs = (
        synthetic(scales, "sweep:noise", 0.0)
        + synthetic(scales, "sweep:noise", 1.0)
        + synthetic({"none": 1.2, "feedforward": 1.2, "oracle": 0.3}, "sweep:noise", 10.0)
    )
    # At 10x noise feedforward corrects no more: its largest tilt correction is zero.
    outs = [
        dataclasses.replace(o, metrics=dataclasses.replace(o.metrics, correction_tilt_peak_rad=0.0))
        if o.spec.point == 10.0 and o.spec.method.name == "feedforward" and o.metrics
        else o
        for o in outs
    ]
    att = Sweep(
        "attitude", "attitude", "s", (0.05, 0.09), (with_attitude_time_constant(base, 0.05), base)
    )
    outs += synthetic(scales, "sweep:attitude", 0.05)
    outs += synthetic({k: 1.5 * v for k, v in scales.items()}, "sweep:attitude", 0.09)
    names = list(scales)
    sweeps = (collect_sweep(noise, outs, names), collect_sweep(att, outs, names))
    compare = collect(synthetic(scales), methods, (1, 2))
    pickup_runs = synthetic({"mass parameter not updated": 1.0, "mass update": 1.0}, "pickup")
    from uavarm.sim.experiments.limits import collect_pickup

    inputs = ReportInputs(
        command="c", date_utc="d", commit="e", compare=compare, variants=None,
        variant_scenarios=(), sweeps=sweeps,
        pickup=collect_pickup([dataclasses.replace(o, spec=dataclasses.replace(
            o.spec, scenario=base)) for o in pickup_runs]),
        pickup_final_mass_kg={"mass parameter not updated": 2.785, "mass update": 2.785},
        model=None, figures={}, flights=1, cached=0,
    )  # fmt: skip
    text = limits_section(inputs)
    assert "feedforward 0.3 -> 0.0 deg (switched off)" in text
    assert "oracle" in text and "still correcting" in text
    assert "### Where the limits come from (measured)" in text
    # Attitude: feedforward 0.7 cm at tau 0.05 s, 1.05 cm at 0.09 s -> adds 0.35 cm.
    assert "| feedforward | attitude bandwidth (tau 0.09 s vs 0.05 s) | 0.35 cm |" in text
    assert "| feedforward | floor before any arm motion (bias and noise) | 0.25 cm |" in text
    pick = pickup_section(inputs)
    assert "did not change" not in pick and "left the parameter at 2.785 kg" in pick
    assert "true mass after the pick-up is 3.285 kg" in pick
