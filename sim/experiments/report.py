"""docs/results.md as text, from the experiment results (pure: strings in, a string out).

Every number and every comparison sentence in the document is computed here from the runs;
nothing is typed in by hand except the thesis's own published figures (section 8.3.2 and
8.4 of the thesis), which are quoted as such.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from uavarm.sim.experiments.aggregate import MethodSummary
from uavarm.sim.experiments.compare import CompareResult, definitions
from uavarm.sim.experiments.gyro import PX4_GAZEBO_GYRO_DENSITY, GyroPoint
from uavarm.sim.experiments.identification import ModelInfo
from uavarm.sim.experiments.limits import PickupResult, SweepResult
from uavarm.sim.experiments.metrics import SETTLE_Z_M
from uavarm.sim.experiments.tables import UNITS, markdown_summary, markdown_table
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.maneuvers import CartesianMove, JointMove, PayloadEvent

# The thesis's published results (section 8.3.2, 8.2.1, 8.4), quoted for comparison.
THESIS_CLAIMS = (
    ("x RMS error, Euler-angle adjustment", "-40 % on average", "thesis", "rms_x_m"),
    ("yaw error, Euler-angle adjustment", "about the same as x (~ -40 %)", "thesis", "rms_yaw_rad"),
    ("y error, Euler-angle adjustment", "no improvement", "thesis", "rms_y_m"),
    ("x error, mirrored trajectory", "unchanged", "mirrored", "rms_x_m"),
)
# Issue 17: feedforward cuts the RMS error against none by at least 90 % in x and y and 75 %
# in yaw, settling no longer, judged on a realistic flight controller (the px4 profile).
TARGET_REDUCTION = {"rms_x_m": 0.90, "rms_y_m": 0.90, "rms_yaw_rad": 0.75}
PROFILE_TEXT = {
    "px4": "PX4 v1.15 defaults and structure",
    "ardupilot": "ArduCopter 4.5 defaults and structure",
    "stiff": "the simulator's first, stiff controller, kept for comparison",
}


@dataclass(frozen=True)
class ReportInputs:
    """Everything the document shows."""

    command: str
    date_utc: str
    commit: str
    compare: CompareResult
    variants: CompareResult | None
    variant_scenarios: tuple[Scenario, ...]
    sweeps: tuple[SweepResult, ...]
    pickup: PickupResult
    pickup_final_mass_kg: Mapping[str, float]
    model: ModelInfo | None
    figures: Mapping[str, str]  # name -> path relative to the document
    flights: int
    cached: int
    unavailable: Mapping[str, str] = field(default_factory=dict)
    failed: Sequence[str] = ()
    gyro: Sequence[GyroPoint] = ()
    profile: str = ""
    # Comparison blocks on other profiles: objects with profile, compare, variants, model.
    others: Sequence[Any] = ()


def _cm(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v * 100.0:.2f} cm"


def _pct_change(r: float | None) -> str:
    return "-" if r is None or not math.isfinite(r) else f"{(r - 1.0) * 100.0:+.0f} %"


def _fig(inputs: ReportInputs, name: str, caption: str) -> str:
    path = inputs.figures.get(name)
    return f"![{caption}]({path})\n\n*{caption}*\n" if path else f"*(figure {name} missing)*\n"


def header(inputs: ReportInputs) -> str:
    """Title and the generated-file notice."""
    return (
        "# Results: compensation methods and the limits of manipulation accuracy\n\n"
        "<!-- GENERATED FILE: do not edit by hand; rerun the command below. -->\n"
        f"> **Generated** by `{inputs.command}` on {inputs.date_utc} from commit "
        f"`{inputs.commit}`. Do not edit by hand: rerun the command. {inputs.flights} "
        f"simulated flights ({inputs.cached} reused from the run cache), whole stack (world "
        "+ native firmware + host daemon in lockstep); seeds "
        f"{', '.join(str(s) for s in inputs.compare.seeds)}.\n"
        + _profile_line(inputs)
    )


def _profile_line(inputs: ReportInputs) -> str:
    """Say which flight-controller profile the document's sections flew."""
    p = inputs.profile or inputs.compare.profile
    if not p:
        return ""
    others = ", ".join(f"`{o.profile}`" for o in inputs.others)
    more = f" Sections 1 and 2 end with the same comparison on {others}." if others else ""
    return (
        f"\n> Flight controller: profile **`{p}`** ({PROFILE_TEXT.get(p, p)}; "
        "docs/autopilots.md) in every table unless a table says otherwise." + more + "\n"
    )


def definitions_section() -> str:
    """Render what the numbers mean."""
    lines = ["## Definitions\n"]
    lines += [f"- **{k}**: {v}." for k, v in definitions().items()]
    lines.append(f"- Table columns: {UNITS}; `vs none` = change of the RMS against `none`.")
    return "\n".join(lines) + "\n"


def target_check(summaries: Mapping[str, MethodSummary]) -> tuple[bool, list[str]] | None:
    """Check issue 17's target (feedforward vs none): (met, one part per quantity), or None."""
    ff = summaries.get("feedforward")
    none = summaries.get("none")
    if ff is None or none is None:
        return None
    parts = []
    met = True
    for field_name, label in (("rms_x_m", "x"), ("rms_y_m", "y"), ("rms_yaw_rad", "yaw")):
        r = ff.ratio_to_none.get(field_name)
        ok = r is not None and r <= 1.0 - TARGET_REDUCTION[field_name]
        met = met and ok
        parts.append(f"{label} {_pct_change(r)} ({'met' if ok else 'NOT met'})")
    settle_ok = math.isfinite(ff.settle_s) and ff.settle_s <= none.settle_s + 1e-9
    met = met and settle_ok and ff.unsettled_runs <= none.unsettled_runs
    parts.append(
        f"settling {ff.settle_s:.2f} s vs {none.settle_s:.2f} s "
        f"({'not longer' if settle_ok else 'LONGER'})"
    )
    return met, parts


def _target_text(summaries: Mapping[str, MethodSummary]) -> str:
    check = target_check(summaries)
    if check is None:
        return "The target (feedforward vs none) cannot be checked: a method did not run.\n"
    met, parts = check
    verdict = "**met**" if met else "**not met**"
    t = TARGET_REDUCTION
    return (
        f"Target of issue 17 (feedforward at least {t['rms_x_m'] * 100:.0f} % less RMS error "
        f"than none in x and y, {t['rms_yaw_rad'] * 100:.0f} % in yaw, settling no longer): "
        f"{verdict}: " + "; ".join(parts) + ".\n"
    )


def _gyro_pointer(inputs: ReportInputs) -> str:
    if not inputs.gyro:
        return ""
    return (
        'Section 4 ("Yaw and the gyro noise") checks the same target at other gyro-noise levels.\n'
    )


def thesis_table(summaries: Mapping[str, MethodSummary]) -> str:
    """Render the thesis's published changes next to ours."""
    rows = []
    for what, thesis, method, field_name in THESIS_CLAIMS:
        s = summaries.get(method)
        here = _pct_change(s.ratio_to_none.get(field_name)) if s else "not run"
        ff = summaries.get("feedforward")
        ff_here = _pct_change(ff.ratio_to_none.get(field_name)) if ff else "not run"
        orc = summaries.get("oracle")
        orc_here = _pct_change(orc.ratio_to_none.get(field_name)) if orc else "not run"
        rows.append([what, thesis, f"{method}: {here}", ff_here, orc_here])
    return markdown_table(
        ("quantity", "thesis (Gazebo)", "here, same method", "here, feedforward", "oracle"),
        rows,
    )


def compare_section(inputs: ReportInputs) -> str:
    """Section 1: the methods on the default maneuvers."""
    c = inputs.compare
    out = [
        f"## 1. Compensation methods on the default maneuvers{_on(c.profile)}\n",
        "Scenarios: " + ", ".join(f"`{n}`" for n in c.scenarios) + "; every method flies the "
        "same maneuvers on the same seeds. The model-based methods use the model identified "
        "in section 5 (flights on other seeds).\n",
        "All scenarios pooled:\n",
        markdown_summary(c.methods),
        "",
        _target_text(c.methods) + _gyro_pointer(inputs),
        _floor_text(c.methods),
        "Against the thesis's published results (its Gazebo simulation, section 8.3.2):\n",
        thesis_table(c.methods),
        "",
    ]
    for name, per in c.scenarios.items():
        out += [f"Scenario `{name}`:\n", markdown_summary(per), ""]
        out.append(
            _fig(inputs, f"compare_{name}", f"{name}: error over time per method (first seed)")
        )
    return "\n".join(out) + "\n"


def _describe(s: Scenario) -> str:
    moves = [m for m in s.maneuvers if isinstance(m, JointMove | CartesianMove)]
    durations = sorted({m.duration_s for m in moves if m.duration_s is not None})
    dur = ", ".join(f"{d:g}" for d in durations) or "limit-driven"
    return (
        f"`{s.name}`: payload {s.arm.m3_kg:g} kg, link l2 {s.arm.l2_m:g} m, {len(moves)} moves "
        f"(durations {dur} s, starts {', '.join(f'{m.t_s:g}' for m in moves)} s)"
    )


def variants_section(inputs: ReportInputs) -> str:
    """Section 2: scenarios unlike the defaults."""
    if inputs.variants is None:
        return ""
    v = inputs.variants
    out = [
        f"## 2. Other payloads, arm lengths and timings{_on(v.profile)}\n",
        "The defaults were the scenarios the methods were developed on; these were not:\n",
        *(f"- {_describe(s)}" for s in inputs.variant_scenarios),
        "",
        markdown_summary(v.methods),
        "",
        _target_text(v.methods) + _gyro_pointer(inputs),
    ]
    for name, per in v.scenarios.items():
        out += [f"Scenario `{name}`:\n", markdown_summary(per), ""]
    out.append(others_section(inputs))
    return "\n".join(out) + "\n"


def _on(profile: str) -> str:
    return f" (profile `{profile}`)" if profile else ""


def others_section(inputs: ReportInputs) -> str:
    """Render the default and variant comparisons again on each other profile."""
    if not inputs.others:
        return ""
    out = [
        "### The same comparison on the other flight-controller profiles\n",
        "Each profile flies the same scenarios and seeds; its model-based methods use a model "
        "identified from that profile's own flights, and the feed-forward's loop model comes "
        "from that profile's published parameters (docs/autopilots.md).\n",
    ]
    for o in inputs.others:
        out += [f"#### Profile `{o.profile}` ({PROFILE_TEXT.get(o.profile, o.profile)})\n"]
        for what, res in (("default scenarios", o.compare), ("variant scenarios", o.variants)):
            out += [
                f"{what.capitalize()}, all pooled:\n",
                markdown_summary(res.methods),
                "",
                _target_text(res.methods),
            ]
        sweep = next((n for n in o.compare.scenarios if n.startswith("thesis_yaw_sweep")), None)
        if sweep is not None:
            out += [f"Scenario `{sweep}` on `{o.profile}`:\n",
                    markdown_summary(o.compare.scenarios[sweep]), ""]  # fmt: skip
    return "\n".join(out) + "\n"


def pickup_section(inputs: ReportInputs) -> str:
    """Section 3: altitude settling after a pick-up (fig. 22 analogue)."""
    p = inputs.pickup
    scenario = p.outcomes[0].spec.scenario if p.outcomes else None
    ev = [m for m in scenario.maneuvers if isinstance(m, PayloadEvent)] if scenario else []
    what = (
        f"a {ev[0].mass_kg:g} kg payload picked up at t = {ev[0].t_s:g} s"
        if ev
        else "a payload pick-up"
    )
    out = [
        "## 3. Altitude settling after a payload pick-up (thesis fig. 22 analogue)\n",
        f"Scenario `{scenario.name if scenario else '?'}`: {what}, the arm still. Without the "
        "mass update the altitude controller keeps the take-off mass and its integrator alone "
        "must make up the new weight; with it, the daemon raises the mass parameter. The thesis "
        "reports settling 'in order of tens seconds' with the wrong mass constant (section 7, "
        f"8.4). Settling: |z - z_ref| stays below {SETTLE_Z_M * 100:g} cm.\n",
    ]
    if not p.by_label:
        why = "; ".join(
            f"{k}: {v}"
            for k, v in inputs.unavailable.items()
            if k in ("mass parameter not updated", "mass update")
        )
        out.append(f"Not run here: {why or 'no pick-up run finished'}.\n")
        return "\n".join(out) + "\n"
    rows = []
    for label, runs in p.by_label.items():
        sag = max(r.peak_z_m for r in runs)
        settled = [r.settle_z_s for r in runs if r.settle_z_s is not None]
        unsettled = len(runs) - len(settled)
        mean = sum(settled) / len(settled) if settled else math.nan
        settle = f"{mean:.1f} s" if settled else "-"
        if unsettled:
            left = min(r.flight_end_s - r.motion_end_s for r in runs)
            settle += f" ({unsettled} run(s) not settled within {left:.0f} s)"
        final = inputs.pickup_final_mass_kg.get(label, math.nan)
        rows.append([label, str(len(runs)), _cm(sag), settle, f"{final:.3f} kg"])
    out.append(
        markdown_table(
            ("variant", "runs", "peak altitude error", "altitude settling", "final mass parameter"),
            rows,
        )
    )
    out.append("")
    out.append(_pickup_verdict(inputs, ev[0].mass_kg if ev else math.nan))
    out.append(
        _fig(
            inputs,
            "pickup_altitude",
            "Altitude error and mass parameter after the pick-up (first seed)",
        )
    )
    return "\n".join(out) + "\n"


def _pickup_verdict(inputs: ReportInputs, payload_kg: float) -> str:
    """Say what the mass update did, from the final mass parameters and settling times."""
    masses = inputs.pickup_final_mass_kg
    off, on = masses.get("mass parameter not updated"), masses.get("mass update")
    if off is None or on is None:
        return ""
    true_kg = off + payload_kg
    if abs(on - off) < 0.01:
        return (
            f"The mass update left the parameter at {on:.3f} kg (the true mass after the pick-up "
            f"is {true_kg:.3f} kg): the daemon was not told of the pick-up (its configured "
            "payload is the take-off one), and the firmware's wrench, computed from its "
            "configured masses, does not contain the new payload either, so the static-force "
            "estimate cannot see it. The thesis's fix, a right mass constant, needs the payload "
            "told to the daemon (or the firmware) at the pick-up.\n"
        )
    runs = inputs.pickup.by_label

    def settle(label: str) -> float:
        vals = [r.settle_z_s for r in runs.get(label, []) if r.settle_z_s is not None]
        return sum(vals) / len(vals) if vals else math.nan

    return (
        f"With the update the parameter reached {on:.3f} kg (true {true_kg:.3f} kg) and the "
        f"altitude settled in {settle('mass update'):.1f} s instead of "
        f"{settle('mass parameter not updated'):.1f} s.\n"
    )


def _first_last(sw: SweepResult, method: str, field_name: str) -> tuple[float, float]:
    ys = sw.series(field_name).get(method)
    if not ys:
        return math.nan, math.nan
    return ys[0], ys[-1]


def _fmt_value(sw: SweepResult, v: float) -> str:
    return f"{v:g} {sw.sweep.unit}".replace(" x", "x")


def _deg(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{math.degrees(v):.1f}"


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
            _fmt_value(sw, v), f"{s1:.2f} / {s2:.2f}", f"{_deg(lag[0])} / {_deg(lag[1])}",
            "-" if not math.isfinite(st) else f"{st:.2f}",
        ]  # fmt: skip
        row += [_cm(ee[m][i]).replace(" cm", "") for m in methods]
        row += [_cm(uav[m][i]).replace(" cm", "") for m in methods]
        rows.append(row)
    return markdown_table(header_row, rows)


def _trend(sw: SweepResult, method: str, field_name: str = "ee_rms_m") -> str:
    a, b = _first_last(sw, method, field_name)
    if not (math.isfinite(a) and math.isfinite(b)):
        return f"{method}: not run"
    change = f" ({b / a:.1f}x)" if a > 0.0 else ""
    return f"{method} {_cm(a)} -> {_cm(b)}{change}"


def _growth(sw: SweepResult, method: str) -> float:
    a, b = _first_last(sw, method, "ee_rms_m")
    return b / a if a > 0.0 and math.isfinite(a) and math.isfinite(b) else math.nan


def _at(sw: SweepResult, method: str, i: int) -> float:
    ys = sw.series("ee_rms_m").get(method)
    return ys[i] if ys else math.nan


def _best_method(sw: SweepResult) -> str | None:
    """Name the method with the smallest end-effector error at the sweep's last value."""
    last = {m: ys[-1] for m, ys in sw.series("ee_rms_m").items() if math.isfinite(ys[-1])}
    return min(last, key=lambda m: last[m]) if last else None


def _switched_off(sw: SweepResult) -> list[str]:
    """Methods whose largest tilt correction falls below a fifth of its first value."""
    if not sw.correction_peak_rad:
        return []
    first, last = sw.correction_peak_rad[0], sw.correction_peak_rad[-1]
    out = []
    for m, c0 in first.items():
        c1 = last.get(m, math.nan)
        if m != "none" and c0 > math.radians(0.2) and math.isfinite(c1):
            state = "switched off" if c1 < 0.2 * c0 else "still correcting"
            out.append(f"{m} {_deg(c0)} -> {_deg(c1)} deg ({state})")
    return out


def limit_explanation(sw: SweepResult) -> str:
    """Where this sweep's limit comes from, in sentences computed from its numbers."""
    vals = sw.sweep.values
    lo, hi = _fmt_value(sw, vals[0]), _fmt_value(sw, vals[-1])
    methods = list(sw.series("ee_rms_m"))
    out = [f"From {lo} to {hi} the end-effector RMS error goes " +
           "; ".join(_trend(sw, m) for m in methods) + "."]  # fmt: skip
    name = sw.sweep.name
    has = set(methods)
    if name == "payload":
        if {"oracle", "none"} <= has:
            frac = _at(sw, "oracle", -1) / _at(sw, "none", -1)
            out.append(f"At {hi} the oracle (the true wrench) still leaves {frac * 100:.0f} % of "
                       "none's error.")  # fmt: skip
        best = _best_method(sw)
        if best is not None:
            tot = sw.series("ee_total_rms_m")[best]
            ee = sw.series("ee_rms_m")[best]
            lag_a, lag_b = sw.joint_lag_rad[0][1], sw.joint_lag_rad[-1][1]
            out.append(
                f"With the UAV held best ({best}), the end-effector error against the commanded "
                f"arm pose goes {_cm(tot[0])} -> {_cm(tot[-1])} while the UAV's part stays "
                f"{_cm(ee[0])} -> {_cm(ee[-1])}: the rest is the arm's own tracking (largest "
                f"joint-2 lag behind its goal {_deg(lag_a)} -> {_deg(lag_b)} deg), the XL-320's "
                "position loop under a growing load (stall torque 0.39 N m, 1.04 N m at joint 2 "
                "through the 8:3 stage)."
            )
    elif name == "speed":
        speeds = ", ".join(
            f"{_fmt_value(sw, v)}: {sp[1]:.2f}"
            for v, sp in zip(vals, sw.joint_speed_rad_s, strict=True)
        )
        stretch = max((x for x in sw.stretch_s if math.isfinite(x)), default=math.nan)
        out.append(
            f"Measured peak joint-2 speed (rad/s): {speeds}; the firmware stretched moves by up "
            f"to {stretch:.2f} s beyond the asked duration (its jerk limit, 50 rad/s^3 at joint "
            "2, fixed in firmware/core/arm/trajectory.hpp, and the joint limits opened to the "
            "servo's no-load 4.5 rad/s for this sweep)."
        )
        grow = {m: _growth(sw, m) for m in methods}
        if "none" in grow and any(m != "none" for m in grow):
            others = ", ".join(f"{m} {g:.1f}x" for m, g in grow.items() if m != "none")
            faster_hurts = [m for m, g in grow.items() if m != "none" and g > grow["none"]]
            out.append(
                f"From the slowest to the fastest moves none's error changes "
                f"{grow['none']:.1f}x, the others' {others}. "
                + (
                    f"Faster moves hurt {', '.join(faster_hurts)} more than the uncompensated "
                    "flight: the wrench pulses get shorter than the attitude loop's response."
                    if faster_hurts
                    else "No compensated method loses more than none: within this range the "
                    "joint speed is not the limit."
                )
            )
    elif name == "noise":
        parts = []
        for m in methods:
            e0, e1, e_hi = _at(sw, m, 0), _at(sw, m, 1), _at(sw, m, -1)
            if math.isfinite(e0) and e1 > 0.0:
                parts.append(
                    f"{m}: {(1.0 - e0 / e1) * 100:.0f} % of its error at "
                    f"{_fmt_value(sw, vals[1])}, {(e_hi / e0 - 1.0) * 100:+.0f} % at {hi}"
                )
        out.append(
            "Share of the error that is due to sensor noise (1 - error without noise / error "
            f"with it) and the change at {hi}: " + "; ".join(parts) + "."
        )
        off = _switched_off(sw)
        if off:
            out.append(
                "Where a method's error climbs to none's, its largest tilt correction tells "
                "whether it still corrected: " + "; ".join(off) + ". A method whose tilt drops "
                "to near zero switched itself off: the host's corrections do that when their "
                "prediction residuals exceed the bound (residual gate), which noisier state "
                "estimates drive up; noise then limits the method by disabling it."
            )
    elif name == "attitude" and "oracle" in has:
        g = _growth(sw, "oracle")
        verdict = (
            "even with the true wrench the remaining error follows the attitude loop's time "
            "constant: the attitude bandwidth is the limit of feed-forward compensation"
            if g > 1.5
            else "the remaining error of the oracle does not follow the attitude time constant "
            "strongly: something other than the attitude bandwidth limits it here"
        )
        out.append(f"The oracle's error changes {g:.1f}x over this range: {verdict}.")
    return " ".join(out)


def limits_section(inputs: ReportInputs) -> str:
    """Section 4: the sweeps."""
    out = [
        "## 4. Accuracy limits\n",
        "One quantity at a time on `exp_combined` (both joints and a Cartesian reach, 0.5 kg), "
        "every method, the same seeds. EE = end-effector RMS error caused by the UAV, UAV = "
        "RMS of the 3-D UAV position error, both over the evaluation window.\n",
    ]
    model_gap = _model_gap(inputs.compare.methods)
    for sw in inputs.sweeps:
        out += [f"### {sw.sweep.title}\n", sweep_table(sw), "", limit_explanation(sw), ""]
        out.append(_fig(inputs, f"limits_{sw.sweep.name}", f"Sweep: {sw.sweep.title}"))
    gyro = gyro_section(inputs)
    if gyro:
        out += ["### Yaw and the gyro noise\n", gyro]
    out += ["### Model error\n", model_gap]
    summary = limits_summary(inputs)
    if summary:
        out += ["### Where the limits come from (measured)\n", summary]
    return "\n".join(out) + "\n"


def _deg_fine(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{math.degrees(v):.4f}"


def _yaw_cell(summary: MethodSummary | None) -> str:
    """RMS yaw of one method in degrees ("not run" without it)."""
    return _deg_fine(summary.rms["rms_yaw_rad"]) if summary else "not run"


def _gyro_verdict(points: Sequence[GyroPoint]) -> str:
    """Say up to which gyro-noise level the target holds for one set (points by factor)."""
    judged: list[tuple[float, bool]] = []
    for p in points:
        check = target_check(p.result.methods)
        if check is not None:
            judged.append((p.factor, check[0]))
    if not judged:
        return ""
    name = points[0].set_name
    met = [f for f, ok in judged if ok]
    missed = [f for f, ok in judged if not ok]
    if not missed:
        return f"On the {name} the target holds at every level flown."
    if not met:
        return f"On the {name} the target holds at none of the levels flown."
    if max(met) < min(missed):
        return (
            f"On the {name} the target holds up to {max(met):g}x the default gyro noise and "
            f"not from {min(missed):g}x on."
        )
    return (
        f"On the {name} the target holds at {', '.join(f'{f:g}x' for f in met)} and not at "
        f"{', '.join(f'{f:g}x' for f in missed)}."
    )


def gyro_section(inputs: ReportInputs) -> str:
    """Render the yaw target against the gyro noise (sim/experiments/gyro.py)."""
    if not inputs.gyro:
        return ""
    rows = []
    for p in inputs.gyro:
        ms = p.result.methods
        none, ff = ms.get("none"), ms.get("feedforward")
        check = target_check(ms)
        density = "-" if not math.isfinite(p.density) else f"{p.density:.2e}"
        level = f"{p.factor:g}x"
        if math.isclose(p.density, PX4_GAZEBO_GYRO_DENSITY, rel_tol=2e-3):
            level += " (PX4 Gazebo)"
        rows.append([
            p.set_name, level, density,
            _yaw_cell(none),
            _yaw_cell(ff),
            *(_pct_change(ff.ratio_to_none.get(f)) if ff else "not run"
              for f in ("rms_yaw_rad", "rms_x_m", "rms_y_m")),
            "-" if check is None else ("met" if check[0] else "not met"),
        ])  # fmt: skip
    table = markdown_table(
        ("scenarios", "gyro noise", "density rad/s/sqrt(Hz)", "none RMS yaw deg",
         "feedforward RMS yaw deg", "yaw vs none", "x vs none", "y vs none", "target"),
        rows,
    )  # fmt: skip
    sets = list(dict.fromkeys(p.set_name for p in inputs.gyro))
    verdicts = [_gyro_verdict([p for p in inputs.gyro if p.set_name == n]) for n in sets]
    per_scenario = _gyro_scenario_table(inputs.gyro)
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
    for name in dict.fromkeys(p.set_name for p in points):
        low = next((p for p in points if p.set_name == name and p.factor == 0.0), None)
        full = next((p for p in points if p.set_name == name and p.factor == 1.0), None)
        if low is None or full is None:
            continue
        at_low = {k.split("@")[0]: v for k, v in low.result.scenarios.items()}
        for scenario, at_full in full.result.scenarios.items():
            cells = []
            for per in (at_low.get(scenario), at_full):
                none = None if per is None else per.get("none")
                ff = None if per is None else per.get("feedforward")
                cells += [
                    _yaw_cell(none),
                    _yaw_cell(ff),
                    _pct_change(ff.ratio_to_none.get("rms_yaw_rad")) if ff else "-",
                ]
            ff_full = at_full.get("feedforward")
            floor = (
                math.nan if ff_full is None else ff_full.floor.get("quiet_rms_yaw_rad", math.nan)
            )
            rows.append([name, scenario, *cells, _deg_fine(floor)])
    if not rows:
        return ""
    return markdown_table(
        ("scenarios", "scenario", "none yaw deg, 0x", "feedforward yaw deg, 0x",
         "yaw vs none, 0x", "none yaw deg, 1x", "feedforward yaw deg, 1x", "yaw vs none, 1x",
         "floor deg, 1x"),
        rows,
    )  # fmt: skip


def _sweep(inputs: ReportInputs, name: str) -> SweepResult | None:
    return next((s for s in inputs.sweeps if s.sweep.name == name), None)


def _default_value(sw: SweepResult | None, fallback: float) -> float:
    """Find the swept value that left the base scenario unchanged (its name has no '@')."""
    if sw is None:
        return fallback
    for v, sc in zip(sw.sweep.values, sw.sweep.scenarios, strict=True):
        if "@" not in sc.name:
            return v
    return fallback


def _value_at(sw: SweepResult | None, method: str, value: float, field_name: str) -> float:
    if sw is None or value not in sw.sweep.values:
        return math.nan
    ys = sw.series(field_name).get(method)
    return ys[sw.sweep.values.index(value)] if ys else math.nan


def limits_summary(inputs: ReportInputs) -> str:
    """Tabulate what each source adds to the end-effector error at the defaults (cm).

    Each contribution is a difference of two measured points: attitude bandwidth = error at
    the default attitude time constant - at the fastest tried; noise = at default noise - at
    none; arm tracking = error against the commanded pose - the UAV's part (default payload);
    model error = feedforward - oracle on the default maneuvers; speed = error at the fastest
    moves - at the default durations; the floor is the error before any arm motion.
    """
    methods = [m for m in ("feedforward", "oracle") if m in inputs.compare.methods]
    if not methods:
        return ""
    att, noise, pay, speed = (_sweep(inputs, n) for n in ("attitude", "noise", "payload", "speed"))
    rows = []
    for m in methods:
        items: list[tuple[str, float]] = []
        if att is not None:
            fast = min(att.sweep.values)
            base = _default_value(att, math.nan)
            items.append(
                (
                    f"attitude bandwidth (tau {base:.3g} s vs {fast:.3g} s)",
                    _value_at(att, m, base, "ee_rms_m") - _value_at(att, m, fast, "ee_rms_m"),
                )
            )
        items.append(
            (
                "sensor noise (1x vs 0x)",
                _value_at(noise, m, 1.0, "ee_rms_m") - _value_at(noise, m, 0.0, "ee_rms_m"),
            )
        )
        items.append(
            (
                "arm tracking: servo speed and torque (0.5 kg)",
                _value_at(pay, m, 0.5, "ee_total_rms_m") - _value_at(pay, m, 0.5, "ee_rms_m"),
            )
        )
        if speed is not None:
            fastest = min(speed.sweep.values)
            items.append(
                (
                    f"faster moves ({fastest:g}x vs 1x durations)",
                    _value_at(speed, m, fastest, "ee_rms_m") - _value_at(speed, m, 1.0, "ee_rms_m"),
                )
            )
        if m == "feedforward" and "oracle" in inputs.compare.methods:
            items.append(
                (
                    "model and measurement error (vs oracle)",
                    inputs.compare.methods[m].rms["ee_rms_m"]
                    - inputs.compare.methods["oracle"].rms["ee_rms_m"],
                )
            )
        floor = inputs.compare.methods[m].floor.get("quiet_ee_rms_m", math.nan)
        items.append(("floor before any arm motion (bias and noise)", floor))
        for what, v in sorted(items, key=lambda x: -x[1] if math.isfinite(x[1]) else 0.0):
            rows.append([m, what, _cm(v)])
    table = markdown_table(("method", "source", "adds to the end-effector RMS error"), rows)
    return (
        table + "\n\nEach figure is the difference of two measured points (see each sweep); "
        "they are not additive (the sources interact), but their order says which limit bites "
        "first at the default conditions.\n"
    )  # fmt: skip


def _model_gap(summaries: Mapping[str, MethodSummary]) -> str:
    ff, orc, none = (summaries.get(m) for m in ("feedforward", "oracle", "none"))
    if ff is None or orc is None or none is None:
        return "Feedforward, oracle or none did not run: the model-error gap is not measured.\n"
    e_ff, e_or, e_no = (s.rms["ee_rms_m"] for s in (ff, orc, none))
    text = (
        f"On the default maneuvers feedforward leaves {_cm(e_ff)} end-effector RMS error, the "
        f"oracle {_cm(e_or)}, none {_cm(e_no)}. The oracle applies the same feed-forward law to "
        "the true wrench, so the feedforward-oracle gap is what the firmware's wrench (its "
        "configured masses and measured joint angles) and its preview miss: the model and "
        "measurement error. "
    )
    gap = e_ff - e_or
    if e_no > e_or and gap > 0.02 * e_no:
        text += f"Here it is {gap / (e_no - e_or) * 100:.0f} % of the error the oracle removes."
    else:
        text += (
            f"Here the gap is {_cm(gap)} (within {0.02 * 100:.0f} % of none's error): model and "
            "measurement error are not what limits the feed-forward on these maneuvers."
        )
    return text + "\n"


def _floor_text(summaries: Mapping[str, MethodSummary]) -> str:
    vals = [s.floor.get("quiet_rms_pos_m", math.nan) for s in summaries.values()]
    ees = [s.floor.get("quiet_ee_rms_m", math.nan) for s in summaries.values()]
    yaws = [s.floor.get("quiet_rms_yaw_rad", math.nan) for s in summaries.values()]
    vals = [v for v in vals if math.isfinite(v)]
    ees = [v for v in ees if math.isfinite(v)]
    yaws = [v for v in yaws if math.isfinite(v)]
    if not vals:
        return ""
    floor = math.sqrt(sum(v * v for v in vals) / len(vals))
    text = (
        f"The floor, measured before any arm motion in the same flights (sensor bias and noise "
        f"only), is {_cm(floor)} UAV position RMS"
    )
    if ees:
        text += f" and {_cm(math.sqrt(sum(v * v for v in ees) / len(ees)))} at the end-effector"
    best = min(summaries.values(), key=lambda s: s.rms["rms_pos_m"])
    text += (
        f"; the best method ({best.method}) leaves {_cm(best.rms['rms_pos_m'])} UAV position "
        "RMS over the maneuvers."
    )
    if yaws:
        yaw_floor = math.sqrt(sum(v * v for v in yaws) / len(yaws))
        best_yaw = min(summaries.values(), key=lambda s: s.rms["rms_yaw_rad"])
        text += (
            f" In yaw the floor is {math.degrees(yaw_floor):.3f} deg with the arm hanging; "
            f"the best method ({best_yaw.method}) leaves "
            f"{math.degrees(best_yaw.rms['rms_yaw_rad']):.3f} deg. With the link tilted out the "
            "whole vehicle's products of inertia also turn every roll and pitch acceleration "
            "into yaw. feedforward cancels what the position controller's commands cause "
            "(host/correct/coupling.py); what the flight controller's answer to its own gyro "
            "noise causes no correction through the attitude reference can see, so in a "
            "scenario whose moves exert no yaw torque the methods stay close to none in yaw."
        )
    return text + "\n"


def _fit(v: Any) -> str:
    return "-" if not isinstance(v, int | float) or not math.isfinite(v) else f"{v:.1f}"


def ident_section(inputs: ReportInputs) -> str:
    """Section 5: the identification report (figs. 12-14 analogues)."""
    m = inputs.model
    out = ["## 5. Identification (thesis figs. 12-14 analogues)\n"]
    if m is None:
        out.append("No model: identification did not run or failed.\n")
        return "\n".join(out)
    logs = ", ".join(f"`{p.name[:12]}`" for p in m.logs) or "given on the command line"
    sg = m.fits.get("savgol") or {}
    split = (m.fits.get("split") or {}).get("samples") or {}
    out.append(
        f"Model `{m.path.name}` ({m.source}) from random-excitation flights of "
        "`configs/ident_random.toml` on seeds disjoint from the evaluation seeds (logs "
        f"{logs}). Savitzky-Golay window {sg.get('window', '-')} samples, order "
        f"{sg.get('order', '-')} ({sg.get('chosen_by', '-')}). Held-out data: the logs are cut "
        "into 5 s chunks dealt fit-fit-fit-select-test; the fit % below is on the test chunks "
        f"(fit {split.get('fit', '-')}, select {split.get('select', '-')}, test "
        f"{split.get('test', '-')} samples), NRMSE fit % = 100 (1 - |y - y_hat| / |y - mean y|)."
        "\n"
    )
    rows = []
    for axis in ("x", "y", "z", "yaw"):
        a = m.fits.get(axis)
        if not isinstance(a, dict):
            skipped = (m.fits.get("skipped") or {}).get(axis, "not identified")
            rows.append([axis, f"not identified: {skipped}", "-", "-", "-", "-"])
            continue
        rows.append([
            axis, str(a.get("structure", "-")),
            _fit(a.get("free_run_fit_pct")), _fit(a.get("one_step_fit_pct")),
            _fit(a.get("thesis_free_run_fit_pct")), _fit(a.get("thesis_one_step_fit_pct")),
        ])  # fmt: skip
    out.append(markdown_table(
        ("axis", "selected structure", "free-run fit %", "one-step fit %",
         "thesis form free-run %", "thesis form one-step %"),
        rows,
    ))  # fmt: skip
    q = m.fits.get("q_rad_per_mps2")
    if isinstance(q, int | float) and q > 0:
        out.append(
            f"\nq of eq. 55 identified as {q:.4f} rad per m/s^2 (1/q = {1.0 / q:.2f}; the thesis "
            "found 1/6.35, the small-angle physics gives 1/g = 1/9.81).\n"
        )
    out.append(
        "The thesis form for x and y is eq. 42 with shared parameters, for yaw eq. 46. "
        "The thesis shows its fits only as figures (figs. 12-14), so no number to compare.\n"
    )
    for axis in ("x", "y", "z", "yaw"):
        if f"ident_{axis}" in inputs.figures:
            out.append(_fig(inputs, f"ident_{axis}", f"Identification, {axis} axis, test data"))
    return "\n".join(out) + "\n"


def problems_section(inputs: ReportInputs) -> str:
    """Render what could not run, if anything."""
    if not inputs.unavailable and not inputs.failed:
        return ""
    out = ["## Not run or failed\n"]
    out += [f"- `{k}`: {v}" for k, v in inputs.unavailable.items()]
    out += [f"- failed: {f}" for f in inputs.failed]
    return "\n".join(out) + "\n"


def reproduce_section(inputs: ReportInputs) -> str:
    """How to make this file again."""
    return (
        "## Reproduce\n\n"
        f"```\n{inputs.command}\n```\n\n"
        "Runs are cached in `build/experiments/` under a hash of the scenario, method, seed, "
        "model and code version; an interrupted run resumes where it stopped "
        "(`--no-resume` redoes everything). `uavarm compare` gives section 1 alone.\n"
    )


def render(inputs: ReportInputs) -> str:
    """Render the whole document."""
    parts = [
        header(inputs),
        definitions_section(),
        compare_section(inputs),
        variants_section(inputs),
        pickup_section(inputs),
        limits_section(inputs),
        ident_section(inputs),
        problems_section(inputs),
        reproduce_section(inputs),
    ]
    return "\n".join(p for p in parts if p).rstrip() + "\n"
