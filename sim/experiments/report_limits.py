"""Section 4 of the results document, the accuracy limits, from the findings (pure templates).

The sweeps' tables and explanations, the yaw target against the gyro noise, the model error
and where the limits come from. The numbers come from :mod:`findings`; the arm's and the
firmware's constants from where they are defined.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from fractions import Fraction

from uavarm.config import ArmParams
from uavarm.sim.experiments.aggregate import MethodSummary
from uavarm.sim.experiments.findings import (
    MODEL_GAP_FRACTION,
    TRACKING_PAYLOAD_KG,
    AttitudeFinding,
    Contribution,
    EeTrend,
    GyroVerdict,
    NoiseFinding,
    PayloadFinding,
    SpeedFinding,
    SweepFinding,
    gyro_scenario_pairs,
    gyro_verdict,
    is_px4_gazebo_level,
    limit_contributions,
    model_gap_finding,
    sweep_finding,
    target_finding,
)
from uavarm.sim.experiments.gyro import PX4_GAZEBO_GYRO_DENSITY, GyroPoint
from uavarm.sim.experiments.limits import SWEEP_BASE, SweepResult
from uavarm.sim.experiments.report_format import cm, deg, deg_fine, figure, pct_change
from uavarm.sim.experiments.tables import markdown_table
from uavarm.sim.experiments.variants import FAST_JOINT_SPEED_RAD_S
from uavarm.sim.servos.xl320 import STALL_TORQUE_NM

# The firmware planner's jerk limit per joint: MotionLimits::max_jerk_rad_s3 in
# firmware/core/arm/trajectory.hpp (the planner's own, not a parameter, so not in the schema).
# tests/python/test_experiments_report.py checks that the two agree.
FIRMWARE_JERK_LIMIT_RAD_S3 = (80.0, 50.0)
_JOINT2_GEAR = ArmParams().joint2.gear_ratio  # servo shaft angle per joint-2 angle
_STAGE = Fraction(_JOINT2_GEAR).limit_denominator(16)
SERVO_LOAD_TEXT = (
    f"stall torque {STALL_TORQUE_NM:g} N m, {STALL_TORQUE_NM * _JOINT2_GEAR:.2f} N m at joint 2 "
    f"through the {_STAGE.numerator}:{_STAGE.denominator} stage"
)


def _value(unit: str, v: float) -> str:
    return f"{v:g} {unit}".replace(" x", "x")


def sweep_table(sw: SweepResult) -> str:
    """Rows: values; columns: arm motion measured, then EE and UAV RMS per method."""
    ee = sw.series("ee_rms_m")
    uav = sw.series("rms_pos_m")
    methods = list(ee)
    header_row = ["value", "peak joint speed j1 / j2 rad/s", "joint lag j1 / j2 deg", "stretch s"]
    header_row += [f"EE {m} cm" for m in methods] + [f"UAV {m} cm" for m in methods]
    rows = []
    for i, v in enumerate(sw.sweep.values):
        s1, s2 = sw.joint_speed_rad_s[i]
        lag = sw.joint_lag_rad[i] if i < len(sw.joint_lag_rad) else (math.nan, math.nan)
        st = sw.stretch_s[i] if i < len(sw.stretch_s) else math.nan
        row = [
            _value(sw.sweep.unit, v), f"{s1:.2f} / {s2:.2f}", f"{deg(lag[0])} / {deg(lag[1])}",
            "-" if not math.isfinite(st) else f"{st:.2f}",
        ]  # fmt: skip
        row += [cm(ee[m][i]).replace(" cm", "") for m in methods]
        row += [cm(uav[m][i]).replace(" cm", "") for m in methods]
        rows.append(row)
    return markdown_table(header_row, rows)


def _trend(t: EeTrend) -> str:
    if not t.ran:
        return f"{t.method}: not run"
    change = f" ({t.growth:.1f}x)" if t.first_ee_rms_m > 0.0 else ""
    return f"{t.method} {cm(t.first_ee_rms_m)} -> {cm(t.last_ee_rms_m)}{change}"


def _payload_text(f: PayloadFinding, hi: str) -> list[str]:
    out = []
    if f.oracle_left_pct is not None:
        out.append(f"At {hi} the oracle (the true wrench) still leaves {f.oracle_left_pct:.0f} % "
                   "of none's error.")  # fmt: skip
    t = f.tracking
    if t is not None:
        out.append(
            f"With the UAV held best ({t.best_method}), the end-effector error against the "
            f"commanded arm pose goes {cm(t.total_first_rms_m)} -> {cm(t.total_last_rms_m)} "
            f"while the UAV's part stays {cm(t.uav_first_rms_m)} -> {cm(t.uav_last_rms_m)}: the "
            "rest is the arm's own tracking (largest joint-2 lag behind its goal "
            f"{deg(t.joint2_lag_first_rad)} -> {deg(t.joint2_lag_last_rad)} deg), the XL-320's "
            f"position loop under a growing load ({SERVO_LOAD_TEXT})."
        )
    return out


def _speed_text(f: SpeedFinding, unit: str) -> list[str]:
    speeds = ", ".join(f"{_value(unit, v)}: {sp:.2f}" for v, sp in f.joint2_peak_speed_rad_s)
    out = [
        f"Measured peak joint-2 speed (rad/s): {speeds}; the firmware stretched moves by up to "
        f"{f.max_stretch_s:.2f} s beyond the asked duration (its jerk limit, "
        f"{FIRMWARE_JERK_LIMIT_RAD_S3[1]:g} rad/s^3 at joint 2, fixed in "
        "firmware/core/arm/trajectory.hpp, and the joint limits opened to the servo's no-load "
        f"{FAST_JOINT_SPEED_RAD_S:g} rad/s for this sweep)."
    ]
    g = f.growth
    if g is not None:
        others = ", ".join(f"{m} {x:.1f}x" for m, x in g.others)
        out.append(
            f"From the slowest to the fastest moves none's error changes {g.none_growth:.1f}x, "
            f"the others' {others}. "
            + (
                f"Faster moves hurt {', '.join(g.faster_hurts)} more than the uncompensated "
                "flight: the wrench pulses get shorter than the attitude loop's response."
                if g.faster_hurts
                else "No compensated method loses more than none: within this range the "
                "joint speed is not the limit."
            )
        )
    return out


def _noise_text(f: NoiseFinding, unit: str, hi: str) -> list[str]:
    parts = [
        f"{s.method}: {s.noise_share_pct:.0f} % of its error at {_value(unit, f.second_value)}, "
        f"{s.change_at_last_pct:+.0f} % at {hi}"
        for s in f.shares
    ]
    out = [
        "Share of the error that is due to sensor noise (1 - error without noise / error with "
        f"it) and the change at {hi}: " + "; ".join(parts) + "."
    ]
    if f.tilts:
        tilts = "; ".join(
            f"{t.method} {deg(t.first_tilt_rad)} -> {deg(t.last_tilt_rad)} deg "
            f"({'switched off' if t.switched_off else 'still correcting'})"
            for t in f.tilts
        )
        out.append(
            "Where a method's error climbs to none's, its largest tilt correction tells whether "
            f"it still corrected: {tilts}. A method whose tilt drops to near zero switched itself "
            "off: the host's corrections do that when their prediction residuals exceed the "
            "bound (residual gate), which noisier state estimates drive up; noise then limits "
            "the method by disabling it."
        )
    return out


def _attitude_text(f: AttitudeFinding) -> list[str]:
    verdict = (
        "even with the true wrench the remaining error follows the attitude loop's time "
        "constant: the attitude bandwidth is the limit of feed-forward compensation"
        if f.bandwidth_limits
        else "the remaining error of the oracle does not follow the attitude time constant "
        "strongly: something other than the attitude bandwidth limits it here"
    )
    return [f"The oracle's error changes {f.oracle_growth:.1f}x over this range: {verdict}."]


def explanation(f: SweepFinding) -> str:
    """Say where a sweep's limit comes from, in sentences of its finding's numbers."""
    lo, hi = _value(f.unit, f.first_value), _value(f.unit, f.last_value)
    out = [f"From {lo} to {hi} the end-effector RMS error goes "
           + "; ".join(_trend(t) for t in f.trends) + "."]  # fmt: skip
    d = f.detail
    if isinstance(d, PayloadFinding):
        out += _payload_text(d, hi)
    elif isinstance(d, SpeedFinding):
        out += _speed_text(d, f.unit)
    elif isinstance(d, NoiseFinding):
        out += _noise_text(d, f.unit, hi)
    elif isinstance(d, AttitudeFinding):
        out += _attitude_text(d)
    return " ".join(out)


def limit_explanation(sw: SweepResult) -> str:
    """Where this sweep's limit comes from, in sentences computed from its numbers."""
    return explanation(sweep_finding(sw))


def _model_gap_text(summaries: Mapping[str, MethodSummary]) -> str:
    f = model_gap_finding(summaries)
    if f is None:
        return "Feedforward, oracle or none did not run: the model-error gap is not measured.\n"
    text = (
        f"On the default maneuvers feedforward leaves {cm(f.feedforward_ee_rms_m)} end-effector "
        f"RMS error, the oracle {cm(f.oracle_ee_rms_m)}, none {cm(f.none_ee_rms_m)}. The oracle "
        "applies the same feed-forward law to the true wrench, so the feedforward-oracle gap is "
        "what the firmware's wrench (its configured masses and measured joint angles) and its "
        "preview miss: the model and measurement error. "
    )
    if f.share_of_removed_pct is not None:
        text += f"Here it is {f.share_of_removed_pct:.0f} % of the error the oracle removes."
    else:
        text += (
            f"Here the gap is {cm(f.gap_m)} (within {MODEL_GAP_FRACTION * 100:.0f} % of none's "
            "error): model and measurement error are not what limits the feed-forward on these "
            "maneuvers."
        )
    return text + "\n"


def _source(c: Contribution) -> str:
    v = c.values
    match c.source:
        case "attitude":
            return f"attitude bandwidth (tau {v[0]:.3g} s vs {v[1]:.3g} s)"
        case "noise":
            return f"sensor noise ({v[0]:g}x vs {v[1]:g}x)"
        case "tracking":
            return f"arm tracking: servo speed and torque ({v[0]:g} kg)"
        case "speed":
            return f"faster moves ({v[0]:g}x vs {v[1]:g}x durations)"
        case "model":
            return "model and measurement error (vs oracle)"
        case "floor":
            return "floor before any arm motion (bias and noise)"


def limits_summary(summaries: Mapping[str, MethodSummary], sweeps: Sequence[SweepResult]) -> str:
    """Tabulate what each source adds to the end-effector error at the defaults (cm)."""
    contributions = limit_contributions(summaries, sweeps)
    if not contributions:
        return ""
    rows = [[c.method, _source(c), cm(c.added_ee_rms_m)] for c in contributions]
    table = markdown_table(("method", "source", "adds to the end-effector RMS error"), rows)
    return (
        table + "\n\nEach figure is the difference of two measured points (see each sweep); "
        "they are not additive (the sources interact), but their order says which limit bites "
        "first at the default conditions.\n"
    )  # fmt: skip


def limits_section(
    summaries: Mapping[str, MethodSummary],
    sweeps: Sequence[SweepResult],
    gyro: Sequence[GyroPoint],
    figures: Mapping[str, str],
) -> str:
    """Section 4: the sweeps (``summaries``: the default comparison's methods)."""
    out = [
        "## 4. Accuracy limits\n",
        f"One quantity at a time on `{SWEEP_BASE.stem}` (both joints and a Cartesian reach, "
        f"{TRACKING_PAYLOAD_KG:g} kg), every method, the same seeds. EE = end-effector RMS "
        "error caused by the UAV, UAV = RMS of the 3-D UAV position error, both over the "
        "evaluation window.\n",
    ]
    for sw in sweeps:
        out += [f"### {sw.sweep.title}\n", sweep_table(sw), "", limit_explanation(sw), ""]
        out.append(figure(figures, f"limits_{sw.sweep.name}", f"Sweep: {sw.sweep.title}"))
    text = gyro_section(gyro)
    if text:
        out += ["### Yaw and the gyro noise\n", text]
    out += ["### Model error\n", _model_gap_text(summaries)]
    summary = limits_summary(summaries, sweeps)
    if summary:
        out += ["### Where the limits come from (measured)\n", summary]
    return "\n".join(out) + "\n"


def _yaw_cell(summary: MethodSummary | None) -> str:
    """RMS yaw of one method in degrees ("not run" without it)."""
    return deg_fine(summary.rms["rms_yaw_rad"]) if summary else "not run"


def _verdict_text(v: GyroVerdict | None) -> str:
    if v is None:
        return ""
    name, met, missed = v.set_name, v.met_factors, v.missed_factors
    holds = v.holds
    if holds == "everywhere":
        return f"On the {name} the target holds at every level flown."
    if holds == "nowhere":
        return f"On the {name} the target holds at none of the levels flown."
    if holds == "up_to":
        return (
            f"On the {name} the target holds up to {max(met):g}x the default gyro noise and "
            f"not from {min(missed):g}x on."
        )
    return (
        f"On the {name} the target holds at {', '.join(f'{f:g}x' for f in met)} and not at "
        f"{', '.join(f'{f:g}x' for f in missed)}."
    )


def _gyro_row(p: GyroPoint) -> list[str]:
    ms = p.result.methods
    none, ff = ms.get("none"), ms.get("feedforward")
    check = target_finding(ms)
    density = "-" if not math.isfinite(p.density) else f"{p.density:.2e}"
    level = f"{p.factor:g}x" + (" (PX4 Gazebo)" if is_px4_gazebo_level(p.density) else "")
    return [
        p.set_name, level, density, _yaw_cell(none), _yaw_cell(ff),
        *(pct_change(ff.ratio_to_none.get(f)) if ff else "not run"
          for f in ("rms_yaw_rad", "rms_x_m", "rms_y_m")),
        "-" if check is None else ("met" if check.met else "not met"),
    ]  # fmt: skip


def gyro_section(points: Sequence[GyroPoint]) -> str:
    """Render the yaw target against the gyro noise (sim/experiments/gyro.py)."""
    if not points:
        return ""
    table = markdown_table(
        ("scenarios", "gyro noise", "density rad/s/sqrt(Hz)", "none RMS yaw deg",
         "feedforward RMS yaw deg", "yaw vs none", "x vs none", "y vs none", "target"),
        [_gyro_row(p) for p in points],
    )  # fmt: skip
    sets = list(dict.fromkeys(p.set_name for p in points))
    verdicts = [_verdict_text(gyro_verdict([p for p in points if p.set_name == n])) for n in sets]
    per_scenario = _gyro_scenario_table(points)
    return (
        "The default and the variant scenarios again with only the gyro noise scaled "
        "(position, velocity and attitude noise, biases and delays unchanged), none and "
        "feedforward on the same seeds. The flight controller answers its gyro noise with real "
        "motion, in yaw directly and, with the link tilted out, through the vehicle's products "
        "of inertia from its roll and pitch; the gyro reads about zero while the loop moves the "
        "body, so no correction through the attitude reference can see it. For scale: the "
        f"PX4 / RotorS Gazebo IMU model uses {PX4_GAZEBO_GYRO_DENSITY:.2e} rad/s/sqrt(Hz).\n\n"
        + table
        + "\n\n"
        + " ".join(v for v in verdicts if v)
        + "\n"
        + (
            "\nPer scenario, without gyro noise and at the default level. What feedforward leaves "
            "at 0x is the part the gyro noise does not explain; the floor is the RMS yaw error "
            "before the arm moves, the same for every method.\n\n" + per_scenario + "\n"
            if per_scenario
            else ""
        )
    )


def _gyro_scenario_table(points: Sequence[GyroPoint]) -> str:
    """Per scenario: none and feedforward yaw without gyro noise and at 1x ("" without both)."""
    rows = []
    for pair in gyro_scenario_pairs(points):
        cells = []
        for per in (pair.without_noise, pair.at_default):
            none = None if per is None else per.get("none")
            ff = None if per is None else per.get("feedforward")
            cells += [
                _yaw_cell(none),
                _yaw_cell(ff),
                pct_change(ff.ratio_to_none.get("rms_yaw_rad")) if ff else "-",
            ]
        rows.append([pair.set_name, pair.scenario, *cells, deg_fine(pair.floor_yaw_rms_rad)])
    if not rows:
        return ""
    return markdown_table(
        ("scenarios", "scenario", "none yaw deg, 0x", "feedforward yaw deg, 0x",
         "yaw vs none, 0x", "none yaw deg, 1x", "feedforward yaw deg, 1x", "yaw vs none, 1x",
         "floor deg, 1x"),
        rows,
    )  # fmt: skip
