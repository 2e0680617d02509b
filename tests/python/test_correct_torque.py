"""Torque feed-forward through the attitude loop: sign, fade, lead, clamp, gap, and the gate."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from uavarm.host.correct import CorrectionConfig, make_corrector
from uavarm.host.correct.attitude_loop import AttitudeLoop, OffsetTorque, TorqueFeedforward
from uavarm.host.correct.base import Corrector
from uavarm.host.correct.feedforward import FeedforwardCorrector
from uavarm.host.correct.frames import euler_additions_for_body_offset
from uavarm.host.correct.gate import RunningRms
from uavarm.host.cycle import (
    Correction,
    CorrectionStatus,
    Snapshot,
    UavStateEstimate,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.ident.arrays import FloatArray
from uavarm.sim.control.attitude import AttitudeController
from uavarm.sim.control.types import AttitudeCommand
from uavarm.sim.scenario.params import ControllerParams

STEP_US = 10_000
FZ = -6.0
J = (0.03, 0.03, 0.055)
CFG = CorrectionConfig(
    uav_mass_kg=2.0,
    residual_switch=False,
    mass_source="config",
    uav_jxx_kgm2=J[0],
    uav_jyy_kgm2=J[1],
    uav_jzz_kgm2=J[2],
)
T_STEP_US = 1_000_000


def stepped(corr: Corrector, snap: Snapshot, state: UavStateEstimate) -> Correction:
    """Step ``corr`` on ``snap`` with the flight stack's ``state`` in it."""
    return corr.step(replace(snap, state=state))


def gain(axis: int, cfg: CorrectionConfig = CFG) -> float:
    """Torque per radian of offset of the configured loop (J bw / tau)."""
    tau = cfg.yaw_tau_s if axis == 2 else cfg.attitude_tau_s
    return J[axis] * cfg.rate_bandwidth_rad_s / tau


def torque_step(
    torque_nm: tuple[float, float, float], preview: bool = True
) -> Callable[[int], Snapshot]:
    """The arm's torque steps to ``torque_nm`` at 1 s; the preview knows it 320 ms ahead."""

    def snap(t: int) -> Snapshot:
        on = t >= T_STEP_US
        m = torque_nm if on else (0.0, 0.0, 0.0)
        w = np.tile([0.0, 0.0, FZ, 0.0, 0.0, 0.0], (33, 1))
        times = t + STEP_US * np.arange(33)
        w[times >= T_STEP_US, 3:] = torque_nm
        p = WrenchPreview(t, STEP_US, w, t) if preview else None
        return Snapshot(t, WrenchSample(t, (0.0, 0.0, FZ), m), p)

    return snap


def run(
    cfg: CorrectionConfig, cycles: int, snap: Callable[[int], Snapshot]
) -> list[Correction]:
    corr = make_corrector("feedforward", cfg)
    return [stepped(corr, snap(k * STEP_US), UavStateEstimate(k * STEP_US)) for k in range(cycles)]


def test_a_torque_is_met_by_the_opposite_offset_on_each_axis() -> None:
    cfg = replace(CFG, tilt_rate_rad_s=100.0, yaw_rate_rad_s=100.0, torque_lead_s=0.0)
    k0 = T_STEP_US // STEP_US
    for axis, name in enumerate(("roll_rad", "pitch_rad", "yaw_rad")):
        m = [0.0, 0.0, 0.0]
        m[axis] = 0.1
        out = run(cfg, k0 + 2, torque_step((m[0], m[1], m[2])))
        assert getattr(out[k0 - 1], name) == 0.0  # a torque held since the start needs nothing
        # At the step the integrator holds none of it; one cycle later k_i dt of it.
        assert getattr(out[k0], name) == pytest.approx(-0.1 / gain(axis), rel=1e-9)
        decay = 1.0 - cfg.rate_integral_gain * STEP_US * 1e-6
        assert getattr(out[k0 + 1], name) == pytest.approx(-0.1 / gain(axis) * decay, rel=1e-9)
        others = [getattr(out[k0], n) for n in ("roll_rad", "pitch_rad", "yaw_rad") if n != name]
        assert max(abs(v) for v in others) < 1e-12


def test_the_offset_fades_as_the_modelled_integrator_takes_over() -> None:
    out = run(CFG, 400, torque_step((0.0, 0.2, 0.0)))
    pitch = np.array([o.pitch_rad for o in out])
    k0 = T_STEP_US // STEP_US
    peak = pitch[k0 : k0 + 5].min()
    assert peak == pytest.approx(-0.2 / gain(1), rel=0.06)
    # The integrator's arm part follows -M with the time constant 1 / k_i.
    k_tau = k0 + round(1.0 / CFG.rate_integral_gain / (STEP_US * 1e-6))
    assert pitch[k_tau] / peak == pytest.approx(math.exp(-1.0), abs=0.03)
    assert abs(pitch[-1]) < 0.01 * abs(peak)


def test_the_offset_leads_the_torque_through_the_preview() -> None:
    cfg = replace(CFG, torque_lead_s=0.05)
    out = run(cfg, 120, torque_step((0.0, 0.2, 0.0)))
    lead_k = round(0.05 / (STEP_US * 1e-6))
    k0 = T_STEP_US // STEP_US
    assert all(o.pitch_rad == 0.0 for o in out[: k0 - lead_k])
    assert out[k0 - lead_k].pitch_rad < 0.0  # ahead of the torque, by the lead
    # Without a preview: the measured torque, no lead.
    late = run(cfg, 120, torque_step((0.0, 0.2, 0.0), preview=False))
    assert all(o.pitch_rad == 0.0 for o in late[:k0])
    assert late[k0].pitch_rad < 0.0 and "no lead" in late[k0].reason


def test_more_torque_than_the_integrator_can_hold_leaves_a_standing_offset() -> None:
    lim = CFG.rate_integral_limit_nm
    out = run(CFG, 800, torque_step((0.0, lim + 0.02, 0.0)))
    assert out[-1].pitch_rad == pytest.approx(-0.02 / gain(1), rel=1e-3)


def test_the_tilt_clamp_still_holds() -> None:
    out = run(CFG, 200, torque_step((0.0, 0.9, 0.0)))  # 0.9 N m / 8.3 N m/rad: 6 degrees
    tilt = [math.hypot(o.roll_rad, o.pitch_rad) for o in out]
    assert max(tilt) == pytest.approx(math.radians(5.0))


def test_after_a_gap_the_integrator_starts_over() -> None:
    # The link is down while the torque steps: the real loop absorbs it meanwhile.
    def snap(t: int) -> Snapshot:
        s = torque_step((0.0, 0.2, 0.0), preview=False)(t)
        if 900_000 <= t < 1_500_000 and s.measured is not None:
            old = WrenchSample(890_000, (0.0, 0.0, FZ), (0.0, 0.0, 0.0))
            return Snapshot(t, old)
        return s

    out = run(CFG, 200, snap)
    assert out[120].status is CorrectionStatus.STALE
    assert out[150].status is CorrectionStatus.ACTIVE
    assert max(abs(o.pitch_rad) for o in out[150:]) < 1e-9


def test_no_inertia_configured_no_torque_feedforward() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False)
    out = run(cfg, 120, torque_step((0.0, 0.2, 0.0)))
    assert all(o.pitch_rad == 0.0 for o in out)
    assert "torque not fed forward" in out[-1].reason
    off = replace(CFG, torque_feedforward=False)
    assert all(o.pitch_rad == 0.0 for o in run(off, 120, torque_step((0.0, 0.2, 0.0))))


def test_the_modelled_integrator_is_the_loops_own() -> None:
    # The simulator's attitude controller on a rigid pitch axis with the arm's torque: the
    # feed-forward's offsets keep the attitude still where the plain loop tilts.
    p = ControllerParams()
    loop = AttitudeLoop.generic(
        (p.attitude_time_constant_s, p.attitude_time_constant_s, p.yaw_time_constant_s),
        p.rate_bandwidth_rad_s,
        p.rate_integral_gain,
        p.rate_integral_limit_nm,
        J,
    )

    def fly(feedforward: bool) -> float:
        ctrl = AttitudeController(p, J, (5.0, 5.0, 5.0))
        ff = TorqueFeedforward(loop)
        theta = omega = 0.0
        offset = 0.0
        worst = 0.0
        dt = 1.0 / p.attitude_rate_hz
        for k in range(int(3.0 / dt)):
            t_us = round(k * dt * 1e6)
            m = 0.3 if t_us >= T_STEP_US else 0.0
            if feedforward and t_us % STEP_US == 0:  # the daemon's cycle, held in between
                offset = ff.step(t_us, (0.0, m, 0.0)).offset_rad[1]
            cmd = AttitudeCommand(0.0, offset, 0.0, 20.0)
            u = ctrl.update(dt, cmd, (0.0, theta, 0.0), (0.0, omega, 0.0))[1]
            omega += (u + m) / J[1] * dt
            theta += omega * dt
            worst = max(worst, abs(theta))
        return worst

    plain, compensated = fly(False), fly(True)
    assert plain > math.radians(1.0)
    assert compensated < 0.05 * plain


def test_torque_offsets_turn_the_setpoint_in_the_body_frame() -> None:
    # The flight controller's SO(3) error must be exactly the body offset the feed-forward
    # asks for, with the UAV holding its (tilted) setpoint. Adding the offsets to the Euler
    # angles leaks about o_x * o_y / 2 into yaw: with 2 deg roll and pitch offsets that is a
    # 0.6 mrad yaw error, which the yaw loop turned into a real yaw drift of the same size.
    p = ControllerParams()
    taus = (p.attitude_time_constant_s, p.attitude_time_constant_s, p.yaw_time_constant_s)

    Angles = tuple[float, float, float]

    def rate_error_rad(hold: Angles, add: Angles) -> FloatArray:
        ctrl = AttitudeController(p, J, (5.0, 5.0, 5.0))
        cmd = AttitudeCommand(hold[0] + add[0], hold[1] + add[1], hold[2] + add[2], 20.0)
        ctrl.update(0.004, cmd, hold, (0.0, 0.0, 0.0))
        # rate command = -e_R / tau: back to the angle error the loop acts on
        return np.array([ctrl.rate_cmd_b[i] * taus[i] for i in range(3)])

    for roll, pitch, yaw in ((0.0, 0.0, 0.0), (0.05, -0.03, 1.0), (-0.2, 0.15, -2.5)):
        for o in ((0.035, -0.035, 0.0), (0.035, 0.035, 0.002), (-0.01, 0.03, -0.004)):
            add = euler_additions_for_body_offset(roll, pitch, o)
            got = rate_error_rad((roll, pitch, yaw), add)
            n = math.sqrt(sum(v * v for v in o))
            want = np.array(o) * math.sin(n) / n
            assert np.allclose(got, want, rtol=0.0, atol=1e-12)
            naive = rate_error_rad((roll, pitch, yaw), o)
            assert abs(naive[2] - o[2]) > 0.3 * abs(o[0] * o[1])
    # Level and small, the additions are the offsets themselves (first order).
    add = euler_additions_for_body_offset(0.0, 0.0, (1e-4, -2e-4, 3e-4))
    assert np.allclose(add, (1e-4, -2e-4, 3e-4), rtol=1e-3)


def test_running_rms_starts_from_zero() -> None:
    # One odd sample does not trip a bound; a lasting error does, quickly.
    rms = RunningRms(0.5)
    rms.update(0.0, 0.0)
    assert rms.update(0.01, 2.0) < 0.3
    for k in range(2, 12):
        value = rms.update(k * 0.01, 2.0)
    assert value > 0.8


def test_the_residual_check_counts_torque_offsets_as_torque() -> None:
    # The model predicts the UAV's motion from the arm's wrench. The torque offsets add the
    # loop's torque (J bw / tau)(d + k_i ∫d) against the arm's, so with the UAV kept still the
    # model must see (nearly) no net torque change, not a tilt's thrust or the bare torque.
    from uavarm.host.ident.synthetic import truth_model

    cfg = replace(CFG, residual_switch=True)
    corr = make_corrector("feedforward", cfg, truth_model())
    worst = 0.0
    out = []
    for k in range(300):
        snap = torque_step((0.0, 0.6, 0.0))(k * STEP_US)
        out.append(stepped(corr, snap, UavStateEstimate(k * STEP_US)))
        assert corr.tracker is not None
        worst = max(worst, corr.tracker.ratios.get("model x", 0.0))
    assert min(o.pitch_rad for o in out) < -0.03  # a big offset was sent ...
    assert all(o.status is CorrectionStatus.ACTIVE for o in out[2:])  # ... and trusted
    assert worst < 0.2  # the bare torque alone takes the ratio to about 1


def test_offset_torque_is_the_loops_pi_response() -> None:
    loop = AttitudeLoop.generic((0.1, 0.1, 0.2), 20.0, 2.0, 10.0, (0.02, 0.02, 0.04))
    ot = OffsetTorque(loop)
    g = loop.torque_per_rad(1)
    assert ot.step((0.0, 0.01, 0.0), 0.01) == pytest.approx((0.0, g * 0.01, 0.0))
    for _ in range(99):
        last = ot.step((0.0, 0.01, 0.0), 0.01)
    # After 1 s: the proportional part plus k_i * g * d * 1 s from the integral.
    assert last[1] == pytest.approx(g * 0.01 + 2.0 * g * 0.01 * 0.99, rel=1e-9)


def test_plan_history_reads_the_past_from_older_previews() -> None:
    from uavarm.host.correct.plan import PlanHistory

    def preview(t0: int) -> WrenchPreview:
        w = np.zeros((33, 6))
        w[:, 0] = (t0 + STEP_US * np.arange(33)) * 1e-6  # fx = the sample's time in s
        return WrenchPreview(t0, STEP_US, w, t0)

    plans = PlanHistory()
    assert plans.at(0) is None
    for k in range(10):
        plans.add(preview(k * STEP_US))
    newest_t0 = 9 * STEP_US
    assert float(plans.at(newest_t0 + 50_000)[0]) == pytest.approx(0.14)  # the newest
    assert float(plans.at(newest_t0 - 45_000)[0]) == pytest.approx(0.045)  # an older one
    assert float(plans.at(10_000_000)[0]) == pytest.approx(0.41)  # held past the end
    assert plans.at(-1) is None  # before every preview kept


def test_the_arm_lag_reads_the_plan_that_much_earlier() -> None:
    cfg = replace(CFG, torque_lead_s=0.0, arm_lag_s=0.05)
    out = run(cfg, 120, torque_step((0.0, 0.2, 0.0)))
    k0 = T_STEP_US // STEP_US
    assert all(o.pitch_rad == 0.0 for o in out[: k0 + 5])
    assert out[k0 + 5].pitch_rad < 0.0  # the torque is met 50 ms after the plan's step


def test_a_standing_plan_offset_is_learnt_a_sudden_one_is_not() -> None:
    # The servos sag under the arm's weight: the measured torque sits off the plan (within
    # the bound) and moves add transients. That must not switch off.
    cfg = replace(CFG, residual_switch=True, residual_recover_s=0.5)
    bound = cfg.preview_torque_bound_nm
    fault = {"nm": 0.0}

    def snap(t: int) -> Snapshot:
        plan = flat_torque_preview((t // 100_000) * 100_000)
        wiggle = 0.8 * bound * math.sin(2.0 * math.pi * t * 1e-6)
        m = (0.6 * bound, -0.6 * bound + wiggle + fault["nm"], 0.0)
        return Snapshot(t, WrenchSample(t, (0.0, 0.0, FZ), m), plan)

    corr = make_corrector("feedforward", cfg)
    out = [stepped(corr, snap(k * STEP_US), UavStateEstimate(k * STEP_US)) for k in range(800)]
    assert all(o.status is CorrectionStatus.ACTIVE for o in out[1:])
    raw = bound * math.sqrt(0.6**2 + 0.6**2 + 0.8**2 / 2)  # what an unlearnt offset scores
    assert raw > bound
    fault["nm"] = 4.0 * bound  # now the arm hits something: far off the plan, and it stays
    more = [
        stepped(corr, snap(k * STEP_US), UavStateEstimate(k * STEP_US)) for k in range(800, 1100)
    ]
    off = [o for o in more if o.status is CorrectionStatus.OFF_RESIDUAL]
    assert off and "preview torque" in off[0].reason
    assert more[-1].status is CorrectionStatus.OFF_RESIDUAL  # not learnt away


def flat_torque_preview(t_us: int) -> WrenchPreview:
    """A preview planning no torque (the arm held still)."""
    return WrenchPreview(t_us, STEP_US, np.tile([0.0, 0.0, FZ, 0.0, 0.0, 0.0], (33, 1)), t_us)


def test_the_plan_is_anchored_on_the_measured_wrench() -> None:
    # The plan says 0.2 N m; the servos sag and the arm really exerts 0.25 N m: the torque
    # feed-forward meets what the arm exerts (plan + measured-minus-planned offset).
    def snap(t: int) -> Snapshot:
        s = torque_step((0.0, 0.2, 0.0))(t)
        m = (0.0, 0.25 if t >= T_STEP_US else 0.0, 0.0)
        return Snapshot(t, WrenchSample(t, (0.0, 0.0, FZ), m), s.preview)

    for tau, held in ((0.1, -0.25), (None, -0.2)):
        corr = make_corrector("feedforward", replace(CFG, anchor_tau_s=tau))
        for k in range(600):
            stepped(corr, snap(k * STEP_US), UavStateEstimate(k * STEP_US))
        assert isinstance(corr, FeedforwardCorrector) and corr.torque_ff is not None
        assert corr.torque_ff.held_nm[1] == pytest.approx(held, abs=2e-3)


def test_the_yaw_torque_of_a_sweep_counts_the_uavs_recoil() -> None:
    # The simulator's own multibody arm (sim/armdyn) on a level UAV body that the arm's force
    # accelerates (the thrust has no x/y part): a joint-1 sweep's true yaw torque is the level
    # model's plus yaw_torque_of_effective_gravity, not the level model's alone.
    from uavarm.config import ArmParams
    from uavarm.host.arm.dynamics import JointState, arm_wrench
    from uavarm.host.correct.frames import G_MPS2, yaw_torque_of_effective_gravity
    from uavarm.sim.physics.armdyn import ArmModel, arm_masses
    from uavarm.sim.physics.rotation import rot_zyx

    arm = ArmParams(m3_kg=0.5)
    uav_kg = 2.6
    sim_arm = ArmModel(arm_masses(arm))
    cases = ((0.3, math.radians(140.0), 1.2, 3.0), (-1.0, 2.6, 0.0, -2.0))
    for theta1, theta2, rate, accel in cases:
        acc_w = (0.0, 0.0, 0.0)
        for _ in range(50):  # the UAV's acceleration and the arm's force, consistent
            loads = sim_arm.loads(
                rot_zyx(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (theta1, theta2, rate, 0.0),
                acc_w, (0.0, 0.0, 0.0), accel, 0.0, G_MPS2,
            )
            acc_w = (-loads.f_b[0] / uav_kg, -loads.f_b[1] / uav_kg, 0.0)
        true_mz = -loads.n_b[2]
        level = arm_wrench(arm, JointState((theta1, theta2), (rate, 0.0), (accel, 0.0)))
        f = (float(level.force_b_n[0]), float(level.force_b_n[1]), float(level.force_b_n[2]))
        t = (float(level.torque_b_nm[0]), float(level.torque_b_nm[1]), float(level.torque_b_nm[2]))
        total_kg = uav_kg + level.mass_kg
        corrected = t[2] + yaw_torque_of_effective_gravity(f, t, total_kg)
        assert abs(t[2] - true_mz) > 0.1 * abs(true_mz)  # the level model alone: >10 % off
        assert corrected == pytest.approx(true_mz, rel=0.02)
    assert yaw_torque_of_effective_gravity((1.0, 1.0, 0.0), (1.0, 1.0, 0.0), math.nan) == 0.0
