"""Compensation methods for whole-stack flights: the daemon's correction step per method.

Every method is the host's own code (host/correct) running inside the daemon, seeing what
the real daemon sees: the firmware's telemetry and the flight stack's noisy state estimate.
The one exception is ``oracle`` (labelled so everywhere): it is also handed the simulator's
TRUE arm wrench, now and ahead (from a rehearsal of the same flight), so it bounds what
cancelling the wrench through the adder can achieve.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.host.correct.attitude_loop import AUTOPILOT_DEFAULTS, attitude_loop_from_config
from uavarm.host.correct.base import Corrector
from uavarm.host.correct.config import correction_config_from_table
from uavarm.host.correct.coupling import modelled_response_time_s
from uavarm.host.correct.factory import METHODS, NEEDS_MODEL
from uavarm.host.correct.step import build_corrector
from uavarm.host.cycle import (
    PREVIEW_HORIZON_S,
    Correction,
    CorrectionStep,
    Snapshot,
    WrenchPreview,
    WrenchSample,
)
from uavarm.sim.control.allocation import ardupilot_torque_units, px4_torque_units
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario, told_m3_kg
from uavarm.sim.wholestack.flight import DAEMON_PERIOD_US

StepFactory = Callable[[World, Scenario], CorrectionStep]
# The rehearsed future the oracle sees: as far ahead as the firmware's preview reaches (its
# parameters: 320 ms), one sample per daemon cycle, now included (33 at 10 ms).
ORACLE_PREVIEW_SAMPLES = round(PREVIEW_HORIZON_S * 1e6 / DAEMON_PERIOD_US) + 1


class CycleMeanWrench:
    """The arm's true wrench averaged over the physics steps of each daemon cycle.

    The contact solver makes the true wrench alternate from step to step (a few hundredths of
    a newton at the physics rate), which the UAV's body averages away and a 100 Hz sample
    would only alias: the truth an oracle uses is the mean over the cycle.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        self._sum = np.zeros(6)
        self._count = 0
        world.on_step(1, self._accumulate)

    def _accumulate(self, world: World) -> None:
        w = world.true_wrench()
        self._sum += (*w.force_b_n, *w.torque_b_nm)
        self._count += 1

    def take(self) -> np.ndarray:
        """Return the mean since the last call (the instantaneous truth before any step)."""
        if self._count == 0:
            w = self.world.true_wrench()
            return np.array((*w.force_b_n, *w.torque_b_nm), dtype=float)
        mean: np.ndarray = self._sum / self._count
        self._sum = np.zeros(6)
        self._count = 0
        return mean


@dataclass(frozen=True)
class RehearsedWrench:
    """The true wrench of a rehearsal flight.

    Sample k is the mean over the cycle centred on ``t_us[k]`` (host time = simulated time).
    """

    t_us: np.ndarray
    wrench_b: np.ndarray  # (n, 6)

    def ahead(self, now_us: int, count: int, received_us: int) -> WrenchPreview | None:
        """Return the rehearsed wrench from ``now_us`` on as a preview (None past its end)."""
        k = int(np.searchsorted(self.t_us, now_us))
        rows = self.wrench_b[k : k + count]
        if rows.shape[0] < 2:
            return None
        step = int(self.t_us[k + 1] - self.t_us[k])
        return WrenchPreview(int(self.t_us[k]), step, rows, received_us)


def rehearse(scenario: Scenario, seed: int, model_path: Path | None) -> RehearsedWrench:
    """Fly the scenario once with ``feedforward`` and record its cycle-mean true wrench.

    The servos follow the same plan on the same seed, and with the UAV held nearly still by
    the compensation the arm moves as it will in the oracle's own flight: this is the true
    future the oracle is given (an oracle's privilege; nothing real can rehearse a flight).
    """
    from uavarm.sim.experiments.window import flight_duration_s
    from uavarm.sim.wholestack.flight import fly

    samples: list[tuple[int, np.ndarray]] = []
    inner_factory = make_step_factory("feedforward", model_path)

    def recording(world: World, sc: Scenario) -> CorrectionStep:
        mean = CycleMeanWrench(world)
        inner = inner_factory(world, sc)

        def step(snapshot: Snapshot) -> Correction:
            samples.append((snapshot.now_us, mean.take()))
            return inner(snapshot)

        return step

    duration = max(scenario.duration_s, flight_duration_s(scenario))
    fly(scenario, duration_s=duration, seed=seed, compensation="feedforward",
        step_factory=recording)
    t = np.array([s[0] for s in samples[1:]], dtype=np.int64)
    # Each mean covers the cycle before its sample: centre it there.
    half = (t[1] - t[0]) // 2 if t.size > 1 else 0
    return RehearsedWrench(t - half, np.array([s[1] for s in samples[1:]]))


class OracleStep:
    """The daemon step of the labelled oracle: the true wrench now and its true future.

    Now: the cycle-mean true wrench. Ahead: the rehearsal's true wrench (``rehearse``), past
    its end the firmware's plan, which the oracle corrector anchors on the truth the way
    ``feedforward`` anchors it on the measured wrench.
    """

    def __init__(
        self, inner: Corrector, world: World, future: RehearsedWrench | None = None
    ) -> None:
        if not inner.oracle:
            raise ValueError("OracleStep runs the oracle method only")
        self.inner = inner
        self.world = world
        self.future = future
        self.label = "oracle (simulator ground truth)"
        self._mean = CycleMeanWrench(world)

    def truth(self, now_us: int) -> WrenchSample:
        """Return the arm's true wrench on the UAV (force at B, torque about B, body frame)."""
        w = self._mean.take()
        return WrenchSample(now_us, (w[0], w[1], w[2]), (w[3], w[4], w[5]))

    def describe(self) -> tuple[str, ...]:
        """Return the corrector's description, labelled."""
        return (*self.inner.describe(), f"{self.label}: the true wrench, now and rehearsed")

    def __call__(self, snapshot: Snapshot) -> Correction:
        """Give the corrector the truth, then step it."""
        true_now = self.truth(snapshot.now_us)
        future = (
            self.future.ahead(snapshot.now_us, ORACLE_PREVIEW_SAMPLES, snapshot.now_us)
            if self.future is not None
            else None
        )
        return self.inner(replace(snapshot, true_wrench=true_now, true_preview=future))


def correction_options(scenario: Scenario) -> dict[str, Any]:
    """Return the ``[correction]`` keys a user would configure for this vehicle and its autopilot.

    Configuration, not ground truth: the UAV's mass without the arm and its nominal inertia
    (what the flight controller is tuned with), its rotors' thrust lag (a motor/ESC/propeller
    figure), and the attitude loop. For the ``stiff`` profile that is its structure and gains
    (the generic keys); for ``px4`` and ``ardupilot`` the autopilot's name, its parameter
    values as the vehicle has them (the scenario's ``[controller.px4]`` / ``[controller.
    ardupilot]``: on a real UAV its parameter file), the airframe's N m per normalized torque
    unit of that autopilot's allocation (from the rotor geometry the autopilot is configured
    with) and, as the tilt feed-forward's lead, the modelled loop's 63 % response time from
    those parameters (:func:`uavarm.host.correct.coupling.modelled_response_time_s`).
    """
    c = scenario.controller
    u = scenario.uav
    j = u.inertia_kgm2
    options: dict[str, Any] = {
        "uav_mass_kg": u.mass_kg,
        "uav_jxx_kgm2": j[0],
        "uav_jyy_kgm2": j[1],
        "uav_jzz_kgm2": j[2],
    }
    if c.profile == "stiff":
        options.update({
            "attitude_tau_s": c.attitude_time_constant_s,
            "yaw_tau_s": c.yaw_time_constant_s,
            "rate_bandwidth_rad_s": c.rate_bandwidth_rad_s,
            "rate_integral_gain": c.rate_integral_gain,
            "rate_integral_limit_nm": c.rate_integral_limit_nm,
        })  # fmt: skip
    else:
        if c.profile == "px4":
            params: Any = c.px4
            units = px4_torque_units(u)
        else:
            params = c.ardupilot
            units = ardupilot_torque_units(u)
        names = AUTOPILOT_DEFAULTS[c.profile]
        options.update({
            "autopilot": c.profile,
            "autopilot_params": {n: float(getattr(params, n)) for n in names},
            "torque_unit_roll_nm": units[0],
            "torque_unit_pitch_nm": units[1],
            "torque_unit_yaw_nm": units[2],
        })  # fmt: skip
    options["motor_time_constant_s"] = u.motor_time_constant_s
    config = correction_config_from_table(options)  # fail here, with the key named
    if c.profile != "stiff":
        loop = attitude_loop_from_config(config)
        assert loop is not None
        options["attitude_tau_s"] = modelled_response_time_s(loop, u.motor_time_constant_s)
        correction_config_from_table(options)
    return options


def make_step_factory(method: str, model_path: Path | None) -> StepFactory:
    """Make the daemon step of ``method`` for a world (one of ``METHODS``: none, mass_only, ...).

    Raises
    ------
    ValueError
        For an unknown method, or a model-based one without a model file.
    """
    if method not in METHODS:
        raise ValueError(f"unknown compensation {method!r}; methods: {', '.join(METHODS)}")
    if method in NEEDS_MODEL and model_path is None:
        raise ValueError(f"compensation {method} needs an identified model (--model model.json)")

    def factory(world: World, scenario: Scenario) -> CorrectionStep:
        options = correction_options(scenario)
        # The daemon is configured with the payload the firmware is told (the same user
        # configures both; the truth is the simulator's).
        told = replace(scenario.arm, m3_kg=told_m3_kg(scenario))
        corrector = build_corrector(method, options, model_path, told)
        if method == "oracle":
            return OracleStep(corrector, world, rehearse(scenario, world.seed, model_path))
        return corrector

    return factory
