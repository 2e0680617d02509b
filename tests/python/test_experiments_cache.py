"""Run cache keys, storage and resuming a sweep without redoing finished runs."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from uavarm.sim.experiments import pool as pool_mod
from uavarm.sim.experiments.cache import RunCache, code_version, run_key
from uavarm.sim.experiments.methods import MethodSpec
from uavarm.sim.experiments.pool import PoolOptions, run_all
from uavarm.sim.experiments.runs import RunSpec, group_failures
from uavarm.sim.experiments.variants import with_noise_factor, with_payload
from uavarm.sim.scenario.config import scenario_from_table

# A short flight: one joint-2 swing; the physics-only mode keeps each run well under a second.
SHORT = scenario_from_table(
    {
        "name": "short_swing",
        "sim": {"duration_s": 3.0},
        "maneuver": [{"kind": "joint", "t": 0.3, "theta2_deg": 150.0, "duration": 0.6}],
    }
)
OPTS = PoolOptions(jobs=1, progress=False, verify_code=False)  # keys name a fake "v1"


def spec(seed: int = 1, method: str = "none", **kw: object) -> RunSpec:
    return RunSpec(SHORT, MethodSpec(method), seed, mode="physics-only", duration_s=3.0, **kw)


def test_keys_depend_on_everything_that_shapes_a_run() -> None:
    base = spec().key("v1")
    assert spec().key("v1") == base
    assert spec(seed=2).key("v1") != base
    assert spec(method="oracle").key("v1") != base
    assert spec().key("v2") != base  # code version
    assert spec(model_sha256="abc").key("v1") != base
    heavier = dataclasses.replace(spec(), scenario=with_payload(SHORT, 0.3))
    assert heavier.key("v1") != base
    opts = dataclasses.replace(spec(), method=MethodSpec("none", {"mass_update": False}))
    assert opts.key("v1") != base
    # Labels are not part of the key: the same flight in two experiments is flown once.
    assert spec(group="sweep:noise", point=1.0).key("v1") == base
    assert dataclasses.replace(spec(), scenario=with_noise_factor(SHORT, 1.0)).key("v1") == base
    assert run_key({"a": 1, "b": 2}) == run_key({"b": 2, "a": 1})


def test_code_version_follows_the_sources(tmp_path: Path) -> None:
    (tmp_path / "sim").mkdir()
    src = tmp_path / "sim" / "physics.py"
    src.write_text("x = 1\n")
    v1 = code_version(tmp_path, extra_files=())
    assert code_version(tmp_path, extra_files=()) == v1
    # Reporting code of the experiments package does not invalidate finished flights.
    (tmp_path / "sim" / "experiments").mkdir()
    (tmp_path / "sim" / "experiments" / "tables.py").write_text("y = 2\n")
    assert code_version(tmp_path, extra_files=()) == v1
    (tmp_path / "host" / "flash").mkdir(parents=True)
    (tmp_path / "host" / "flash" / "upload.py").write_text("w = 4\n")  # never in a flight
    assert code_version(tmp_path, extra_files=()) == v1
    (tmp_path / "sim" / "experiments" / "metrics.py").write_text("z = 3\n")
    v2 = code_version(tmp_path, extra_files=())
    assert v2 != v1
    src.write_text("x = 2\n")
    assert code_version(tmp_path, extra_files=()) != v2
    binary = tmp_path / "program"
    binary.write_bytes(b"\x7fELF")
    assert code_version(tmp_path, extra_files=(binary,)) != code_version(tmp_path, extra_files=())


def test_cache_round_trip_and_damaged_entries(tmp_path: Path) -> None:
    cache = RunCache(tmp_path)
    traces = {"t_s": np.arange(3.0), "err_x_m": np.array([0.0, 0.1, 0.0])}
    cache.save("k1", {"metrics": {"a": 1.0}}, traces)
    assert cache.has("k1")
    assert cache.load("k1") == {"metrics": {"a": 1.0}, "key": "k1"}
    back = cache.traces("k1")
    assert back is not None and np.array_equal(back["err_x_m"], traces["err_x_m"])
    assert not cache.has("k2") and cache.traces("k2") is None
    path = tmp_path / "runs" / "k1"[:2] / "k1.json"
    path.write_text("{ half a fil")
    assert cache.load("k1") is None  # an interrupted write is redone, never trusted
    with pytest.raises(ValueError):
        cache.save("k3", {"x": float("nan")}, traces)  # never a NaN in JSON
    assert not any(p.name.endswith(".tmp") for p in tmp_path.rglob("*"))


def test_resume_skips_finished_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache = RunCache(tmp_path)
    specs = [spec(seed=s) for s in (1, 2, 3)]
    flown: list[int] = []
    real = pool_mod.execute

    def counting(s: RunSpec, key: str):  # type: ignore[no-untyped-def]
        flown.append(s.seed)
        return real(s, key)

    monkeypatch.setattr(pool_mod, "execute", counting)

    def interrupt_after_first(out: object) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_all(specs, cache, "v1", OPTS, on_done=interrupt_after_first)
    assert flown == [1]
    outs = run_all(specs, cache, "v1", OPTS)
    assert flown == [1, 2, 3]  # seed 1 came from the cache
    assert [o.cached for o in outs] == [True, False, False]
    assert all(o.ok for o in outs)
    again = run_all(specs, cache, "v1", OPTS)
    assert flown == [1, 2, 3] and all(o.cached for o in again)
    assert [o.metrics for o in again] == [o.metrics for o in outs]
    fresh = run_all(specs[:1], cache, "v1", dataclasses.replace(OPTS, resume=False))
    assert flown == [1, 2, 3, 1] and not fresh[0].cached
    # Same seed, same numbers: the runs are reproducible.
    assert fresh[0].metrics == outs[0].metrics


def test_a_failed_run_is_reported_and_not_cached(tmp_path: Path) -> None:
    cache = RunCache(tmp_path)
    bad = spec(method="thesis")  # physics-only cannot fly it
    (out,) = run_all([bad], cache, "v1", OPTS)
    assert not out.ok and "whole stack" in out.error
    assert not cache.has(out.key)
    summary = out.summary()
    assert summary["metrics"] is None
    json.dumps(summary, allow_nan=False)
    outs = run_all([bad, spec(seed=2, method="thesis"), spec()], cache, "v1", OPTS)
    (group,) = group_failures(outs)
    assert len(group.runs) == 2 and group.runs[0] == "short_swing thesis seed 1"
    assert group.describe().startswith("2 run(s) failed with: ")


def test_runs_under_other_code_are_refused_not_cached(tmp_path: Path) -> None:
    cache = RunCache(tmp_path)
    checked = dataclasses.replace(OPTS, verify_code=True)
    (out,) = run_all([spec()], cache, "not-the-current-code", checked)
    assert not out.ok and "code" in out.error and not cache.has(out.key)
    (out,) = run_all([spec()], cache, code_version(), checked)
    assert out.ok and cache.has(out.key)
