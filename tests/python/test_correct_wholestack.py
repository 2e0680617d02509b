"""Feed-forward in the whole stack: firmware telemetry in, attitude offsets out, judged by physics.

Needs the native firmware (`make test` builds it with pio run -e native).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uavarm.sim.scenario.config import load_scenario
from uavarm.sim.wholestack.compensation import correction_options, make_step_factory
from uavarm.sim.wholestack.flight import fly

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "configs" / "thesis_x_swing.toml"


def test_the_scenario_passes_the_flight_controllers_configuration() -> None:
    stiff = load_scenario(SWING)
    scenario = replace(stiff, controller=replace(stiff.controller, profile="stiff"))
    options = correction_options(scenario)
    c = scenario.controller
    assert options["uav_jyy_kgm2"] == scenario.uav.inertia_kgm2[1]
    assert options["attitude_tau_s"] == c.attitude_time_constant_s
    assert options["rate_bandwidth_rad_s"] == c.rate_bandwidth_rad_s
    assert options["rate_integral_gain"] == c.rate_integral_gain
    assert options["uav_mass_kg"] == scenario.uav.mass_kg


def test_an_autopilot_profile_passes_its_published_parameters() -> None:
    # What a PX4 user would write: the autopilot, its parameter values, the airframe's N m per
    # normalized torque unit; the tilt lead is the modelled loop's response time.
    scenario = load_scenario(SWING)
    assert scenario.controller.profile == "px4"
    options = correction_options(scenario)
    assert options["autopilot"] == "px4"
    assert options["autopilot_params"]["mc_yawrate_p"] == scenario.controller.px4.mc_yawrate_p
    assert options["torque_unit_yaw_nm"] == pytest.approx(0.96)
    assert 0.12 < options["attitude_tau_s"] < 0.2
    assert "rate_bandwidth_rad_s" not in options


def test_feedforward_holds_the_uav_through_a_swing() -> None:
    # The arm swings out to 45 degrees at 2 s and holds: its weight's moment tilts the UAV and
    # the thrust pushes it sideways by centimetres without compensation.
    scenario = load_scenario(SWING)
    errors = {}
    for method in ("none", "feedforward"):
        r = fly(scenario, duration_s=5.0, seed=2, step_factory=make_step_factory(method, None))
        t = r.series["t_s"]
        ex = r.series["err_x_m"][t >= 2.0]
        errors[method] = float(np.sqrt(np.mean(ex * ex)))
        if method == "feedforward":
            pitch = r.series["corr_pitch_rad"]
            assert np.abs(pitch).max() > np.radians(1.5)  # the torque offsets were sent
            assert np.abs(pitch).max() <= np.radians(5.0) + 1e-9  # and clamped
    assert errors["none"] > 0.03
    assert errors["feedforward"] < 0.1 * errors["none"]
