"""Physics-only simulator speed: simulated seconds per wall-clock (and per CPU) second.

``measure_sim_speed()`` is what ``uavarm bench`` calls; ``python bench/sim_speed.py`` prints
the figures. The benchmark flies a shipped scenario with the default settings (500 Hz physics,
sensors, attitude lag and servo limits on) and no recording, so it measures the simulator, not
the logger. Target (issue 22): >= 100x real time.

Side by side, in the same invocation: ``baseline_us``, the CPU time of one evaluation of the
arm model's loads in Python (``ArmModel.loads``, float arithmetic the benchmark flight does
not run), so that ``us_per_baseline`` tells a slower machine from a slower simulator; whether
the step's compiled kernel was used (``kernel``, see ``sim/physics/native.py``); and the
machine's load average.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from uavarm.config import ArmParams
from uavarm.sim.flight.physics_only import attach_goal_driver
from uavarm.sim.flight.world import World
from uavarm.sim.physics.armdyn import ArmModel, arm_masses
from uavarm.sim.physics.rotation import rot_zyx
from uavarm.sim.scenario.config import load_scenario

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "configs" / "thesis_x_swing.toml"
TARGET_REALTIME_FACTOR = 100.0
BASELINE_CALLS = 20000


@dataclass(frozen=True)
class SimSpeed:
    """One measurement."""

    scenario: str
    simulated_s: float
    wall_s: float
    cpu_s: float
    physics_steps: int
    realtime_factor: float  # simulated s per wall s
    cpu_realtime_factor: float  # simulated s per CPU s (less sensitive to a busy machine)
    us_per_step: float  # wall
    cpu_us_per_step: float
    target: float
    ratio_to_target: float  # realtime_factor / target: >= 1 meets it
    kernel: bool  # the physics step's compiled kernel was used
    baseline_us: float  # CPU of one ArmModel.loads in Python, in this process
    us_per_baseline: float  # cpu_us_per_step / baseline_us
    load_average_1min: float

    @property
    def meets_target(self) -> bool:
        """True when the wall-clock factor reaches the target."""
        return self.realtime_factor >= self.target


def measure_sim_speed(
    scenario_path: str | Path = DEFAULT_SCENARIO,
    simulated_s: float = 60.0,
    seed: int = 0,
    repeats: int = 1,
) -> SimSpeed:
    """Fly ``simulated_s`` physics-only ``repeats`` times and report the best run."""
    scenario = load_scenario(scenario_path)
    baseline = baseline_us()
    best: SimSpeed | None = None
    for _ in range(max(1, repeats)):
        world = World(scenario, seed)
        attach_goal_driver(world, seed)
        w0, c0 = time.perf_counter(), time.process_time()
        world.advance_to(simulated_s)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        steps = world.physics.steps
        factor = world.t_s / wall
        cpu_us = cpu / steps * 1e6
        m = SimSpeed(
            scenario.name,
            world.t_s,
            wall,
            cpu,
            steps,
            factor,
            world.t_s / cpu if cpu > 0 else float("inf"),
            wall / steps * 1e6,
            cpu_us,
            TARGET_REALTIME_FACTOR,
            factor / TARGET_REALTIME_FACTOR,
            getattr(world.physics, "_cstep", None) is not None,
            baseline,
            cpu_us / baseline if baseline > 0 else float("inf"),
            os.getloadavg()[0],
        )
        if best is None or m.wall_s < best.wall_s:
            best = m
    assert best is not None
    return best


def baseline_us(calls: int = BASELINE_CALLS) -> float:
    """CPU microseconds of one ``ArmModel.loads`` in Python (the best of three batches)."""
    model = ArmModel(arm_masses(ArmParams(m3_kg=0.5), None, 3e-4, 2.3e-3))
    r = rot_zyx(0.1, -0.2, 0.3)
    best = float("inf")
    for _ in range(3):
        c0 = time.process_time()
        for i in range(calls):
            model.loads(
                r, (0.1, -0.2, 0.05), (0.3, 2.8, 0.5, -1.0 + i * 1e-6), (0.2, 0.0, -0.1),
                (0.5, -0.4, 0.1), 0.2, -0.3, 9.81,
            )  # fmt: skip
        best = min(best, time.process_time() - c0)
    return best / calls * 1e6


def main() -> int:
    """Command-line entry: print the measurement."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(DEFAULT_SCENARIO))
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    m = measure_sim_speed(args.config, args.duration, repeats=args.repeats)
    if args.json:
        print(json.dumps({**asdict(m), "meets_target": m.meets_target}))
    else:
        print(
            f"{m.scenario}: {m.simulated_s:.1f} s simulated in {m.wall_s:.2f} s wall "
            f"({m.realtime_factor:.1f}x real time, {m.ratio_to_target:.2f} of the "
            f"{m.target:.0f}x target; {m.cpu_realtime_factor:.1f}x per CPU s; "
            f"{m.us_per_step:.1f} us wall, {m.cpu_us_per_step:.1f} us CPU per physics step, "
            f"{m.us_per_baseline:.1f} baselines of {m.baseline_us:.2f} us; kernel "
            f"{'on' if m.kernel else 'off'}; load {m.load_average_1min:.1f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
