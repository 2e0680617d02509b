"""The simulator's sections of the single TOML config format (next to ``[arm]``).

```toml
name = "thesis x swing"         # optional
[arm]                            # uavarm.config (shared with `uavarm arm`)
m3_kg = 0.3                      # each key's default: protocol/schema.toml
m3_told_kg = 0.25                # the simulator's own: what the firmware is told (default m3_kg)
[uav]                            # UavParams fields (sim/scenario/params.py)
mass_kg = 2.6
[controller]                     # ControllerParams fields; profile = "px4" | "ardupilot" | "stiff"
profile = "px4"
[controller.px4]                 # Px4Params: PX4 parameter names, lowercase
mc_roll_p = 6.5
[sensors]                        # SensorParams fields
position_noise_m = 0.003
[sim]                            # SimParams fields, plus duration_s, theta1_deg, theta2_deg
duration_s = 12.0
[[maneuver]]                     # a list; `kind` picks the type, times in seconds
kind = "joint"                   # joint | cartesian | payload | goal | random
t = 2.0
theta2_deg = 130.0               # and/or theta1_deg; duration (s) optional
```

Other kinds: ``cartesian`` (``target_m = [x, y, z]`` in frame M, ``duration``),
``payload`` (``mass_kg``, 0 = release; ``radius_m``; ``told_kg``, what the firmware is told,
default ``mass_kg``), ``goal`` (``pos_m = [x, y, z]`` world,
``yaw_deg``), ``random`` (``until``, ``theta1_deg = [lo, hi]`` and/or ``theta2_deg = [lo, hi]``,
``min_interval``, ``max_interval``, ``max_hold``, ``seed``).
Unknown keys (in every table, nested ones included), unknown sections, values of the wrong
type and out-of-range values are errors (:class:`uavarm.config.ConfigError`, one line that
names the key; :func:`load_scenario` puts the file in front). The daemon's tables
(``[daemon]``, ``[link]``, ``[correction]``: one file may configure both) are left to it.

What the firmware is told about the payload is the scenario's too: the truth is ``[arm] m3_kg``
and each payload maneuver's ``mass_kg``; the firmware gets ``m3_told_kg`` and ``told_kg``
(default: the truth), or, with :attr:`Scenario.payload_error` (``--payload-error``), the truth
times ``1 + payload_error`` everywhere (:func:`told_payload_kg`).

Scenarios that cannot fly are refused at load as well: a joint target or random range beyond
the joint's limits (the firmware would refuse the move in flight), and a vehicle whose rotors
cannot lift its heaviest state (UAV + arm + the heaviest payload of the flight) with the
tilt reserve of :func:`lift_reserve_problem`, and a Cartesian target the firmware would
refuse (off the reach sphere by more than its 1 mm, above the joint-2 plane, or without a
joint solution inside the limits: :func:`~uavarm.sim.scenario.maneuvers.reach_problems`
names the distance and the nearest reachable point). Such a target is refused, not projected.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from uavarm.config import ArmParams, ConfigError, arm_params_from_table, load_toml
from uavarm.protocol.messages import PARAMS_BY_NAME
from uavarm.sim.scenario.maneuvers import (
    CartesianMove,
    JointMove,
    Maneuver,
    PayloadEvent,
    RandomExcitation,
    UavGoal,
    joint_limit_problems,
    reach_problems,
)
from uavarm.sim.scenario.params import (
    G_MPS2,
    PROFILES,
    ControllerParams,
    SensorParams,
    SimParams,
    UavParams,
)

_TOP_KEYS = {"name", "arm", "uav", "controller", "sensors", "sim", "maneuver"}
# The most the firmware takes as a payload (m3_kg's limit).
M3_TOLD_MAX_KG = float(PARAMS_BY_NAME["m3_kg"].max)
# The daemon's sections (host/daemon/config.py): a file may hold a scenario and a daemon
# configuration, each tool reads its own tables. Any other section is an error.
_OTHER_TOOLS_SECTIONS = {"daemon", "link", "correction"}
_SIM_EXTRA = {"duration_s", "theta1_deg", "theta2_deg"}


@dataclass(frozen=True)
class Scenario:
    """Everything one simulated flight needs."""

    name: str = "default"
    arm: ArmParams = field(default_factory=ArmParams)
    uav: UavParams = field(default_factory=UavParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    sim: SimParams = field(default_factory=SimParams)
    maneuvers: tuple[Maneuver, ...] = ()
    duration_s: float = 10.0
    start_theta_rad: tuple[float, float] = (0.0, math.pi)
    # What the firmware is told about the payload at the start (None: [arm] m3_kg), and a
    # relative error of everything it is told (None: as the file says; -1: told 0 kg).
    m3_told_kg: float | None = None
    payload_error: float | None = None


def _dataclass_from(cls: Any, table: Any, where: str) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(f"[{where}] must be a table")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {', '.join(unknown)}")
    default = cls()
    values: dict[str, Any] = {}
    for key, value in table.items():
        current = getattr(default, key)
        if is_dataclass(current):
            values[key] = _dataclass_from(type(current), value, f"{where}.{key}")
            continue
        if isinstance(current, str):
            if not isinstance(value, str):
                raise ConfigError(f"[{where}] {key}: expected text, got {value!r}")
            values[key] = value
            continue
        if isinstance(current, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"[{where}] {key}: expected true/false, got {value!r}")
        elif isinstance(current, int):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"[{where}] {key}: expected an integer, got {value!r}")
        elif isinstance(current, float):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"[{where}] {key}: expected a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(f"[{where}] {key}: must be finite")
        elif isinstance(current, tuple):
            if not (
                isinstance(value, list)
                and len(value) == len(current)
                and all(_is_finite_number(v) for v in value)
            ):
                raise ConfigError(
                    f"[{where}] {key}: expected a list of {len(current)} finite numbers, "
                    f"got {value!r}"
                )
            value = tuple(float(v) for v in value)
        values[key] = value
    return replace(default, **values)


def _is_finite_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _num(table: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in table:
        if default is None:
            raise ConfigError(f"{where}: missing '{key}'")
        return default
    v = table[key]
    if not _is_finite_number(v):
        raise ConfigError(f"{where}: '{key}' must be a finite number, got {v!r}")
    return float(v)


def _opt_num(table: dict[str, Any], key: str, where: str) -> float | None:
    return _num(table, key, where) if key in table else None


def _vec3(table: dict[str, Any], key: str, where: str) -> tuple[float, float, float]:
    if key not in table:
        raise ConfigError(f"{where}: missing '{key}'")
    v = table[key]
    if not (isinstance(v, list) and len(v) == 3 and all(_is_finite_number(x) for x in v)):
        raise ConfigError(f"{where}: '{key}' must be a list of 3 finite numbers, got {v!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _range_deg(table: dict[str, Any], key: str, where: str) -> tuple[float, float] | None:
    if key not in table:
        return None
    v = table[key]
    if not (isinstance(v, list) and len(v) == 2 and all(_is_finite_number(x) for x in v)):
        raise ConfigError(f"{where}: '{key}' must be [low, high] in degrees, got {v!r}")
    lo, hi = float(v[0]), float(v[1])
    if not lo <= hi:
        raise ConfigError(f"{where}: '{key}' low must not exceed high")
    return (math.radians(lo), math.radians(hi))


_KIND_KEYS = {
    "joint": {"theta1_deg", "theta2_deg", "duration"},
    "cartesian": {"target_m", "duration"},
    "payload": {"mass_kg", "radius_m", "told_kg"},
    "goal": {"pos_m", "yaw_deg"},
    "random": {
        "until",
        "theta1_deg",
        "theta2_deg",
        "min_interval",
        "max_interval",
        "max_hold",
        "seed",
    },
}


def parse_maneuver(entry: Any, index: int) -> Maneuver:
    """One ``[[maneuver]]`` table."""
    where = f"[[maneuver]] {index + 1}"
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: must be a table")
    kind = entry.get("kind")
    if not isinstance(kind, str) or kind not in _KIND_KEYS:
        raise ConfigError(
            f"{where}: kind must be one of {', '.join(sorted(_KIND_KEYS))}, got {kind!r}"
        )
    where = f"{where} ({kind})"
    unknown = sorted(set(entry) - _KIND_KEYS[kind] - {"kind", "t"})
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}")
    t = _num(entry, "t", where)
    if t < 0.0:
        raise ConfigError(f"{where}: t must be >= 0")
    duration = _opt_num(entry, "duration", where)
    if duration is not None and duration <= 0.0:
        raise ConfigError(f"{where}: duration must be positive")
    if kind == "joint":
        th1 = _opt_num(entry, "theta1_deg", where)
        th2 = _opt_num(entry, "theta2_deg", where)
        if th1 is None and th2 is None:
            raise ConfigError(f"{where}: give theta1_deg and/or theta2_deg")
        return JointMove(
            t,
            None if th1 is None else math.radians(th1),
            None if th2 is None else math.radians(th2),
            duration,
        )
    if kind == "cartesian":
        return CartesianMove(t, _vec3(entry, "target_m", where), duration)
    if kind == "payload":
        mass = _num(entry, "mass_kg", where)
        radius = _num(entry, "radius_m", where, 0.0)
        told = _opt_num(entry, "told_kg", where)
        for key, value in (("mass_kg", mass), ("radius_m", radius), ("told_kg", told)):
            if value is not None and value < 0.0:
                raise ConfigError(f"{where}: '{key}' must be >= 0, got {value:g}")
        return PayloadEvent(t, mass, radius, told)
    if kind == "goal":
        yaw = _opt_num(entry, "yaw_deg", where)
        return UavGoal(t, _vec3(entry, "pos_m", where), None if yaw is None else math.radians(yaw))
    until = _num(entry, "until", where)
    r1 = _range_deg(entry, "theta1_deg", where)
    r2 = _range_deg(entry, "theta2_deg", where)
    if r1 is None and r2 is None:
        raise ConfigError(f"{where}: give theta1_deg and/or theta2_deg ranges")
    lo = _num(entry, "min_interval", where, 0.5)
    hi = _num(entry, "max_interval", where, 2.0)
    if not 0.0 < lo <= hi or until <= t:
        raise ConfigError(f"{where}: need 0 < min_interval <= max_interval and until > t")
    seed = entry.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{where}: seed must be a non-negative integer")
    hold = _num(entry, "max_hold", where, 0.5)
    return RandomExcitation(t, until, r1, r2, lo, hi, max(0.0, hold), seed)


def _check_top_level(table: dict[str, Any]) -> None:
    # Our sections and the daemon's pass (the daemon checks its own); anything else is a
    # typo or a leftover that would be silently ignored, so it is refused.
    for key, value in table.items():
        if key in _TOP_KEYS:
            continue
        if key in _OTHER_TOOLS_SECTIONS and isinstance(value, dict):
            continue
        what = f"section [{key}]" if isinstance(value, dict) else f"top-level key '{key}'"
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            what = f"section [[{key}]]"
        known = sorted(_TOP_KEYS | _OTHER_TOOLS_SECTIONS)
        close = difflib.get_close_matches(key, known, n=1, cutoff=0.75)
        hint = f"; did you mean '{close[0]}'?" if close else f" (known: {', '.join(known)})"
        raise ConfigError(f"unknown {what}{hint}")


def scenario_from_table(table: dict[str, Any], default_name: str = "default") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document."""
    _check_top_level(table)
    arm_table = table.get("arm", {})
    if not isinstance(arm_table, dict):
        raise ConfigError("[arm] must be a table")
    m3_told = _opt_num(arm_table, "m3_told_kg", "[arm]")
    arm = arm_params_from_table({k: v for k, v in arm_table.items() if k != "m3_told_kg"})
    uav: UavParams = _dataclass_from(UavParams, table.get("uav", {}), "uav")
    ctrl: ControllerParams = _dataclass_from(
        ControllerParams, table.get("controller", {}), "controller"
    )
    sensors: SensorParams = _dataclass_from(SensorParams, table.get("sensors", {}), "sensors")
    sim_table = table.get("sim", {})
    if not isinstance(sim_table, dict):
        raise ConfigError("[sim] must be a table")
    extra = {k: sim_table[k] for k in _SIM_EXTRA if k in sim_table}
    sim: SimParams = _dataclass_from(
        SimParams, {k: v for k, v in sim_table.items() if k not in _SIM_EXTRA}, "sim"
    )
    duration = _num(extra, "duration_s", "[sim]", 10.0)
    th1 = math.radians(_num(extra, "theta1_deg", "[sim]", 0.0))
    th2 = math.radians(_num(extra, "theta2_deg", "[sim]", 180.0))
    entries = table.get("maneuver", [])
    if not isinstance(entries, list):
        raise ConfigError("maneuver must be an array of tables ([[maneuver]])")
    maneuvers = tuple(parse_maneuver(e, i) for i, e in enumerate(entries))
    name = table.get("name", default_name)
    if not isinstance(name, str):
        raise ConfigError("name must be a string")
    scenario = Scenario(
        name, arm, uav, ctrl, sensors, sim, maneuvers, duration, (th1, th2), m3_told
    )
    validate_scenario(scenario)
    return scenario


def validate_scenario(s: Scenario) -> None:
    """Range checks across sections (rates, masses, limits) and what cannot fly.

    Raises
    ------
    uavarm.config.ConfigError
        With a one-line message naming the section or maneuver and the numbers.
    """
    u = s.uav
    if not u.mass_kg > 0.0 or u.body_mass_kg <= 0.0:
        raise ConfigError("[uav] mass_kg must exceed the motors' and booms' mass")
    if u.rotor_count < 3 or u.rotor_radius_m <= u.hub_radius_m:
        raise ConfigError("[uav] need rotor_count >= 3 and rotor_radius_m > hub_radius_m")
    if u.motor_time_constant_s <= 0.0:
        raise ConfigError("[uav] motor_time_constant_s must be positive")
    sim = s.sim
    rate = sim.physics_rate_hz
    if rate < 500.0:
        raise ConfigError("[sim] physics_rate_hz must be >= 500")
    for what, sub in (
        ("[controller] rate_hz", s.controller.rate_hz),
        ("[controller] attitude_rate_hz", s.controller.attitude_rate_hz),
        ("[sensors] rate_hz", s.sensors.rate_hz),
        ("[sim] goal_rate_hz", sim.goal_rate_hz),
        ("[sim] servo_sync_hz", sim.servo_sync_hz),
    ):
        if sub <= 0.0 or abs(rate / sub - round(rate / sub)) > 1e-9:
            raise ConfigError(f"{what} must divide [sim] physics_rate_hz ({rate:g})")
    if s.sensors.rate_hz != s.controller.rate_hz:
        raise ConfigError("[sensors] rate_hz must equal [controller] rate_hz")
    if s.duration_s <= 0.0:
        raise ConfigError("[sim] duration_s must be positive")
    for i, joint in enumerate((s.arm.joint1, s.arm.joint2)):
        if not joint.min_rad <= s.start_theta_rad[i] <= joint.max_rad:
            raise ConfigError(
                f"[sim] theta{i + 1}_deg {math.degrees(s.start_theta_rad[i]):.6g} is outside "
                f"joint {i + 1}'s limits {math.degrees(joint.min_rad):.6g} to "
                f"{math.degrees(joint.max_rad):.6g} deg"
            )
    c = s.controller
    if c.profile not in PROFILES:
        raise ConfigError(
            f"[controller] profile must be one of {', '.join(PROFILES)}, got {c.profile!r}"
        )
    if c.attitude_source not in ("", "estimate", "truth"):
        raise ConfigError("[controller] attitude_source must be \"estimate\" or \"truth\"")
    for what, sub in (
        ("[controller.px4] rate_loop_hz", c.px4.rate_loop_hz),
        ("[controller.px4] attitude_loop_hz", c.px4.attitude_loop_hz),
        ("[controller.ardupilot] loop_hz", c.ardupilot.loop_hz),
    ):
        if sub <= 0.0 or abs(rate / sub - round(rate / sub)) > 1e-9:
            raise ConfigError(f"{what} must divide [sim] physics_rate_hz ({rate:g})")
    if not 0.0 < c.tilt_limit_deg < 90.0:
        raise ConfigError("[controller] the profile's tilt limit must be in (0, 90) deg")
    if not 0.0 < c.px4.mc_yaw_weight <= 1.0:
        raise ConfigError("[controller.px4] mc_yaw_weight must be in (0, 1]")
    positive = (
        c.attitude_time_constant_s,
        c.yaw_time_constant_s,
        c.rate_bandwidth_rad_s,
        c.tracker_time_constant_s,
        c.tracker_max_speed_mps,
        c.tracker_max_accel_mps2,
        sim.joint_max_speed_rad_s,
        sim.joint_max_accel_rad_s2,
    )
    if any(not v > 0.0 for v in positive):
        raise ConfigError("controller time constants, bandwidths and limits must be positive")
    if not 0.0 < c.max_tilt_deg < 90.0:
        raise ConfigError(f"[controller] max_tilt_deg must be in (0, 90), got {c.max_tilt_deg:g}")
    for i, maneuver in enumerate(s.maneuvers):
        problems = joint_limit_problems(s.arm, maneuver) + reach_problems(s.arm, maneuver)
        if problems:
            raise ConfigError(f"{_maneuver_where(i, maneuver)}: {'; '.join(problems)}")
    payload_problem = _payload_knowledge_problem(s)
    if payload_problem is not None:
        raise ConfigError(payload_problem)
    lift = lift_reserve_problem(s)
    if lift is not None:
        raise ConfigError(lift)


PAYLOAD_SOURCES = ("configured", "estimated", "estimated_when_confident")


def _payload_knowledge_problem(s: Scenario) -> str | None:
    """Say what is wrong with what the firmware is told about the payload (None: nothing)."""
    if s.m3_told_kg is not None and not 0.0 <= s.m3_told_kg <= M3_TOLD_MAX_KG:
        return f"[arm] m3_told_kg must be in [0, {M3_TOLD_MAX_KG:g}] kg, got {s.m3_told_kg:g}"
    if s.payload_error is not None and not (
        math.isfinite(s.payload_error) and s.payload_error >= -1.0
    ):
        return f"payload error must be a finite fraction >= -1, got {s.payload_error:g}"
    if s.sim.payload_source not in PAYLOAD_SOURCES:
        return (
            f"[sim] payload_source must be one of {', '.join(PAYLOAD_SOURCES)}, "
            f"got {s.sim.payload_source!r}"
        )
    if not s.sim.payload_notice_s >= 0.0:
        return "[sim] payload_notice_s must be >= 0"
    if not s.sim.servo_load_noise_units >= 0.0:
        return "[sim] servo_load_noise_units must be >= 0"
    return None


def told_payload_kg(s: Scenario, true_kg: float, told_kg: float | None) -> float:
    """Return what the firmware is told of a payload of ``true_kg`` (the file said ``told_kg``).

    With :attr:`Scenario.payload_error` the truth times ``1 + payload_error`` (clipped to the
    firmware's limits), else ``told_kg``, else the truth.
    """
    if s.payload_error is not None:
        return min(max(true_kg * (1.0 + s.payload_error), 0.0), M3_TOLD_MAX_KG)
    return true_kg if told_kg is None else told_kg


def told_m3_kg(s: Scenario) -> float:
    """Return the payload the firmware is told at the start (``[arm] m3_told_kg``)."""
    return told_payload_kg(s, s.arm.m3_kg, s.m3_told_kg)


def with_payload_error(base: Scenario, fraction: float | None) -> Scenario:
    """Return the base with the firmware told ``1 + fraction`` of every payload (None: as is).

    Raises
    ------
    uavarm.config.ConfigError
        For a fraction below -1 or not finite.
    """
    if fraction is None:
        return base
    flown = replace(base, payload_error=float(fraction))
    validate_scenario(flown)
    return flown


def with_payload_source(base: Scenario, source: str | None) -> Scenario:
    """Return the base with the firmware's ``payload_source`` set (None: as is).

    Raises
    ------
    uavarm.config.ConfigError
        For a source that is not one of :data:`PAYLOAD_SOURCES`.
    """
    if source is None:
        return base
    flown = replace(base, sim=replace(base.sim, payload_source=source))
    validate_scenario(flown)
    return flown


_KIND_OF = {
    JointMove: "joint",
    CartesianMove: "cartesian",
    PayloadEvent: "payload",
    UavGoal: "goal",
    RandomExcitation: "random",
}


def _maneuver_where(index: int, maneuver: Maneuver) -> str:
    return f"[[maneuver]] {index + 1} ({_KIND_OF[type(maneuver)]} at t = {maneuver.t_s:g} s)"


def lift_reserve_problem(s: Scenario) -> str | None:
    """Say why the rotors cannot carry the scenario's heaviest state, or None when they can.

    The heaviest state is the UAV, the arm and the heaviest payload it holds at any time
    (``[arm] m3_kg`` at the start, then each pick-up). Hovering must need at most
    ``max_thrust * cos(tilt limit)``: the position controller tilts up to the profile's tilt
    limit (``ControllerParams.tilt_limit_deg``: PX4's MPC_TILTMAX_AIR 45 deg, ArduPilot's
    ANGLE_MAX 30 deg, stiff's ``max_tilt_deg`` 30 deg) to hold its position, and at that tilt
    the thrust must still carry the weight, ``m g / cos(tilt)``. A vehicle with less reserve
    cannot correct the drift this project is about without sinking (at 30 deg the
    margin is 13 % of the full thrust, which is also the headroom the attitude loop's torques
    come from). The servos' holding torque is not checked here: a payload the arm cannot
    hold still flies, and that limit is measured, not refused.

    Parameters
    ----------
    s
        The scenario.

    Returns
    -------
    str or None
        A one-line message naming the maneuver (or ``[arm] m3_kg``) and the numbers.
    """
    u = s.uav
    heaviest_kg = s.arm.m3_kg
    source = "[arm] m3_kg"
    for i, maneuver in enumerate(s.maneuvers):
        if isinstance(maneuver, PayloadEvent) and maneuver.mass_kg > heaviest_kg:
            heaviest_kg = maneuver.mass_kg
            source = _maneuver_where(i, maneuver)
    total_kg = u.mass_kg + s.arm.m1_kg + s.arm.m2_kg + heaviest_kg
    hover_n = total_kg * G_MPS2
    tilt_deg = s.controller.tilt_limit_deg
    tilt_rad = math.radians(tilt_deg)
    usable_n = u.max_thrust_n * math.cos(tilt_rad)
    if hover_n <= usable_n:
        return None
    arm_kg = s.arm.m1_kg + s.arm.m2_kg
    return (
        f"{source}: {total_kg:.4g} kg (UAV {u.mass_kg:g} + arm {arm_kg:.3g} + payload "
        f"{heaviest_kg:g}) needs {hover_n:.4g} N to hover; the {u.rotor_count} x "
        f"{u.max_thrust_per_rotor_n:g} N rotors give {u.max_thrust_n:g} N, {usable_n:.4g} N "
        f"with the reserve for {tilt_deg:g} deg of tilt "
        f"(payload at most {usable_n / G_MPS2 - u.mass_kg - arm_kg:.3g} kg)"
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file.

    Raises
    ------
    uavarm.config.ConfigError
        For a missing or malformed file, or a scenario that cannot fly; the message is one
        line and starts with the file's path.
    """
    p = Path(path)
    table = load_toml(p)
    try:
        return scenario_from_table(table, p.stem)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from exc


def with_profile(base: Scenario, profile: str) -> Scenario:
    """Return the base flown with another ``[controller] profile`` (same name: blocks per profile).

    The profile's own parameters stay as the base has them (defaults unless it sets them).

    Raises
    ------
    uavarm.config.ConfigError
        When the scenario cannot fly with that profile.
    """
    if profile == base.controller.profile:
        return base
    flown = replace(base, controller=replace(base.controller, profile=profile))
    validate_scenario(flown)
    return flown
