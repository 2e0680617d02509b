"""Per-cycle compute of the host's correction path (budget: p99 <= 1 ms per 100 Hz cycle).

``measure_host_cycle()`` times ``Corrector.step`` for every mode over a synthetic flight (one
WRENCH_PREVIEW of 32 samples every 100 ms, as the firmware sends by default). A step holds
everything the daemon computes per cycle for the correction: the mass update, the model's
predictor step, the online residual (Savitzky–Golay kernels on a ring buffer), the horizon
through the preview, the torque feed-forward through the configured attitude loop with its
inertial-coupling model (the position controller's setpoint and the vehicle's inertia in every
snapshot, as in the whole-stack simulation), the gate, clamping, rate limiting and fading. ``python
bench/host_cycle.py [--model model.json] [--json]`` prints the figures. Not a test: a busy
machine gives slower numbers, nothing fails.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from uavarm.host.correct import METHODS, CorrectionConfig, make_corrector
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.cycle import (
    AttitudeSetpoint,
    Snapshot,
    UavStateEstimate,
    VehicleInertia,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.ident import DisturbanceModel, load_model
from uavarm.host.ident.synthetic import SyntheticFlight, generate, truth_model

BUDGET_P99_US = 1000.0
UAV_MASS_KG = 2.5
UAV_INERTIA_KGM2 = (0.03, 0.03, 0.055)
# The vehicle with 0.5 kg tilted out (xx yy zz xy xz yz): non-zero products, so the coupling runs.
VEHICLE_INERTIA = VehicleInertia.from_six((0.07, 0.08, 0.065, 0.001, 0.016, -0.004))


@dataclass(frozen=True)
class ModeTiming:
    """Step timings of one mode, microseconds."""

    mode: str
    cycles: int
    p50_us: float
    p99_us: float
    max_us: float
    cpu_p50_us: float  # thread CPU time: what the step computes, without preemption
    cpu_p99_us: float


@dataclass(frozen=True)
class HostCycle:
    """All modes, and whether the worst CPU-time p99 meets the budget.

    Wall-clock p99 is reported too; on a shared machine it includes preemption by others.
    """

    model: str
    modes: tuple[ModeTiming, ...]
    worst_p99_us: float
    budget_p99_us: float
    meets_budget: bool


def _snapshots(seconds: float, seed: int) -> list[Snapshot]:
    d = generate(SyntheticFlight(duration_s=seconds, seed=seed))
    out: list[Snapshot] = []
    preview: WrenchPreview | None = None
    n = d.t_s.size
    for k in range(n):
        t_us = round(float(d.t_s[k]) * 1e6)
        if k % 10 == 0:
            idx = np.minimum(np.arange(k, k + 32), n - 1)
            preview = WrenchPreview(t_us, 10_000, d.wrench[idx], t_us)
        w = WrenchSample(t_us, tuple(d.wrench[k, :3]), tuple(d.wrench[k, 3:]))  # type: ignore[arg-type]
        state = UavStateEstimate(
            t_us,
            tuple(d.pos_w[k]),  # type: ignore[arg-type]
            tuple(d.vel_w[k]),  # type: ignore[arg-type]
            float(d.att[k, 0]),
            float(d.att[k, 1]),
            math.remainder(float(d.att[k, 2]), math.tau),
            tuple(d.ref_pos_w[k]),  # type: ignore[arg-type]
            float(d.ref_yaw[k]),
            tuple(d.ref_vel_w[k]),  # type: ignore[arg-type]
        )
        setpoint = AttitudeSetpoint(
            t_us, state.roll_rad, state.pitch_rad, state.yaw_rad, UAV_MASS_KG * G_MPS2
        )
        snap = Snapshot(
            t_us, w, preview, setpoint=setpoint, state=state, true_wrench=w, true_preview=preview,
            inertia=VEHICLE_INERTIA,
        )  # fmt: skip
        out.append(snap)
    return out


def measure_host_cycle(
    model: DisturbanceModel | None = None, seconds: float = 30.0, seed: int = 7
) -> HostCycle:
    """Time every mode's step over ``seconds`` of synthetic flight."""
    m = model if model is not None else truth_model()
    stream = _snapshots(seconds, seed)
    j = UAV_INERTIA_KGM2
    cfg = CorrectionConfig(
        uav_mass_kg=UAV_MASS_KG, uav_jxx_kgm2=j[0], uav_jyy_kgm2=j[1], uav_jzz_kgm2=j[2],
        motor_time_constant_s=0.03,
    )  # fmt: skip
    timings: list[ModeTiming] = []
    for mode in METHODS:
        corr = make_corrector(mode, cfg, m)
        samples = np.empty(len(stream))
        cpu = np.empty(len(stream))
        gc.collect()
        for i, snap in enumerate(stream):
            c0 = time.thread_time_ns()
            t0 = time.perf_counter_ns()
            corr.step(snap)
            samples[i] = (time.perf_counter_ns() - t0) * 1e-3
            cpu[i] = (time.thread_time_ns() - c0) * 1e-3
        timings.append(
            ModeTiming(
                mode,
                len(stream),
                float(np.percentile(samples, 50)),
                float(np.percentile(samples, 99)),
                float(samples.max()),
                float(np.percentile(cpu, 50)),
                float(np.percentile(cpu, 99)),
            )
        )
    worst = max(t.cpu_p99_us for t in timings)
    return HostCycle(
        model="given" if model is not None else "synthetic truth model",
        modes=tuple(timings),
        worst_p99_us=worst,
        budget_p99_us=BUDGET_P99_US,
        meets_budget=worst <= BUDGET_P99_US,
    )


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file (default: the synthetic truth model)")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = measure_host_cycle(load_model(args.model) if args.model else None, args.seconds)
    if args.json:
        print(json.dumps(asdict(result)))
        return
    for t in result.modes:
        print(
            f"{t.mode:12s} wall p50 {t.p50_us:7.1f} p99 {t.p99_us:7.1f} max {t.max_us:8.1f} us"
            f" | cpu p50 {t.cpu_p50_us:7.1f} p99 {t.cpu_p99_us:7.1f} us"
        )
    verdict = "meets" if result.meets_budget else "MISSES"
    print(
        f"worst cpu p99 {result.worst_p99_us:.1f} us: {verdict} the {BUDGET_P99_US:.0f} us budget"
    )


if __name__ == "__main__":
    main()
