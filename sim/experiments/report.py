"""docs/results.md as text, from the experiment results (pure: inputs in, a string out).

Templates only: every number and every verdict comes from :mod:`findings`, section 4 is
rendered by :mod:`report_limits`, and a constant held elsewhere in the code is imported from
there. Nothing is typed in by hand except the thesis's own published figures (section 8.3.2
and 8.4 of the thesis), which are quoted as such.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from uavarm.host.ident.split import SplitPlan
from uavarm.sim.experiments.aggregate import MethodSummary
from uavarm.sim.experiments.cache import DEFAULT_CACHE_DIR
from uavarm.sim.experiments.compare import CompareResult, definitions
from uavarm.sim.experiments.findings import (
    NOT_UPDATED_LABEL,
    TARGET_REDUCTION,
    UPDATED_LABEL,
    FloorFinding,
    MassVerdict,
    PickupRow,
    floor_finding,
    pickup_finding,
    target_finding,
)
from uavarm.sim.experiments.gyro import GyroPoint
from uavarm.sim.experiments.identification import IDENT_SCENARIO, ModelInfo
from uavarm.sim.experiments.limits import PickupResult, SweepResult
from uavarm.sim.experiments.metrics import SETTLE_Z_M
from uavarm.sim.experiments.report_format import cm, figure, pct_change
from uavarm.sim.experiments.report_limits import limits_section as render_limits
from uavarm.sim.experiments.tables import UNITS, markdown_summary, markdown_table
from uavarm.sim.scenario.config import Scenario
from uavarm.sim.scenario.maneuvers import CartesianMove, JointMove
from uavarm.sim.scenario.params import G_MPS2

# The thesis's published results (section 8.3.2, 8.2.1, 8.4), quoted for comparison.
THESIS_CLAIMS = (
    ("x RMS error, Euler-angle adjustment", "-40 % on average", "thesis", "rms_x_m"),
    ("yaw error, Euler-angle adjustment", "about the same as x (~ -40 %)", "thesis", "rms_yaw_rad"),
    ("y error, Euler-angle adjustment", "no improvement", "thesis", "rms_y_m"),
    ("x error, mirrored trajectory", "unchanged", "mirrored", "rms_x_m"),
)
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


def _target_text(summaries: Mapping[str, MethodSummary]) -> str:
    check = target_finding(summaries)
    if check is None:
        return "The target (feedforward vs none) cannot be checked: a method did not run.\n"
    parts = [
        f"{q.quantity} {pct_change(q.ratio_to_none)} ({'met' if q.met else 'NOT met'})"
        for q in check.quantities
    ]
    parts.append(
        f"settling {check.settle_s:.2f} s vs {check.none_settle_s:.2f} s "
        f"({'not longer' if check.settle_not_longer else 'LONGER'})"
    )
    verdict = "**met**" if check.met else "**not met**"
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
        here = pct_change(s.ratio_to_none.get(field_name)) if s else "not run"
        ff = summaries.get("feedforward")
        ff_here = pct_change(ff.ratio_to_none.get(field_name)) if ff else "not run"
        orc = summaries.get("oracle")
        orc_here = pct_change(orc.ratio_to_none.get(field_name)) if orc else "not run"
        rows.append([what, thesis, f"{method}: {here}", ff_here, orc_here])
    return markdown_table(
        ("quantity", "thesis (Gazebo)", "here, same method", "here, feedforward", "oracle"),
        rows,
    )


def _floor_text(f: FloorFinding | None) -> str:
    if f is None:
        return ""
    text = (
        f"The floor, measured before any arm motion in the same flights (sensor bias and noise "
        f"only), is {cm(f.uav_floor_rms_m)} UAV position RMS"
    )
    if f.ee_floor_rms_m is not None:
        text += f" and {cm(f.ee_floor_rms_m)} at the end-effector"
    text += (
        f"; the best method ({f.best_method}) leaves {cm(f.best_rms_pos_m)} UAV position "
        "RMS over the maneuvers."
    )
    if f.yaw is not None:
        text += (
            f" In yaw the floor is {math.degrees(f.yaw.floor_rms_rad):.3f} deg with the arm "
            f"hanging; the best method ({f.yaw.best_method}) leaves "
            f"{math.degrees(f.yaw.best_rms_rad):.3f} deg. With the link tilted out the "
            "whole vehicle's products of inertia also turn every roll and pitch acceleration "
            "into yaw. feedforward cancels what the position controller's commands cause "
            "(host/correct/coupling.py); what the flight controller's answer to its own gyro "
            "noise causes no correction through the attitude reference can see, so in a "
            "scenario whose moves exert no yaw torque the methods stay close to none in yaw."
        )
    return text + "\n"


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
        _floor_text(floor_finding(c.methods)),
        "Against the thesis's published results (its Gazebo simulation, section 8.3.2; why "
        "the figures differ: [identification.md](identification.md#thesis-section-83-eq-55-"
        "fig-19), \"Against the thesis's -40 %\"):\n",
        thesis_table(c.methods),
        "",
    ]
    for name, per in c.scenarios.items():
        out += [f"Scenario `{name}`:\n", markdown_summary(per), ""]
        caption = f"{name}: error over time per method (first seed)"
        out.append(figure(inputs.figures, f"compare_{name}", caption))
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


def _pickup_cells(r: PickupRow) -> list[str]:
    settle = f"{r.settle_z_s:.1f} s" if r.runs > r.unsettled_runs else "-"
    if r.unsettled_runs:
        settle += f" ({r.unsettled_runs} run(s) not settled within {r.time_left_s:.0f} s)"
    return [r.label, str(r.runs), cm(r.peak_z_m), settle, f"{r.final_mass_kg:.3f} kg"]


def _mass_text(v: MassVerdict | None) -> str:
    """Say what the mass update did, from the final mass parameters and settling times."""
    if v is None:
        return ""
    if not v.changed:
        return (
            f"The mass update left the parameter at {v.updated_mass_kg:.3f} kg (the true mass "
            f"after the pick-up is {v.true_mass_kg:.3f} kg): the daemon was not told of the "
            "pick-up (its configured payload is the take-off one), and the firmware's wrench, "
            "computed from its configured masses, does not contain the new payload either, so "
            "the static-force estimate cannot see it. The thesis's fix, a right mass constant, "
            "needs the payload told to the daemon (or the firmware) at the pick-up.\n"
        )
    return (
        f"With the update the parameter reached {v.updated_mass_kg:.3f} kg (true "
        f"{v.true_mass_kg:.3f} kg) and the altitude settled in {v.updated_settle_z_s:.1f} s "
        f"instead of {v.not_updated_settle_z_s:.1f} s.\n"
    )


def pickup_section(inputs: ReportInputs) -> str:
    """Section 3: altitude settling after a pick-up (fig. 22 analogue)."""
    f = pickup_finding(inputs.pickup, inputs.pickup_final_mass_kg)
    what = (
        f"a {f.payload_kg:g} kg payload picked up at t = {f.pickup_t_s:g} s"
        if f.payload_kg is not None
        else "a payload pick-up"
    )
    out = [
        "## 3. Altitude settling after a payload pick-up (thesis fig. 22 analogue)\n",
        f"Scenario `{f.scenario_name or '?'}`: {what}, the arm still. Without the "
        "mass update the altitude controller keeps the take-off mass and its integrator alone "
        "must make up the new weight; with it, the daemon raises the mass parameter. The thesis "
        "reports settling 'in order of tens seconds' with the wrong mass constant (section 7, "
        f"8.4). Settling: |z - z_ref| stays below {SETTLE_Z_M * 100:g} cm.\n",
    ]
    if not f.rows:
        why = "; ".join(
            f"{k}: {v}"
            for k, v in inputs.unavailable.items()
            if k in (NOT_UPDATED_LABEL, UPDATED_LABEL)
        )
        out.append(f"Not run here: {why or 'no pick-up run finished'}.\n")
        return "\n".join(out) + "\n"
    out.append(
        markdown_table(
            ("variant", "runs", "peak altitude error", "altitude settling", "final mass parameter"),
            [_pickup_cells(r) for r in f.rows],
        )
    )
    out.append("")
    out.append(_mass_text(f.verdict))
    out.append(
        figure(
            inputs.figures,
            "pickup_altitude",
            "Altitude error and mass parameter after the pick-up (first seed)",
        )
    )
    return "\n".join(out) + "\n"


def limits_section(inputs: ReportInputs) -> str:
    """Section 4: the sweeps (rendered by :mod:`report_limits`)."""
    return render_limits(inputs.compare.methods, inputs.sweeps, inputs.gyro, inputs.figures)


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
    plan = SplitPlan()
    out.append(
        f"Model `{m.path.name}` ({m.source}) from random-excitation flights of "
        f"`configs/{IDENT_SCENARIO.name}` on seeds disjoint from the evaluation seeds (logs "
        f"{logs}). Savitzky-Golay window {sg.get('window', '-')} samples, order "
        f"{sg.get('order', '-')} ({sg.get('chosen_by', '-')}). Held-out data: the logs are cut "
        f"into {plan.chunk_s:g} s chunks dealt {'-'.join(plan.pattern)}; the fit % below is on "
        f"the test chunks (fit {split.get('fit', '-')}, select {split.get('select', '-')}, test "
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
            f"found 1/6.35, the small-angle physics gives 1/g = 1/{G_MPS2:g}).\n"
        )
    out.append(
        "The thesis form for x and y is eq. 42 with shared parameters, for yaw eq. 46. "
        "The thesis shows its fits only as figures (figs. 12-14), so no number to compare.\n"
    )
    for axis in ("x", "y", "z", "yaw"):
        if f"ident_{axis}" in inputs.figures:
            out.append(
                figure(inputs.figures, f"ident_{axis}", f"Identification, {axis} axis, test data")
            )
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
    cache = f"{DEFAULT_CACHE_DIR.parent.name}/{DEFAULT_CACHE_DIR.name}/"
    return (
        "## Reproduce\n\n"
        f"```\n{inputs.command}\n```\n\n"
        f"Runs are cached in `{cache}` under a hash of the scenario, method, seed, "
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
