"""The compiled physics kernel (sim/physics/native.py) computes what the Python step computes."""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest

from uavarm.config import ArmParams
from uavarm.paths import configs_dir
from uavarm.sim.control.allocation import Px4Allocation, airframe
from uavarm.sim.flight.physics_only import run_physics_only
from uavarm.sim.flight.world import World
from uavarm.sim.physics import native
from uavarm.sim.physics.armdyn import ArmModel, arm_masses
from uavarm.sim.physics.step import PlantConstants, plant_forces
from uavarm.sim.scenario.config import Scenario, load_scenario
from uavarm.sim.scenario.params import UavParams

KERNEL = native.kernel()
needs_kernel = pytest.mark.skipif(KERNEL is None, reason="no C compiler or cffi here")


def _constants(rng: random.Random) -> PlantConstants:
    arm = ArmParams(m3_kg=rng.choice([0.0, 0.2, 0.5]), payload_radius_m=rng.choice([0.0, 0.03]))
    model = ArmModel(arm_masses(arm, None, rng.uniform(0.0, 5e-3), rng.uniform(0.0, 5e-3)))
    uav = UavParams()
    return PlantConstants(
        model, uav.mass_kg, uav.inertia_kgm2, uav.drag_n_per_mps, rng.uniform(-0.02, 0.0), 9.81
    )


def _state(rng: random.Random) -> tuple[float, ...]:
    u = rng.uniform
    return (
        u(-0.5, 0.5), u(-3.0, 3.0), u(-0.5, 0.5), u(-2, 2), u(-2, 2), u(-2, 2),
        u(-2.5, 2.5), u(2.0, 4.2), u(-4, 4), u(-4, 4),
        u(-3, 3), u(-3, 3), u(-3, 3), u(0.0, 60.0), u(-1, 1), u(-1, 1), u(-0.3, 0.3),
        u(-0.5, 0.5), u(-1.5, 1.5),
    )  # fmt: skip


@needs_kernel
def test_kernel_is_bit_identical_to_the_python_plant() -> None:
    assert KERNEL is not None
    rng = random.Random(22)
    out = KERNEL.output()
    for _ in range(20):
        k = _constants(rng)
        ck = KERNEL.constants(k.values())
        for _ in range(500):
            x = _state(rng)
            assert KERNEL.lib.uavarm_plant_forces(ck, *x, out) == 0
            got = KERNEL.ffi.unpack(out, native.OUTPUTS)
            want = plant_forces(k, *x)
            assert len(want) == native.OUTPUTS
            assert got == list(want), x  # exact, not approximate


@needs_kernel
@pytest.mark.parametrize("rotors", [3, 4, 6, 8, 12])
def test_kernel_allocates_as_the_python_px4_allocation(rotors: int) -> None:
    alloc = Px4Allocation(airframe(dataclasses.replace(UavParams(), rotor_count=rotors)))
    assert alloc._calloc is not None
    rng = random.Random(rotors)
    saturated = 0
    for _ in range(5000):
        scale = rng.choice([0.01, 0.1, 1.0])
        args = (
            rng.uniform(-1.5, 1.5) * scale, rng.uniform(-1.5, 1.5) * scale,
            rng.uniform(-1.5, 1.5) * scale, rng.uniform(-0.1, 1.2),
        )  # fmt: skip
        want = alloc.allocate_python(*args)
        assert alloc.allocate_values(*args) == want, args  # exact
        saturated += want[3] != (0, 0, 0)
    assert saturated > 1000  # the desaturation passes ran


@needs_kernel
def test_kernel_declines_where_python_raises() -> None:
    assert KERNEL is not None
    k = _constants(random.Random(1))
    ck = KERNEL.constants(k.values())
    x = list(_state(random.Random(2)))
    x[2] = math.inf  # pymunk's UAV angle
    assert KERNEL.lib.uavarm_plant_forces(ck, *x, KERNEL.output()) != 0
    with pytest.raises(ValueError):
        plant_forces(k, *x)
    w = World(Scenario(), seed=0)
    assert w.physics._cplant is not None
    w.physics.roll_rad = math.inf
    with pytest.raises(ValueError):
        w.physics.step(20.0, (0.0, 0.0, 0.0))


@pytest.mark.parametrize("kernel", [True, False], ids=["kernel", "python"])
def test_a_step_into_an_infinite_angle_raises_either_way(
    kernel: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    if kernel and KERNEL is None:
        pytest.skip("no C compiler or cffi here")
    if not kernel:
        monkeypatch.setenv("UAVARM_NATIVE", "0")
    w = World(Scenario(), seed=0)
    assert (w.physics._cstep is not None) == kernel
    w.advance_to(0.01)
    w.physics.planar.uav.angular_velocity = math.inf  # pymunk's angle is infinite after it
    with pytest.raises(ValueError, match="math domain error"):
        w.physics.step(20.0, (0.0, 0.0, 0.0))


@needs_kernel
def test_flight_is_the_same_with_and_without_the_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = load_scenario(configs_dir() / "payload_pickup.toml")
    fast = run_physics_only(sc, duration_s=5.0, seed=4)
    monkeypatch.setenv("UAVARM_NATIVE", "0")
    assert native.kernel() is None
    slow = run_physics_only(sc, duration_s=5.0, seed=4)
    assert World(sc, 0).physics._cplant is None
    assert fast.series.keys() == slow.series.keys()
    for name in fast.series:
        assert np.array_equal(fast.series[name], slow.series[name]), name


def test_kernel_name_follows_the_source(monkeypatch: pytest.MonkeyPatch) -> None:
    name = native.module_name()
    assert name.startswith("_uavarm_plant_")
    monkeypatch.setattr(native, "SOURCE", native.SOURCE + "\n/* edited */\n")
    assert native.module_name() != name
