"""What the results document concludes, as typed findings (pure: aggregates in, findings out).

Each function reduces run aggregates (method summaries, sweeps, the pick-up runs, the
gyro-noise points) to frozen dataclasses of numbers and verdicts, units in the field names.
The templates (``report.py``, ``report_limits.py``) turn findings into sentences and tables
and compute nothing of their own. Every verdict threshold is named here, once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from uavarm.sim.experiments.aggregate import MethodSummary
from uavarm.sim.experiments.gyro import PX4_GAZEBO_GYRO_DENSITY, GyroPoint
from uavarm.sim.experiments.limits import PICKUP_METHODS, PickupResult, SweepResult
from uavarm.sim.experiments.metrics import RunMetrics
from uavarm.sim.scenario.maneuvers import PayloadEvent

# Issue 17: feedforward cuts the RMS error against none by at least 90 % in x and y and 75 %
# in yaw, settling no longer, judged on a realistic flight controller (the px4 profile).
TARGET_REDUCTION = {"rms_x_m": 0.90, "rms_y_m": 0.90, "rms_yaw_rad": 0.75}
TARGET_QUANTITIES = (("rms_x_m", "x"), ("rms_y_m", "y"), ("rms_yaw_rad", "yaw"))
SETTLE_TOLERANCE_S = 1e-9  # "settling no longer" allows this much
# The pick-up variants' labels: the mass parameter left at the take-off mass, and updated.
NOT_UPDATED_LABEL, UPDATED_LABEL = (m.name for m in PICKUP_METHODS)
MASS_UNCHANGED_KG = 0.01  # a smaller move of the mass parameter is no update
# A method corrected at the first sweep value when its largest tilt correction exceeded
# CORRECTING_TILT_RAD; it switched off when at the last value the tilt fell below
# SWITCHED_OFF_FRACTION of its first.
CORRECTING_TILT_RAD = math.radians(0.2)
SWITCHED_OFF_FRACTION = 0.2
# The oracle's error growing more than this over the attitude sweep: the bandwidth limits.
ATTITUDE_LIMIT_GROWTH = 1.5
# The feedforward-oracle gap counts when it exceeds this fraction of none's error.
MODEL_GAP_FRACTION = 0.02
# The measured points each contribution to the end-effector error is the difference of.
TRACKING_PAYLOAD_KG = 0.5  # the arm's own tracking: exp_combined's payload
NOISE_FACTORS = (1.0, 0.0)  # sensor noise: the default vs none
BASE_TIME_SCALE = 1.0  # faster moves: against the moves' own durations
PX4_GAZEBO_REL_TOL = 2e-3  # a gyro level this close to PX4 Gazebo's density is that level


@dataclass(frozen=True)
class QuantityCheck:
    """One quantity of the target: feedforward's RMS against none's."""

    quantity: str  # x, y or yaw
    ratio_to_none: float | None
    met: bool


@dataclass(frozen=True)
class TargetFinding:
    """Issue 17's target, feedforward against none."""

    quantities: tuple[QuantityCheck, ...]
    settle_s: float  # feedforward's mean settling time
    none_settle_s: float
    settle_not_longer: bool
    met: bool  # every quantity, the settling time, and no more unsettled runs than none


def target_finding(summaries: Mapping[str, MethodSummary]) -> TargetFinding | None:
    """Check issue 17's target; None when feedforward or none did not run."""
    ff = summaries.get("feedforward")
    none = summaries.get("none")
    if ff is None or none is None:
        return None
    checks = []
    for field_name, label in TARGET_QUANTITIES:
        r = ff.ratio_to_none.get(field_name)
        ok = r is not None and r <= 1.0 - TARGET_REDUCTION[field_name]
        checks.append(QuantityCheck(label, r, ok))
    settle_ok = math.isfinite(ff.settle_s) and ff.settle_s <= none.settle_s + SETTLE_TOLERANCE_S
    met = all(c.met for c in checks) and settle_ok and ff.unsettled_runs <= none.unsettled_runs
    return TargetFinding(tuple(checks), ff.settle_s, none.settle_s, settle_ok, met)


def _pooled_rms(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values))


def _finite_floors(summaries: Mapping[str, MethodSummary], name: str) -> list[float]:
    vals = [s.floor.get(name, math.nan) for s in summaries.values()]
    return [v for v in vals if math.isfinite(v)]


@dataclass(frozen=True)
class YawFloor:
    """The yaw error before any arm motion, and the best method's over the maneuvers."""

    floor_rms_rad: float
    best_method: str
    best_rms_rad: float


@dataclass(frozen=True)
class FloorFinding:
    """The error before any arm motion (sensor bias and noise) against the best method's."""

    uav_floor_rms_m: float
    ee_floor_rms_m: float | None  # None: no end-effector floor measured
    best_method: str  # the smallest UAV position RMS over the maneuvers
    best_rms_pos_m: float
    yaw: YawFloor | None


def floor_finding(summaries: Mapping[str, MethodSummary]) -> FloorFinding | None:
    """Pool the floors over the methods (RMS of RMS); None when none was measured."""
    vals = _finite_floors(summaries, "quiet_rms_pos_m")
    if not vals:
        return None
    ees = _finite_floors(summaries, "quiet_ee_rms_m")
    yaws = _finite_floors(summaries, "quiet_rms_yaw_rad")
    best = min(summaries.values(), key=lambda s: s.rms["rms_pos_m"])
    yaw = None
    if yaws:
        best_yaw = min(summaries.values(), key=lambda s: s.rms["rms_yaw_rad"])
        yaw = YawFloor(_pooled_rms(yaws), best_yaw.method, best_yaw.rms["rms_yaw_rad"])
    return FloorFinding(
        _pooled_rms(vals), _pooled_rms(ees) if ees else None, best.method, best.rms["rms_pos_m"],
        yaw,
    )  # fmt: skip


@dataclass(frozen=True)
class ModelGapFinding:
    """End-effector RMS of feedforward, oracle and none on the default maneuvers."""

    feedforward_ee_rms_m: float
    oracle_ee_rms_m: float
    none_ee_rms_m: float
    gap_m: float  # feedforward - oracle: the model and measurement error
    # The gap as a share of what the oracle removes; None: within MODEL_GAP_FRACTION of none.
    share_of_removed_pct: float | None


def model_gap_finding(summaries: Mapping[str, MethodSummary]) -> ModelGapFinding | None:
    """Measure the feedforward-oracle gap; None when one of the three did not run."""
    ff, orc, none = (summaries.get(m) for m in ("feedforward", "oracle", "none"))
    if ff is None or orc is None or none is None:
        return None
    e_ff, e_or, e_no = (s.rms["ee_rms_m"] for s in (ff, orc, none))
    gap = e_ff - e_or
    share = None
    if e_no > e_or and gap > MODEL_GAP_FRACTION * e_no:
        share = gap / (e_no - e_or) * 100
    return ModelGapFinding(e_ff, e_or, e_no, gap, share)


@dataclass(frozen=True)
class PickupRow:
    """One pick-up variant over its runs."""

    label: str
    runs: int
    peak_z_m: float  # the largest altitude error
    settle_z_s: float  # mean over the runs that settled; NaN when none did
    unsettled_runs: int
    time_left_s: float  # the shortest time a run had after the motion to settle
    final_mass_kg: float  # the mass parameter at the end (NaN: not known)


@dataclass(frozen=True)
class MassVerdict:
    """What the mass update did to the mass parameter and the settling."""

    not_updated_mass_kg: float
    updated_mass_kg: float
    true_mass_kg: float  # the take-off mass plus the payload picked up
    changed: bool  # False: the daemon never learnt of the payload
    updated_settle_z_s: float
    not_updated_settle_z_s: float


@dataclass(frozen=True)
class PickupFinding:
    """The pick-up experiment: its event, a row per variant, the mass update's effect."""

    scenario_name: str | None
    payload_kg: float | None  # None: the scenario picks nothing up
    pickup_t_s: float | None
    rows: tuple[PickupRow, ...]  # empty: no pick-up run finished
    verdict: MassVerdict | None  # None without both variants' final mass parameter


def _mean_settle_z(runs: Sequence[RunMetrics]) -> float:
    settled = [r.settle_z_s for r in runs if r.settle_z_s is not None]
    return sum(settled) / len(settled) if settled else math.nan


def _pickup_row(label: str, runs: Sequence[RunMetrics], final_mass_kg: float) -> PickupRow:
    unsettled = sum(r.settle_z_s is None for r in runs)
    return PickupRow(
        label, len(runs), max(r.peak_z_m for r in runs), _mean_settle_z(runs), unsettled,
        min(r.flight_end_s - r.motion_end_s for r in runs), final_mass_kg,
    )  # fmt: skip


def _mass_verdict(
    pickup: PickupResult, final_mass_kg: Mapping[str, float], payload_kg: float
) -> MassVerdict | None:
    off, on = final_mass_kg.get(NOT_UPDATED_LABEL), final_mass_kg.get(UPDATED_LABEL)
    if off is None or on is None:
        return None
    by = pickup.by_label
    return MassVerdict(
        off, on, off + payload_kg, not abs(on - off) < MASS_UNCHANGED_KG,
        _mean_settle_z(by.get(UPDATED_LABEL, [])), _mean_settle_z(by.get(NOT_UPDATED_LABEL, [])),
    )  # fmt: skip


def pickup_finding(pickup: PickupResult, final_mass_kg: Mapping[str, float]) -> PickupFinding:
    """Summarise the pick-up runs (``final_mass_kg``: label -> the last mass parameter)."""
    scenario = pickup.outcomes[0].spec.scenario if pickup.outcomes else None
    events = [m for m in scenario.maneuvers if isinstance(m, PayloadEvent)] if scenario else []
    ev = events[0] if events else None
    rows = tuple(
        _pickup_row(label, runs, final_mass_kg.get(label, math.nan))
        for label, runs in pickup.by_label.items()
    )
    payload = ev.mass_kg if ev else math.nan
    return PickupFinding(
        scenario.name if scenario else None, ev.mass_kg if ev else None, ev.t_s if ev else None,
        rows, _mass_verdict(pickup, final_mass_kg, payload) if rows else None,
    )  # fmt: skip


@dataclass(frozen=True)
class EeTrend:
    """One method's end-effector RMS error at the first and the last sweep value."""

    method: str
    first_ee_rms_m: float
    last_ee_rms_m: float

    @property
    def ran(self) -> bool:
        """Tell whether both ends were flown."""
        return math.isfinite(self.first_ee_rms_m) and math.isfinite(self.last_ee_rms_m)

    @property
    def growth(self) -> float:
        """Return last / first (NaN when not flown or the first is not positive)."""
        a, b = self.first_ee_rms_m, self.last_ee_rms_m
        return b / a if a > 0.0 and self.ran else math.nan


@dataclass(frozen=True)
class ArmTracking:
    """The best-held UAV's run: the error against the commanded arm pose and its UAV part."""

    best_method: str  # the smallest end-effector error at the heaviest payload
    total_first_rms_m: float  # ee_total_rms_m at the first and the last payload
    total_last_rms_m: float
    uav_first_rms_m: float  # ee_rms_m (the UAV's part)
    uav_last_rms_m: float
    joint2_lag_first_rad: float  # the largest joint-2 lag behind its goal
    joint2_lag_last_rad: float


@dataclass(frozen=True)
class PayloadFinding:
    """Payload sweep: what the true wrench leaves, and the arm's own tracking."""

    oracle_left_pct: float | None  # oracle / none at the heaviest payload; None: not both
    tracking: ArmTracking | None


@dataclass(frozen=True)
class SpeedGrowth:
    """How the error grows from the slowest to the fastest moves."""

    none_growth: float
    others: tuple[tuple[str, float], ...]  # method, growth
    faster_hurts: tuple[str, ...]  # the methods that grow more than none


@dataclass(frozen=True)
class SpeedFinding:
    """Speed sweep: measured joint-2 speeds, the firmware's stretch, the error's growth."""

    joint2_peak_speed_rad_s: tuple[tuple[float, float], ...]  # sweep value, speed
    max_stretch_s: float  # the most a move took beyond the asked duration
    growth: SpeedGrowth | None  # None: no none or no other method


@dataclass(frozen=True)
class NoiseShare:
    """One method's error due to sensor noise."""

    method: str
    noise_share_pct: float  # 1 - error without noise / error at the second value
    change_at_last_pct: float  # the error at the last value against without noise


@dataclass(frozen=True)
class TiltChange:
    """A method's largest tilt correction at the first and the last sweep value."""

    method: str
    first_tilt_rad: float
    last_tilt_rad: float
    switched_off: bool


@dataclass(frozen=True)
class NoiseFinding:
    """Noise sweep: the noise's share of each error, and who stopped correcting."""

    second_value: float  # the shares are of the error at this value
    shares: tuple[NoiseShare, ...]
    tilts: tuple[TiltChange, ...]  # the methods that corrected at the first value


@dataclass(frozen=True)
class AttitudeFinding:
    """Attitude sweep: whether the oracle's error follows the attitude time constant."""

    oracle_growth: float
    bandwidth_limits: bool


SweepDetail = PayloadFinding | SpeedFinding | NoiseFinding | AttitudeFinding


@dataclass(frozen=True)
class SweepFinding:
    """Where one sweep's limit comes from."""

    name: str
    unit: str
    first_value: float
    last_value: float
    trends: tuple[EeTrend, ...]  # every method of the sweep
    detail: SweepDetail | None  # None: nothing more to say about this sweep


def _ee(sw: SweepResult) -> dict[str, list[float]]:
    return sw.series("ee_rms_m")


def _at(sw: SweepResult, method: str, i: int) -> float:
    ys = _ee(sw).get(method)
    return ys[i] if ys else math.nan


def _trend(sw: SweepResult, method: str) -> EeTrend:
    ys = _ee(sw).get(method)
    return EeTrend(method, *((ys[0], ys[-1]) if ys else (math.nan, math.nan)))


def _best_method(sw: SweepResult) -> str | None:
    """Name the method with the smallest end-effector error at the sweep's last value."""
    last = {m: ys[-1] for m, ys in _ee(sw).items() if math.isfinite(ys[-1])}
    return min(last, key=lambda m: last[m]) if last else None


def payload_finding(sw: SweepResult) -> PayloadFinding:
    """Explain the payload sweep."""
    methods = set(_ee(sw))
    left = None
    if {"oracle", "none"} <= methods:
        left = _at(sw, "oracle", -1) / _at(sw, "none", -1) * 100
    best = _best_method(sw)
    tracking = None
    if best is not None:
        tot, ee = sw.series("ee_total_rms_m")[best], _ee(sw)[best]
        tracking = ArmTracking(
            best, tot[0], tot[-1], ee[0], ee[-1], sw.joint_lag_rad[0][1], sw.joint_lag_rad[-1][1]
        )
    return PayloadFinding(left, tracking)


def speed_finding(sw: SweepResult) -> SpeedFinding:
    """Explain the speed sweep."""
    speeds = tuple((v, sp[1]) for v, sp in zip(sw.sweep.values, sw.joint_speed_rad_s, strict=True))
    stretch = max((x for x in sw.stretch_s if math.isfinite(x)), default=math.nan)
    grow = {m: _trend(sw, m).growth for m in _ee(sw)}
    growth = None
    if "none" in grow and any(m != "none" for m in grow):
        others = tuple((m, g) for m, g in grow.items() if m != "none")
        hurts = tuple(m for m, g in others if g > grow["none"])
        growth = SpeedGrowth(grow["none"], others, hurts)
    return SpeedFinding(speeds, stretch, growth)


def _tilt_changes(sw: SweepResult) -> tuple[TiltChange, ...]:
    if not sw.correction_peak_rad:
        return ()
    first, last = sw.correction_peak_rad[0], sw.correction_peak_rad[-1]
    out = []
    for m, c0 in first.items():
        c1 = last.get(m, math.nan)
        if m != "none" and c0 > CORRECTING_TILT_RAD and math.isfinite(c1):
            out.append(TiltChange(m, c0, c1, c1 < SWITCHED_OFF_FRACTION * c0))
    return tuple(out)


def noise_finding(sw: SweepResult) -> NoiseFinding:
    """Explain the noise sweep."""
    shares = []
    for m in _ee(sw):
        e0, e1, e_hi = _at(sw, m, 0), _at(sw, m, 1), _at(sw, m, -1)
        if math.isfinite(e0) and e1 > 0.0:
            shares.append(NoiseShare(m, (1.0 - e0 / e1) * 100, (e_hi / e0 - 1.0) * 100))
    return NoiseFinding(sw.sweep.values[1], tuple(shares), _tilt_changes(sw))


def attitude_finding(sw: SweepResult) -> AttitudeFinding | None:
    """Explain the attitude sweep by the oracle's error; None when the oracle did not fly."""
    if "oracle" not in _ee(sw):
        return None
    g = _trend(sw, "oracle").growth
    return AttitudeFinding(g, g > ATTITUDE_LIMIT_GROWTH)


SWEEP_DETAILS: Mapping[str, Callable[[SweepResult], SweepDetail | None]] = {
    "payload": payload_finding,
    "speed": speed_finding,
    "noise": noise_finding,
    "attitude": attitude_finding,
}


def sweep_finding(sw: SweepResult) -> SweepFinding:
    """Say where the sweep's limit comes from: the trends and the sweep's own detail."""
    vals = sw.sweep.values
    detail = SWEEP_DETAILS.get(sw.sweep.name)
    return SweepFinding(
        sw.sweep.name, sw.sweep.unit, vals[0], vals[-1], tuple(_trend(sw, m) for m in _ee(sw)),
        detail(sw) if detail else None,
    )  # fmt: skip


ContributionSource = Literal["attitude", "noise", "tracking", "speed", "model", "floor"]


@dataclass(frozen=True)
class Contribution:
    """What one source adds to a method's end-effector RMS error at the defaults."""

    method: str
    source: ContributionSource
    added_ee_rms_m: float  # the difference of two measured points (the floor: measured)
    # The sweep values differenced: attitude (default, fastest tau), noise (factors), tracking
    # (the payload), speed (fastest scale, base); () for the model and the floor.
    values: tuple[float, ...] = ()


def _sweep(sweeps: Sequence[SweepResult], name: str) -> SweepResult | None:
    return next((s for s in sweeps if s.sweep.name == name), None)


def _default_value(sw: SweepResult) -> float:
    """Find the swept value that left the base scenario unchanged (its name has no '@')."""
    for v, sc in zip(sw.sweep.values, sw.sweep.scenarios, strict=True):
        if "@" not in sc.name:
            return v
    return math.nan


def _value_at(sw: SweepResult | None, method: str, value: float, field_name: str) -> float:
    if sw is None or value not in sw.sweep.values:
        return math.nan
    ys = sw.series(field_name).get(method)
    return ys[sw.sweep.values.index(value)] if ys else math.nan


def _difference(
    sw: SweepResult | None, method: str, a: float, b: float, fields: tuple[str, str]
) -> float:
    return _value_at(sw, method, a, fields[0]) - _value_at(sw, method, b, fields[1])


def _method_contributions(
    m: str, summaries: Mapping[str, MethodSummary], sweeps: Sequence[SweepResult]
) -> Iterable[Contribution]:
    att, noise, pay, speed = (_sweep(sweeps, n) for n in ("attitude", "noise", "payload", "speed"))
    ee = ("ee_rms_m", "ee_rms_m")
    if att is not None:
        fast, base = min(att.sweep.values), _default_value(att)
        yield Contribution(m, "attitude", _difference(att, m, base, fast, ee), (base, fast))
    yield Contribution(m, "noise", _difference(noise, m, *NOISE_FACTORS, ee), NOISE_FACTORS)
    p = TRACKING_PAYLOAD_KG
    yield Contribution(
        m, "tracking", _difference(pay, m, p, p, ("ee_total_rms_m", "ee_rms_m")), (p,)
    )
    if speed is not None:
        fastest = min(speed.sweep.values)
        yield Contribution(
            m, "speed", _difference(speed, m, fastest, BASE_TIME_SCALE, ee),
            (fastest, BASE_TIME_SCALE),
        )  # fmt: skip
    if m == "feedforward" and "oracle" in summaries:
        gap = summaries[m].rms["ee_rms_m"] - summaries["oracle"].rms["ee_rms_m"]
        yield Contribution(m, "model", gap)
    yield Contribution(m, "floor", summaries[m].floor.get("quiet_ee_rms_m", math.nan))


def limit_contributions(
    summaries: Mapping[str, MethodSummary], sweeps: Sequence[SweepResult]
) -> tuple[Contribution, ...]:
    """Tell what each source adds for feedforward and oracle, largest first within a method.

    Each contribution is a difference of two measured points: attitude bandwidth = error at
    the default attitude time constant - at the fastest tried; noise = at default noise - at
    none; arm tracking = error against the commanded pose - the UAV's part (default payload);
    model error = feedforward - oracle on the default maneuvers; speed = error at the fastest
    moves - at the default durations; the floor is the error before any arm motion.
    """
    out: list[Contribution] = []
    for m in (m for m in ("feedforward", "oracle") if m in summaries):
        items = _method_contributions(m, summaries, sweeps)
        out += sorted(
            items, key=lambda c: -c.added_ee_rms_m if math.isfinite(c.added_ee_rms_m) else 0.0
        )
    return tuple(out)


GyroHolds = Literal["everywhere", "nowhere", "up_to", "mixed"]


@dataclass(frozen=True)
class GyroVerdict:
    """Up to which gyro-noise level (times the default) the target holds on one set."""

    set_name: str
    met_factors: tuple[float, ...]
    missed_factors: tuple[float, ...]

    @property
    def holds(self) -> GyroHolds:
        """Everywhere, nowhere, up to a level (then never again), or at scattered levels."""
        if not self.missed_factors:
            return "everywhere"
        if not self.met_factors:
            return "nowhere"
        return "up_to" if max(self.met_factors) < min(self.missed_factors) else "mixed"


def gyro_verdict(points: Sequence[GyroPoint]) -> GyroVerdict | None:
    """Judge the target at each level of one set; None when no level could be judged."""
    judged = []
    for p in points:
        check = target_finding(p.result.methods)
        if check is not None:
            judged.append((p.factor, check.met))
    if not judged:
        return None
    return GyroVerdict(
        points[0].set_name,
        tuple(f for f, ok in judged if ok),
        tuple(f for f, ok in judged if not ok),
    )


def is_px4_gazebo_level(density: float) -> bool:
    """Tell whether a gyro-noise density is the PX4 / RotorS Gazebo IMU model's."""
    return math.isclose(density, PX4_GAZEBO_GYRO_DENSITY, rel_tol=PX4_GAZEBO_REL_TOL)


@dataclass(frozen=True)
class GyroScenarioPair:
    """One scenario of a set without gyro noise (0x) and at the default level (1x)."""

    set_name: str
    scenario: str
    without_noise: Mapping[str, MethodSummary] | None  # None: not flown at 0x
    at_default: Mapping[str, MethodSummary]
    floor_yaw_rms_rad: float  # feedforward's yaw before any arm motion at 1x (NaN: none)


def gyro_scenario_pairs(points: Sequence[GyroPoint]) -> tuple[GyroScenarioPair, ...]:
    """Line up each set's 0x and 1x scenarios (a set without both levels gives none)."""
    out = []
    for name in dict.fromkeys(p.set_name for p in points):
        low = next((p for p in points if p.set_name == name and p.factor == 0.0), None)
        full = next((p for p in points if p.set_name == name and p.factor == 1.0), None)
        if low is None or full is None:
            continue
        at_low = {k.split("@")[0]: v for k, v in low.result.scenarios.items()}
        for scenario, at_full in full.result.scenarios.items():
            ff = at_full.get("feedforward")
            floor = math.nan if ff is None else ff.floor.get("quiet_rms_yaw_rad", math.nan)
            out.append(GyroScenarioPair(name, scenario, at_low.get(scenario), at_full, floor))
    return tuple(out)
