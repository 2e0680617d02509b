"""Whole-stack simulator speed: world + native firmware + host daemon, in lockstep.

``measure_stack_speed()`` is what ``uavarm bench`` calls; ``python bench/stack_speed.py``
prints the figures. It flies a shipped scenario with ``uavarm.sim.wholestack.flight.fly`` (the
native firmware build over the lockstep socket, the daemon over the pty, the flight log
written as in any flight) and reports simulated seconds per wall-clock second, the CPU time
of the simulator process and of the firmware process, and the lockstep traffic: round trips
between the simulator and the firmware ("wakeups", each a socket exchange) and the
firmware's own loop wake-ups (most run inside a lookahead horizon, without a round trip).
Target: >= 10x real time (60 s in 6 s). With ``repeats`` > 1 the run with the median wall
time is reported (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from unittest import mock

from uavarm.sim.scenario.config import load_scenario
from uavarm.sim.wholestack import flight
from uavarm.sim.wholestack.stack import LockstepStack

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "configs" / "ident_random.toml"
TARGET_REALTIME_FACTOR = 10.0


@dataclass(frozen=True)
class StackSpeed:
    """One measurement (the median run of ``repeats``)."""

    scenario: str
    simulated_s: float
    wall_s: float
    realtime_factor: float  # simulated s per wall s
    wakeups: int  # lockstep round trips (ADVANCE + YIELD)
    target: float
    cpu_s: float  # the simulator process (physics, servos, daemon)
    firmware_cpu_s: float  # the native firmware process
    cpu_realtime_factor: float  # simulated s per CPU s of both processes
    wakeups_per_s: float  # round trips per simulated second
    firmware_wakeups: int  # wake-ups of the firmware's loop, with and without a round trip
    firmware_wakeups_per_s: float
    repeats: int
    wall_s_min: float
    wall_s_max: float

    @property
    def meets_target(self) -> bool:
        """True when the wall-clock factor reaches the target."""
        return self.realtime_factor >= self.target


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _fly_once(scenario_path: str | Path, simulated_s: float, seed: int) -> StackSpeed:
    scenario = load_scenario(scenario_path)
    stacks: list[LockstepStack] = []

    class Observed(LockstepStack):
        """The stack fly() builds, kept for its lockstep counters."""

        def __init__(self, *args: object, **kwargs: object) -> None:
            super().__init__(*args, **kwargs)  # type: ignore[arg-type]
            stacks.append(self)

    fw0 = _children_cpu_s()
    w0, c0 = time.perf_counter(), time.process_time()
    with mock.patch.object(flight, "LockstepStack", Observed):
        result = flight.fly(scenario, duration_s=simulated_s, seed=seed)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    fw_cpu = _children_cpu_s() - fw0  # the firmware has exited and been waited for
    stats = stacks[0].stats
    sim_s = result.duration_s
    return StackSpeed(
        scenario=scenario.name,
        simulated_s=sim_s,
        wall_s=wall,
        realtime_factor=sim_s / wall,
        wakeups=stats.wakeups,
        target=TARGET_REALTIME_FACTOR,
        cpu_s=cpu,
        firmware_cpu_s=fw_cpu,
        cpu_realtime_factor=sim_s / (cpu + fw_cpu),
        wakeups_per_s=stats.wakeups / sim_s,
        firmware_wakeups=stats.firmware_wakeups,
        firmware_wakeups_per_s=stats.firmware_wakeups / sim_s,
        repeats=1,
        wall_s_min=wall,
        wall_s_max=wall,
    )


def measure_stack_speed(
    scenario_path: str | Path = DEFAULT_SCENARIO,
    simulated_s: float = 60.0,
    seed: int = 0,
    repeats: int = 1,
) -> StackSpeed:
    """Fly ``simulated_s`` of the whole stack ``repeats`` times; report the median run."""
    runs = [_fly_once(scenario_path, simulated_s, seed) for _ in range(max(1, repeats))]
    walls = [r.wall_s for r in runs]
    median = sorted(runs, key=lambda r: r.wall_s)[(len(runs) - 1) // 2]
    return replace(median, repeats=len(runs), wall_s_min=min(walls), wall_s_max=max(walls))


def main() -> int:
    """Command-line entry: print the measurement."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(DEFAULT_SCENARIO))
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    m = measure_stack_speed(args.config, args.duration, args.seed, args.repeats)
    if args.json:
        print(json.dumps({**asdict(m), "meets_target": m.meets_target}))
    else:
        print(
            f"{m.scenario}: {m.simulated_s:.1f} s simulated in {m.wall_s:.2f} s wall "
            f"({m.realtime_factor:.1f}x real time, median of {m.repeats}; CPU "
            f"{m.cpu_s:.2f} s simulator + {m.firmware_cpu_s:.2f} s firmware; "
            f"{m.wakeups_per_s:.0f} round trips and {m.firmware_wakeups_per_s:.0f} firmware "
            f"wake-ups per simulated s; target {m.target:.0f}x)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
