"""Physics-only simulator speed: simulated seconds per wall-clock (and per CPU) second.

``measure_sim_speed()`` is what ``uavarm bench`` calls; ``python bench/sim_speed.py`` prints
the figures. The benchmark flies a shipped scenario with the default settings (500 Hz physics,
sensors, attitude lag and servo limits on) and no recording, so it measures the simulator, not
the logger. Target: >= 50x real time.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from uavarm.sim.flight.physics_only import attach_goal_driver
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import load_scenario

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "configs" / "thesis_x_swing.toml"
TARGET_REALTIME_FACTOR = 50.0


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
    us_per_step: float
    target: float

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
    best: SimSpeed | None = None
    for _ in range(max(1, repeats)):
        world = World(scenario, seed)
        attach_goal_driver(world, seed)
        w0, c0 = time.perf_counter(), time.process_time()
        world.advance_to(simulated_s)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        steps = world.physics.steps
        m = SimSpeed(
            scenario.name,
            world.t_s,
            wall,
            cpu,
            steps,
            world.t_s / wall,
            world.t_s / cpu if cpu > 0 else float("inf"),
            wall / steps * 1e6,
            TARGET_REALTIME_FACTOR,
        )
        if best is None or m.wall_s < best.wall_s:
            best = m
    assert best is not None
    return best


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
            f"({m.realtime_factor:.1f}x real time; {m.cpu_realtime_factor:.1f}x per CPU s; "
            f"{m.us_per_step:.1f} us per physics step; target {m.target:.0f}x)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
