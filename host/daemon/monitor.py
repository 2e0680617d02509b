"""What ``uavarm monitor`` shows, and how.

A view model (pure) built from a live link or from a growing flight log, and its rendering
with rich.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from uavarm.host.cycle import PayloadInfo
from uavarm.host.daemon.telemetry import TelemetryStore
from uavarm.host.link.session import Link, LinkEvent
from uavarm.host.link.stats import LinkStats
from uavarm.host.log.tail import LogTail
from uavarm.protocol.messages import FaultBit, Mode, PayloadEstimateState, PayloadSource

Pairs = tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class MonitorView:
    """One screenful, as text."""

    source: str
    link_state: str
    link: Pairs
    joints: tuple[tuple[str, ...], ...]  # joint, measured, planned [deg], rate [deg/s], load
    wrench: tuple[tuple[str, ...], ...]  # quantity, measured xyz, planned xyz
    correction: Pairs
    events: tuple[tuple[str, str, str], ...]  # time, kind, text
    telemetry_age_ms: float | None
    payload: Pairs = ()  # the firmware's payload, the next announced change, the estimate


def _f(value: float | str | None, fmt: str = "{:.2f}") -> str:
    if value is None or value == "":
        return "-"
    try:
        v = float(value)
    except ValueError:
        return str(value)
    return "-" if math.isnan(v) else fmt.format(v)


def _xyz(values: Sequence[float | str]) -> str:
    return " ".join(f"{_f(v):>7}" for v in values)


def _deg(rad: float | str) -> str:
    try:
        return _f(math.degrees(float(rad)))
    except ValueError:
        return "-"


def _link_pairs(s: LinkStats) -> Pairs:
    rtt = s.rtt
    rejects = ", ".join(f"{k} {v}" for k, v in s.rejects.items() if v) or "none"
    return (
        ("port", s.port or "-"),
        ("frames in / out", f"{s.frames_in} / {s.frames_out}"),
        ("rejected", f"{s.rejected} ({rejects}), resyncs {s.resyncs}"),
        ("commands", f"{s.commands}: acks {s.acks}, nacks {s.nacks}, retries {s.retries}"),
        ("reconnects / reboots", f"{s.reconnects} / {s.reboots}"),
        (
            "rtt p50 / p99",
            f"{_f(rtt.p50_us / 1000)} / {_f(rtt.p99_us / 1000)} ms" if rtt else "-",
        ),
        (
            "clock offset / drift",
            f"{_f(s.clock_offset_us, '{:.0f}')} us / {_f(s.clock_drift_ppm, '{:.1f}')} ppm",
        ),
        ("sync uncertainty", f"{_f(s.clock_uncertainty_us, '{:.0f}')} us"),
    )


def _enum_name(kind: type[PayloadSource] | type[PayloadEstimateState], value: float | str) -> str:
    try:
        return kind(int(float(value))).name.lower()
    except ValueError:
        return str(value)


def payload_pairs(
    in_use_kg: float | str,
    configured_kg: float | str,
    estimate: tuple[float | str, float | str, float | str, bool, float | str],
    next_event: tuple[float | None, float | str] | None,
    events_applied: int | str,
    source: str = "",
) -> Pairs:
    """Return the payload lines: in use, configured, the estimate, the next announced change.

    ``estimate`` is (kg, sigma kg, PayloadEstimateState number, confident, |sin theta2|);
    ``next_event`` (seconds from now, kg after it), None when none is pending.
    """
    kg, sigma, state, confident, sin2 = estimate
    used = f"{_f(in_use_kg, '{:.3f}')} kg" + (f" ({source})" if source else "")
    if next_event is None:
        nxt = "none pending"
    else:
        when = "-" if next_event[0] is None else f"{next_event[0]:+.2f} s"
        nxt = f"{_f(next_event[1], '{:.3f}')} kg at {when}"
    return (
        ("payload in use", used),
        ("configured (told)", f"{_f(configured_kg, '{:.3f}')} kg"),
        (
            "estimate",
            f"{_f(kg, '{:.3f}')} +- {_f(sigma, '{:.3f}')} kg, "
            f"{_enum_name(PayloadEstimateState, state)}"
            f"{', confident' if confident else ''}, |sin theta2| {_f(sin2)}",
        ),
        ("next change", nxt),
        ("events applied", str(events_applied)),
    )


def _payload_from_info(p: PayloadInfo, now_us: int) -> Pairs:
    nxt = (
        ((p.next_event_us - now_us) * 1e-6 if p.next_event_us is not None else None,
         p.next_event_kg)
        if p.events_pending
        else None
    )  # fmt: skip
    estimate = (
        p.estimate_kg, p.estimate_sigma_kg, p.estimate_state, p.estimate_confident,
        p.hold_sin_theta2,
    )  # fmt: skip
    return payload_pairs(
        p.in_use_kg, p.configured_kg, estimate, nxt, p.events_applied,
        _enum_name(PayloadSource, p.source),
    )  # fmt: skip


def _events(events: Iterable[tuple[str, str, str]], keep: int) -> tuple[tuple[str, str, str], ...]:
    return tuple(list(events)[-keep:])


def view_from_link(
    link: Link, store: TelemetryStore, events: Sequence[LinkEvent], now_us: int, keep: int = 6
) -> MonitorView:
    """Build the view from a link this process drives (no correction without a daemon)."""
    stats = link.stats(now_us)
    pairs = _link_pairs(stats)
    status = store.status
    if status is not None:
        faults = [b.name or "" for b in FaultBit if status.fault_latched & b.value]
        try:
            mode = Mode(status.mode).name
        except ValueError:
            mode = str(status.mode)
        pairs += (
            ("firmware mode", f"{mode}, torque {'on' if status.torque_on else 'off'}"),
            ("faults latched", ", ".join(faults) or "none"),
        )
    joints: list[tuple[str, ...]] = []
    if store.joint is not None:
        j = store.joint
        for k in range(2):
            joints.append(
                (
                    f"joint {k + 1}",
                    _deg(j.measured_angle_rad[k]),
                    _deg(j.planned_angle_rad[k]),
                    _deg(j.measured_rate_rad_s[k]),
                    _f(100.0 * j.servo_load[k], "{:.0f} %"),
                )
            )
    wrench: list[tuple[str, ...]] = []
    measured, planned = store.measured, store.planned
    if measured is not None and planned is not None:
        wrench = [
            ("force B [N]", _xyz(measured.force_b_n), _xyz(planned.force_b_n)),
            ("torque B [N m]", _xyz(measured.torque_b_nm), _xyz(planned.torque_b_nm)),
            ("r_c B [m]", _xyz(measured.com_b_m), _xyz(planned.com_b_m)),
        ]
    age = (now_us - measured.t_us) / 1000.0 if measured is not None else None
    return MonitorView(
        source=link.port_name or "(no port)",
        link_state=stats.state,
        link=pairs,
        joints=tuple(joints),
        wrench=tuple(wrench),
        correction=(("correction", "computed by the daemon: watch it with --log FLIGHT_DIR"),),
        events=_events(((f"{e.t_us / 1e6:.3f}", e.kind, e.text) for e in events), keep),
        telemetry_age_ms=age,
        payload=_payload_from_info(store.payload, now_us) if store.payload is not None else (),
    )


def _row(tail: LogTail, stream: str) -> Mapping[str, str]:
    return tail.latest(stream) or {}


def view_from_tail(
    tail: LogTail, events: Sequence[tuple[str, str, str]], now_us: int, keep: int = 6
) -> MonitorView:
    """Build the view from a running daemon's flight log (same host clock as ours)."""
    ln = _row(tail, "link")
    pairs: Pairs = (
        ("frames in / out", f"{ln.get('frames_in', '-')} / {ln.get('frames_out', '-')}"),
        ("rejected", ln.get("rejects", "-")),
        ("retries / nacks", f"{ln.get('retries', '-')} / {ln.get('nacks', '-')}"),
        ("reconnects", ln.get("reconnects", "-")),
        (
            "rtt p50 / p99",
            f"{_f(float(ln['rtt_p50_us']) / 1000) if ln else '-'} / "
            f"{_f(float(ln['rtt_p99_us']) / 1000) if ln else '-'} ms",
        ),
        ("clock drift", f"{_f(ln.get('clock_drift_ppm'), '{:.1f}')} ppm"),
    )
    j = _row(tail, "joint_state")
    joints = tuple(
        (
            f"joint {k}",
            _deg(j.get(f"angle_meas_rad_j{k}", "")),
            _deg(j.get(f"angle_plan_rad_j{k}", "")),
            _deg(j.get(f"rate_meas_radps_j{k}", "")),
            _f(100.0 * float(j[f"load_frac_j{k}"]), "{:.0f} %") if j else "-",
        )
        for k in (1, 2)
        if j
    )
    w = _row(tail, "wrench")

    def axes(prefix: str) -> str:
        return _xyz([w.get(f"{prefix}_{a}", "") for a in "xyz"])

    source = "measured" if w.get("source") == "1" else "planned"
    wrench = (
        (
            (f"force B [N] ({source})", axes("force_b_n"), ""),
            (f"torque B [N m] ({source})", axes("torque_b_nm"), ""),
            ("r_c B [m]", axes("com_b_m"), ""),
        )
        if w
        else ()
    )
    c = _row(tail, "correction")
    correction: Pairs = (
        (
            ("method / status", f"{c.get('method', '-')} / {c.get('status', '-')}"),
            (
                "roll pitch yaw [deg]",
                " ".join(_deg(c.get(k, "")) for k in ("roll_rad", "pitch_rad", "yaw_rad")),
            ),
            ("offset W [m]", _xyz([c.get(f"offset_w_m_{a}", "") for a in "xyz"])),
            ("mass [kg]", _f(c.get("mass_kg"))),
            ("thrust addition [N]", _f(c.get("thrust_n"))),
        )
        if c
        else (("correction", "none yet"),)
    )
    p = _row(tail, "payload")
    payload: Pairs = ()
    if p:
        pending = p.get("events_pending", "0") not in ("", "0")
        try:
            when: float | None = (float(p.get("next_event_t_us", "nan")) - now_us) * 1e-6
        except ValueError:
            when = None
        payload = payload_pairs(
            p.get("in_use_kg", ""), p.get("configured_kg", ""),
            (p.get("estimate_kg", ""), p.get("estimate_sigma_kg", ""),
             p.get("estimate_state", ""), p.get("estimate_confident") == "1",
             p.get("hold_sin_theta2", "")),
            (None if when is None or math.isnan(when) else when, p.get("next_event_kg", ""))
            if pending else None,
            p.get("events_applied", "-"),
        )  # fmt: skip
    age = (now_us - float(w["t_us"])) / 1000.0 if w else None
    return MonitorView(
        source=str(tail.directory),
        link_state=ln.get("state", "-") if ln else "-",
        link=pairs,
        joints=joints,
        wrench=wrench,
        correction=correction,
        events=_events(events, keep),
        telemetry_age_ms=age,
        payload=payload,
    )


def _pairs_table(title: str, pairs: Pairs) -> Table:
    t = Table(title=title, show_header=False, title_justify="left", expand=True)
    t.add_column(style="bold")
    t.add_column()
    for k, v in pairs:
        t.add_row(Text(k), Text(v))  # Text: never parsed as markup ("[m]" is a unit here)
    return t


def render(view: MonitorView) -> Panel:
    """Lay the view out as a rich panel."""
    age = "no telemetry" if view.telemetry_age_ms is None else f"{view.telemetry_age_ms:.0f} ms"
    state_style = "green" if view.link_state == "up" else "red"
    joints = Table(title="joints", title_justify="left", expand=True)
    for col in ("", "measured deg", "planned deg", "rate deg/s", "load"):
        joints.add_column(col, justify="right")
    for row in view.joints:
        joints.add_row(*map(Text, row))
    wrench = Table(title="wrench on the UAV", title_justify="left", expand=True)
    for col in ("", "measured x y z", "planned x y z"):
        wrench.add_column(col, justify="right")
    for row in view.wrench:
        wrench.add_row(*map(Text, row))
    events = Table(title="events", title_justify="left", expand=True, show_header=False)
    events.add_column(style="dim")
    events.add_column(style="bold")
    events.add_column()
    for row in view.events:
        events.add_row(*map(Text, row))
    body = Group(
        _pairs_table("link", view.link),
        joints,
        wrench,
        *((_pairs_table("payload", view.payload),) if view.payload else ()),
        _pairs_table("correction", view.correction),
        events,
    )
    title = Text.assemble(
        f"uavarm monitor: {view.source}  link ",
        (view.link_state, state_style),
        f"  telemetry age {age}",
    )
    return Panel(body, title=title, title_align="left")
