"""``uavarm identify`` on one 60 s flight log: CPU seconds of the command (target <= 5 s).

``measure_identify_speed()`` is what ``uavarm bench`` calls; ``python bench/identify_speed.py``
prints the figures. The log is an identification flight flown as a user flies one
(``uavarm sim --config configs/ident_random_both.toml --compensation none --seed 11
--log-dir ...``, the whole stack); it is flown once into ``build/bench/`` and kept (``refly``
flies it again). The measurement runs ``uavarm identify LOG --out ...`` with the default
options as a child process and takes its CPU time (user + system, imports included) from
``getrusage``; with ``repeats`` > 1 the median run is reported.

Side by side, in the same invocation: ``baseline_cpu_s``, the CPU of reading the same log
(``load_dataset``: CSV parsing and resampling, work the search does not touch), so that
``cpu_per_baseline`` tells a slower machine from a slower search; and the machine's load
average.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from uavarm.host.ident import LoadOptions, load_dataset

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "configs" / "ident_random_both.toml"
SEED = 11
DEFAULT_LOG = ROOT / "build" / "bench" / f"identify-log-{SCENARIO.stem}-seed{SEED}"
TARGET_CPU_S = 5.0


@dataclass(frozen=True)
class IdentifySpeed:
    """One measurement (the median run of ``repeats``)."""

    log: str
    log_duration_s: float
    cpu_s: float  # the uavarm identify process: user + system, imports included
    wall_s: float
    target_cpu_s: float
    cpu_per_target: float  # <= 1 meets the target
    baseline_cpu_s: float  # load_dataset of the same log, in this process
    cpu_per_baseline: float
    load_average_1min: float
    repeats: int
    cpu_s_min: float
    cpu_s_max: float
    structures: str  # the chosen structure per axis, as a check that the model is the usual one

    @property
    def meets_target(self) -> bool:
        """True when the CPU time is within the target."""
        return self.cpu_s <= self.target_cpu_s


def _uavarm() -> list[str]:
    exe = Path(sys.executable).with_name("uavarm")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "uavarm"]


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def fly_log(log_dir: Path) -> Path:
    """Fly the identification flight into ``log_dir`` (replaced) and return it.

    Raises
    ------
    RuntimeError
        When the flight fails (the message ends with its error output).
    """
    if log_dir.exists():
        shutil.rmtree(log_dir)
    log_dir.parent.mkdir(parents=True, exist_ok=True)
    cmd = [*_uavarm(), "sim", "--config", str(SCENARIO), "--compensation", "none",
           "--seed", str(SEED), "--log-dir", str(log_dir), "-q"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0 or not (log_dir / "meta.json").is_file():
        tail = "\n".join(done.stderr.strip().splitlines()[-3:])
        raise RuntimeError(f"the identification flight failed ({' '.join(cmd)}): {tail}")
    return log_dir


def _structures(model_file: Path) -> str:
    content = json.loads(model_file.read_text())
    parts = []
    for axis, am in content["axes"].items():
        st = am["structure"]
        fb = "+".join(st["feedback"])
        parts.append(
            f"{axis}: na{st['output_lags']} nb{st['input_lags']} nk{st['delay']} {fb}"
            f"{' bias' if st['bias'] else ''} {am['estimator']} "
            f"{am['fit']['free_run_fit_pct']:.1f} %"
        )
    return "; ".join(parts)


@dataclass(frozen=True)
class _Run:
    cpu_s: float
    wall_s: float
    model_file: Path


def _identify_once(log_dir: Path, out_dir: Path) -> _Run:
    model_file = out_dir / "model.json"
    model_file.unlink(missing_ok=True)
    cmd = [*_uavarm(), "identify", str(log_dir), "--out", str(model_file), "-q"]
    c0, w0 = _children_cpu_s(), time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - w0, _children_cpu_s() - c0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {done.stderr.strip()}")
    return _Run(cpu, wall, model_file)


def measure_identify_speed(
    log_dir: str | Path | None = None, repeats: int = 3, refly: bool = False
) -> IdentifySpeed:
    """Time ``uavarm identify`` on one flight log ``repeats`` times; report the median run.

    ``log_dir`` None: the benchmark's own identification flight (flown when missing or when
    ``refly``).
    """
    log = Path(log_dir) if log_dir is not None else DEFAULT_LOG
    if log_dir is None and (refly or not (log / "meta.json").is_file()):
        fly_log(log)
    c0 = time.process_time()
    dataset = load_dataset([log], LoadOptions())
    baseline = time.process_time() - c0
    duration_s = sum(s.duration_s for s in dataset.sources)
    runs: list[IdentifySpeed] = []
    with tempfile.TemporaryDirectory(prefix="uavarm-bench-identify-") as tmp:
        for _ in range(max(1, repeats)):
            run = _identify_once(log, Path(tmp))
            runs.append(
                IdentifySpeed(
                    log=str(log),
                    log_duration_s=duration_s,
                    cpu_s=run.cpu_s,
                    wall_s=run.wall_s,
                    target_cpu_s=TARGET_CPU_S,
                    cpu_per_target=run.cpu_s / TARGET_CPU_S,
                    baseline_cpu_s=baseline,
                    cpu_per_baseline=run.cpu_s / baseline if baseline > 0 else float("inf"),
                    load_average_1min=os.getloadavg()[0],
                    repeats=1,
                    cpu_s_min=run.cpu_s,
                    cpu_s_max=run.cpu_s,
                    structures=_structures(run.model_file),
                )
            )
    cpus = [r.cpu_s for r in runs]
    median = sorted(runs, key=lambda r: r.cpu_s)[(len(runs) - 1) // 2]
    return replace(median, repeats=len(runs), cpu_s_min=min(cpus), cpu_s_max=max(cpus))


def main() -> int:
    """Command-line entry: print the measurement."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log-dir", help="time this flight log instead of the benchmark's own")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--refly", action="store_true", help="fly the benchmark's log again")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    m = measure_identify_speed(args.log_dir, args.repeats, args.refly)
    if args.json:
        print(json.dumps({**asdict(m), "meets_target": m.meets_target}))
    else:
        print(
            f"uavarm identify on {m.log} ({m.log_duration_s:.0f} s of log): {m.cpu_s:.2f} s CPU "
            f"(median of {m.repeats}, {m.cpu_s_min:.2f}-{m.cpu_s_max:.2f}; {m.wall_s:.2f} s "
            f"wall), {m.cpu_per_target:.2f} of the {m.target_cpu_s:.0f} s target; reading the "
            f"log alone {m.baseline_cpu_s:.2f} s CPU ({m.cpu_per_baseline:.1f}x); load "
            f"{m.load_average_1min:.1f}\n{m.structures}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
