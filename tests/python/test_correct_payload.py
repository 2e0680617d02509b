"""Payload changes on the host: the gate re-baselines, the weight enters at the event (pure)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uavarm.host.correct.attitude_loop import AttitudeLoop, TorqueFeedforward
from uavarm.host.correct.config import CorrectionConfig
from uavarm.host.correct.frames import G_MPS2
from uavarm.host.correct.gate import PreviewCheck
from uavarm.host.correct.mass import MassUpdater, payload_thrust_wanted
from uavarm.host.cycle import (
    PayloadInfo,
    Snapshot,
    UavStateEstimate,
    WrenchPayload,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.daemon.telemetry import payload_info
from uavarm.protocol import messages as m

G = G_MPS2
STEP_US = 10_000
PICK_US = 2_000_000
EMPTY = np.array([0.0, 0.0, -1.8, 0.05, -0.05, 0.0])
LOADED = EMPTY + np.array([0.0, 0.0, -0.4 * G, 0.39, -0.39, 0.0])  # 0.4 kg reached out


def _preview(received_us: int, rev: int, with_pick_up: bool) -> WrenchPreview:
    """A 32-sample preview from ``received_us``; the pick-up in it when it was announced."""
    t0 = received_us
    rows = [
        LOADED if with_pick_up and t0 + k * STEP_US >= PICK_US else EMPTY for k in range(32)
    ]
    return WrenchPreview(t0, STEP_US, np.array(rows), received_us, payload_rev=rev)


def _measured(t_us: int, rev: int, changes: int, events: int) -> WrenchSample:
    w = LOADED if t_us >= PICK_US else EMPTY
    kg = 0.4 if t_us >= PICK_US else 0.0
    payload = WrenchPayload(kg, rev, changes, events)
    return WrenchSample(t_us, (w[0], w[1], w[2]), (w[3], w[4], w[5]), payload=payload)


def _info(t_us: int, in_use_kg: float, pending_at_us: int | None, next_kg: float,
          events_applied: int = 0, changes: int = 1) -> PayloadInfo:
    return PayloadInfo(
        t_us=t_us, source=0, in_use_kg=in_use_kg, in_use_radius_m=0.0, configured_kg=in_use_kg,
        rev=2, changes=changes, events_applied=events_applied,
        last_change_us=None if events_applied == 0 else PICK_US, last_event_kind=0,
        events_pending=0 if pending_at_us is None else 1, next_event_us=pending_at_us,
        next_event_kg=next_kg, estimate_kg=in_use_kg, estimate_sigma_kg=0.3, estimate_state=1,
        estimate_confident=False, estimate_samples=0, estimate_restarts=0, hold_sin_theta2=0.57,
    )  # fmt: skip


def _run_check(announced: bool) -> tuple[PreviewCheck, float]:
    """Previews every 20 ms; the pick-up at 2 s; the worst force RMS the check saw."""
    check = PreviewCheck(lead_s=0.11, tau_s=0.5)
    worst = 0.0
    rev = 2 if announced else 1
    for t in range(1_000_000, 3_500_000, STEP_US):
        if t % 20_000 == 0:
            check.add(_preview(t, rev, with_pick_up=announced))
        after = t >= PICK_US
        measured = _measured(t, rev=2 if announced or after else 1, changes=1 + after,
                             events=int(after))
        info = _info(t, 0.4 if after else 0.0, None if after else PICK_US, 0.4, int(after),
                     1 + after)  # fmt: skip
        check.update(measured, info)
        worst = max(worst, check.force_rms_n)
    return check, worst


def test_gate_re_baselines_across_an_announced_pick_up() -> None:
    # The preview of the schedule holding the pick-up agrees with the wrench on either side:
    # only the samples within a preview step of the change are left out.
    check, worst = _run_check(announced=True)
    assert worst < 0.05
    assert 1 <= check.skipped_near_change <= 3


def test_gate_does_not_compare_a_preview_of_another_payload() -> None:
    # A change the previews did not hold (another revision): those previews are skipped, not
    # counted against the wrench, until previews of the new schedule come (none here).
    check = PreviewCheck(lead_s=0.11, tau_s=0.5)
    check.add(_preview(1_000_000, 1, with_pick_up=False))
    assert check.update(_measured(1_200_000, rev=1, changes=1, events=0))
    assert not check.update(_measured(2_200_000, rev=3, changes=2, events=0))
    assert check.force_rms_n < 0.01
    # The same samples compared against a preview that did not know: 3.9 N off.
    blind = PreviewCheck(lead_s=0.11, tau_s=0.5)
    for t in range(1_800_000, 2_700_000, STEP_US):
        blind.add(_preview(t, 1, with_pick_up=False))
        blind.update(WrenchSample(t, tuple(LOADED[:3]), tuple(LOADED[3:])))  # type: ignore[arg-type]
    assert blind.force_rms_n > 0.8  # what tripped the gate before (issue 18)


def _snap(now_us: int, info: PayloadInfo | None, fz_n: float = -1.8) -> Snapshot:
    state = UavStateEstimate(now_us, pos_w_m=(0.0, 0.0, 2.0))
    measured = WrenchSample(now_us, (0.0, 0.0, fz_n), (0.0, 0.0, 0.0))
    return Snapshot(now_us, measured=measured, state=state, state_rx_us=now_us, payload=info)


def _config(autopilot: str) -> CorrectionConfig:
    return CorrectionConfig(
        uav_mass_kg=2.6, arm_mass_kg=0.185, payload_kg=0.0, autopilot=autopilot,
        motor_time_constant_s=0.03, latency_s=0.02,
    )  # fmt: skip


@pytest.mark.parametrize("autopilot", ["px4", "generic"])
def test_mass_steps_at_an_announced_pick_up_and_px4_gets_the_weight_as_thrust(
    autopilot: str,
) -> None:
    c = _config(autopilot)
    mu = MassUpdater(c)
    lead_us = 50_000  # motor 30 ms + latency 20 ms
    out = {}
    for t in range(0, 4_000_000, STEP_US):
        picked = t >= PICK_US + 100_000  # the PAYLOAD frame after the event (10 Hz)
        info = _info(t - t % 100_000, 0.4 if picked else 0.0, None if picked else PICK_US, 0.4,
                     int(picked), 1 + int(picked))  # fmt: skip
        fz = -1.8 - (0.4 * G if t >= PICK_US else 0.0)
        out[t] = mu.update(_snap(t, info, fz))
    before, at = out[PICK_US - lead_us - STEP_US], out[PICK_US - lead_us]
    assert before.mass_kg == pytest.approx(2.785)
    assert at.mass_kg == pytest.approx(3.185)  # at once, no ramp
    assert at.source == "config"
    assert out[3_990_000].mass_kg == pytest.approx(3.185, abs=0.02)
    expect_n = 0.4 * G if autopilot == "px4" else 0.0
    assert before.thrust_n == 0.0
    assert at.thrust_n == pytest.approx(expect_n)
    assert out[3_990_000].thrust_n == pytest.approx(expect_n)  # held while the payload is
    assert at.events_kg == pytest.approx(0.4)
    assert payload_thrust_wanted(c) == (autopilot == "px4")


def test_an_unannounced_change_is_knowledge_not_weight() -> None:
    # The firmware adopted its estimate (0.35 kg where it was told 0): the mass parameter
    # follows along the ramp, no thrust is added (the vehicle carried it all along).
    mu = MassUpdater(_config("px4"))
    last = None
    for t in range(0, 3_000_000, STEP_US):
        kg = 0.35 if t >= 1_000_000 else 0.0
        last = mu.update(_snap(t, _info(t, kg, None, 0.0, 0, 1 + int(kg > 0)), -1.8 - kg * G))
    assert last is not None
    assert last.thrust_n == 0.0
    assert last.mass_kg == pytest.approx(2.785 + 0.35, abs=0.02)


def test_a_pick_up_seen_only_after_it_happened_is_applied_at_once() -> None:
    mu = MassUpdater(_config("px4"))
    mu.update(_snap(0, _info(0, 0.0, None, 0.0)))
    late = mu.update(_snap(PICK_US + 30_000, _info(PICK_US + 20_000, 0.3, None, 0.0, 1, 2)))
    assert late.thrust_n == pytest.approx(0.3 * G)
    assert late.mass_kg == pytest.approx(2.785 + 0.3)


def test_a_cancelled_event_adds_nothing() -> None:
    mu = MassUpdater(_config("px4"))
    mu.update(_snap(0, _info(0, 0.0, PICK_US, 0.4)))
    last = mu.update(_snap(1_000_000, _info(1_000_000, 0.0, None, 0.0)))
    last = mu.update(_snap(PICK_US + 100_000, _info(PICK_US, 0.0, None, 0.0)))
    assert last.thrust_n == 0.0
    assert last.mass_kg == pytest.approx(2.785)


def test_payload_frame_times_are_mapped_to_the_host_clock_across_the_wrap() -> None:
    msg = m.Payload(
        t_us=0xFFFF_FF00, source=m.PayloadSource.ESTIMATED, in_use_kg=0.1, configured_kg=0.1,
        events_pending=1, next_event_us=0x0000_0100, next_event_kg=0.4, last_change_us=0,
        estimate_kg=0.12, estimate_sigma_kg=0.01, estimate_state=m.PayloadEstimateState.UPDATING,
        estimate_confident=1,
    )  # fmt: skip
    info = payload_info(msg, 5_000_000.0)
    assert info.next_event_us == 5_000_000 + 0x200
    assert info.last_change_us is None
    assert info.estimate_confident and info.estimate_state == int(m.PayloadEstimateState.UPDATING)


def test_torque_feedforward_counts_a_corrected_torque_as_partly_held() -> None:
    loop = AttitudeLoop.generic((0.09, 0.09, 0.25), 25.0, 2.0, 1.0, (0.05, 0.05, 0.1))
    ff = TorqueFeedforward(loop)
    ff.step(0, (0.2, 0.0, 0.0))  # long held
    ff.absorb((0.1, 0.0, 0.0), 0.5)
    f = 1.0 - math.exp(-loop.integral_gain_per_s[0] * 0.5)
    assert ff.held_nm[0] == pytest.approx(-0.2 - f * 0.1)
    ff.absorb((0.05, 0.0, 0.0), math.inf)
    assert ff.held_nm[0] == pytest.approx(-0.2 - f * 0.1 - 0.05)
    assert replace(CorrectionConfig(), payload_thrust="off").payload_thrust == "off"
    with pytest.raises(ValueError, match="payload_thrust"):
        CorrectionConfig(payload_thrust="sometimes")


def _hover_snap(now_us: int, thrust_n: float, source: int, moving: bool = False,
                confident: bool = False) -> Snapshot:
    from uavarm.host.cycle import AttitudeSetpoint, JointSample

    info = replace(_info(now_us, 0.0, None, 0.0), source=source, estimate_confident=confident)
    rate = (0.3, 0.0) if moving else (0.0, 0.0)
    joint = JointSample(now_us, now_us, (0.0, math.pi), rate, (0.0, 0.0), (0.0, math.pi), rate,
                        (0.0, 0.0), (0.0, 0.0))  # fmt: skip
    return Snapshot(
        now_us, state=UavStateEstimate(now_us), state_rx_us=now_us, joint=joint, payload=info,
        setpoint=AttitudeSetpoint(now_us, 0.0, 0.0, 0.0, thrust_n), setpoint_rx_us=now_us,
    )  # fmt: skip


def test_the_hover_thrust_corrects_a_payload_the_firmware_was_told_wrong() -> None:
    from uavarm.host.correct.payload import HoverPayload

    c = _config("px4")
    est = int(m.PayloadSource.ESTIMATED_WHEN_CONFIDENT)
    weight_n = (2.785 + 0.5) * G  # the vehicle carries 0.5 kg; the firmware was told 0
    hp = HoverPayload(c)
    sent: list[m.PayloadEvent] = []
    for t in range(0, 3_000_000, STEP_US):
        hp.update(_hover_snap(t, weight_n, est), 0.0)
        sent += hp.take_commands()
    assert len(sent) == 1  # one window of still hover, then it waits for the change
    cmd = sent[0]
    assert cmd.kind == m.PayloadEventKind.CORRECT and cmd.timing == m.PayloadTiming.AFTER_DELAY
    assert cmd.mass_kg == pytest.approx(0.5, abs=1e-3)
    assert hp.estimate_kg == pytest.approx(0.5, abs=1e-3)
    # Not while the payload told is the one to use, the arm moves, or the firmware's own
    # estimate is confident; and the thrust addition counts as thrust.
    for kwargs in ({"source": int(m.PayloadSource.CONFIGURED)}, {"source": est, "moving": True},
                   {"source": est, "confident": True}):  # fmt: skip
        quiet = HoverPayload(c)
        for t in range(0, 3_000_000, STEP_US):
            quiet.update(_hover_snap(t, weight_n, **kwargs), 0.0)  # type: ignore[arg-type]
            assert quiet.take_commands() == []
    fed = HoverPayload(c)
    for t in range(0, 1_200_000, STEP_US):
        fed.update(_hover_snap(t, weight_n - 0.5 * G, est), 0.5 * G)
    assert fed.estimate_kg == pytest.approx(0.5, abs=1e-3)
    assert not HoverPayload(replace(c, uav_mass_kg=math.nan)).enabled
