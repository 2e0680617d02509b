"""Identification before an experiment: random-excitation flights, then ``uavarm identify``.

The flights fly the identification scenario (``configs/ident_random.toml`` by default) with
compensation ``none`` on seeds disjoint from every evaluation seed (:data:`IDENT_SEED_BASE`
upwards; evaluation seeds are small numbers), keep the daemon's flight logs in the cache, and
feed them to the same function ``uavarm identify`` runs. The model file and the fit figures
(thesis figs. 12-14 analogues) are cached under a key of the flights and the options, so a
second experiment reuses them.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rich.console import Console

from uavarm.host.ident import (
    IdentificationError,
    LoadOptions,
    LogDataError,
    identify,
    load_dataset,
    save_model,
)
from uavarm.paths import configs_dir
from uavarm.sim.experiments.cache import RunCache, file_sha256, run_key
from uavarm.sim.experiments.methods import MethodSpec
from uavarm.sim.experiments.pool import PoolOptions, from_cache, run_all
from uavarm.sim.experiments.runs import RunSpec
from uavarm.sim.scenario.config import Scenario, load_scenario, with_profile

IDENT_SCENARIO = configs_dir() / "ident_random.toml"
IDENT_SEED_BASE = 100_000
DEFAULT_IDENT_FLIGHTS = 2


class ModelUnavailable(RuntimeError):
    """Identification failed (the message says why); model-based methods cannot fly."""


@dataclass(frozen=True)
class ModelInfo:
    """The model an experiment uses: file, content hash, where it came from, its fits."""

    path: Path
    sha256: str
    source: str  # "given" or "identified"
    fits: dict[str, Any]
    figures: tuple[Path, ...] = ()
    logs: tuple[Path, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "path": str(self.path),
            "sha256": self.sha256,
            "source": self.source,
            "fits": self.fits,
            "figures": [str(f) for f in self.figures],
            "logs": [str(p) for p in self.logs],
        }


def ident_seeds(count: int) -> tuple[int, ...]:
    """Seeds of the identification flights (never used for evaluation)."""
    return tuple(IDENT_SEED_BASE + i for i in range(count))


def _structure_text(st: dict[str, Any]) -> str:
    base = "ang_err" if st.get("axis") == "yaw" else "vel_err"
    extra = "".join(f" +{f}" for f in st.get("feedback", []) if f != base)
    bias = " +bias" if st.get("bias") else ""
    return f"na{st.get('output_lags')} nb{st.get('input_lags')} nk{st.get('delay')}{extra}{bias}"


def fits_of(model_dict: dict[str, Any]) -> dict[str, Any]:
    """Held-out fit % per axis from a model file's content (selected and thesis forms)."""
    out: dict[str, Any] = {}
    for axis, am in (model_dict.get("axes") or {}).items():
        q = am.get("fit") or {}
        out[axis] = {
            "structure": _structure_text(am.get("structure") or {}),
            "free_run_fit_pct": q.get("free_run_fit_pct"),
            "one_step_fit_pct": q.get("one_step_fit_pct"),
            "test_samples": q.get("samples"),
        }
    thesis = model_dict.get("thesis") or {}
    shared = (thesis.get("shared_xy") or {}).get("fit") or {}
    for axis in ("x", "y", "yaw"):
        if axis not in out:
            continue
        q = shared.get(axis) if axis != "yaw" else ((thesis.get("yaw") or {}).get("fit"))
        if q:
            out[axis]["thesis_free_run_fit_pct"] = q.get("free_run_fit_pct")
            out[axis]["thesis_one_step_fit_pct"] = q.get("one_step_fit_pct")
    q_est = model_dict.get("q")
    if isinstance(q_est, dict):
        out["q_rad_per_mps2"] = q_est.get("q_rad_per_mps2")
    out["skipped"] = model_dict.get("skipped") or {}
    out["savgol"] = model_dict.get("savgol") or {}
    out["split"] = model_dict.get("split") or {}
    return out


def given_model(path: Path) -> ModelInfo:
    """Describe a model file given on the command line.

    Raises
    ------
    ModelUnavailable
        When it cannot be read as JSON.
    """
    try:
        content = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ModelUnavailable(f"model file {path}: {exc}") from exc
    return ModelInfo(path, file_sha256(path), "given", fits_of(content))


def ident_run_specs(
    scenario: Scenario, seeds: Sequence[int], cache: RunCache, code_version: str
) -> list[RunSpec]:
    """Lay out the identification flights, each keeping its log in the cache under its key."""
    specs = []
    for seed in seeds:
        spec = RunSpec(
            scenario,
            MethodSpec("none"),
            seed,
            duration_s=scenario.duration_s,
            group="identification",
        )
        log_dir = cache.root / "ident-logs" / spec.key(code_version)
        specs.append(replace(spec, log_dir=log_dir))
    return specs


def identify_model(
    cache: RunCache,
    code_version: str,
    pool: PoolOptions,
    console: Console,
    flights: int = DEFAULT_IDENT_FLIGHTS,
    scenario_path: Path = IDENT_SCENARIO,
    profile: str | None = None,
) -> ModelInfo:
    """Fly (or find) the identification flights and identify (or find) the model.

    ``profile`` flies them with that flight-controller profile (None: the scenario file's):
    every profile's methods use a model identified from its own flights.

    Raises
    ------
    ModelUnavailable
        When a flight failed or identification rejected the logs.
    """
    scenario = load_scenario(scenario_path)
    if profile is not None:
        scenario = with_profile(scenario, profile)
    specs = ident_run_specs(scenario, ident_seeds(flights), cache, code_version)
    for s in specs:
        key = s.key(code_version)
        assert s.log_dir is not None
        finished = from_cache(s, key, cache) is not None and (s.log_dir / "meta.json").is_file()
        if not finished and s.log_dir.exists():
            shutil.rmtree(s.log_dir)  # an interrupted flight's partial log
        if not finished:
            cache.root.joinpath("runs", key[:2], key + ".json").unlink(missing_ok=True)
    outcomes = run_all(
        specs, cache, code_version, replace(pool, title="identification flights"), console
    )
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise ModelUnavailable(
            "identification flight failed: "
            + "; ".join(f"seed {o.spec.seed}: {o.error}" for o in failed)
        )
    logs = tuple(s.log_dir for s in specs if s.log_dir is not None)
    model_key = run_key({"flights": [s.key(code_version) for s in specs], "what": "model"})
    out_dir = cache.root / "models" / model_key
    model_path = out_dir / "model.json"
    fig_dir = out_dir / "figures"
    if not model_path.is_file():
        console.print(f"identifying the model from {len(logs)} flight logs ...")
        try:
            dataset = load_dataset(list(logs), LoadOptions())
            result = identify(dataset)
        except (LogDataError, IdentificationError, ValueError) as exc:
            raise ModelUnavailable(f"identification failed: {exc}") from exc
        from uavarm.host.ident.figures import plot_all

        out_dir.mkdir(parents=True, exist_ok=True)
        plot_all(result, fig_dir)
        # The model file last: its presence marks the whole step as finished.
        save_model(result.model, model_path)  # atomic
    content = json.loads(model_path.read_text())
    figures = tuple(sorted(fig_dir.glob("*.png"))) if fig_dir.is_dir() else ()
    return ModelInfo(
        model_path, file_sha256(model_path), "identified", fits_of(content), figures, logs
    )
