"""The correction methods: signs, lead through the preview, limits, staleness, switch-off."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from uavarm.host.correct import METHODS, CorrectionConfig, make_corrector, yaw_gain_from_model
from uavarm.host.correct.base import Corrector
from uavarm.host.cycle import (
    Correction,
    CorrectionStatus,
    JointSample,
    Snapshot,
    UavStateEstimate,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.ident.synthetic import truth_model

STEP_US = 10_000
FZ = -6.0  # the arm's weight on the UAV


def stepped(corr: Corrector, snap: Snapshot, state: UavStateEstimate) -> Correction:
    """Step ``corr`` on ``snap`` with the flight stack's ``state`` in it."""
    return corr.step(replace(snap, state=state))


def wrench(t_us: int, fx: float = 0.0, fy: float = 0.0, mz: float = 0.0) -> WrenchSample:
    return WrenchSample(t_us, (fx, fy, FZ), (0.0, 0.0, mz))


def flat_preview(t_us: int, fx: float = 0.0, fy: float = 0.0, mz: float = 0.0) -> WrenchPreview:
    w = np.tile([fx, fy, FZ, 0.0, 0.0, mz], (32, 1))
    return WrenchPreview(t_us, STEP_US, w, t_us)


def run(
    corr: Corrector,
    cycles: int,
    snapshot: Callable[[int], Snapshot],
    state: Callable[[int], UavStateEstimate] | None = None,
) -> list[Correction]:
    out = []
    for k in range(cycles):
        t = k * STEP_US
        out.append(stepped(corr, snapshot(t), state(t) if state else UavStateEstimate(t)))
    return out


CFG = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, mass_source="config")
MASS = 2.0 + 0.125 + 0.06 + 0.5  # UAV + default arm (m1 + m2) + default payload (m3)


def test_every_mode_builds_and_none_is_zero() -> None:
    model = truth_model()
    for mode in METHODS:
        assert make_corrector(mode, CFG, model).method == mode
    out = run(make_corrector("none", CFG), 50, lambda t: Snapshot(t, wrench(t, fx=2.0)))
    assert all(o.roll_rad == o.pitch_rad == o.yaw_rad == 0.0 for o in out)
    assert all(o.offset_w_m == (0.0, 0.0, 0.0) for o in out)
    assert all(o.status is CorrectionStatus.DISABLED for o in out)
    # No compensation at all: no mass parameter either, though one is configured.
    assert all(math.isnan(o.mass_kg) for o in out)
    lines = make_corrector("none", CFG).describe()
    assert any("publishes no mass parameter" in line for line in lines)


def test_mass_only_updates_the_mass_parameter_and_nothing_else() -> None:
    corr = make_corrector("mass_only", CFG)
    out = run(corr, 50, lambda t: Snapshot(t, wrench(t, fx=2.0)))
    assert all(o.roll_rad == o.pitch_rad == o.yaw_rad == 0.0 for o in out)
    assert all(o.offset_w_m == (0.0, 0.0, 0.0) for o in out)
    assert all(o.status is CorrectionStatus.DISABLED for o in out)
    assert out[-1].method == "mass_only" and "mass parameter only" in out[-1].reason
    assert out[-1].mass_kg == pytest.approx(MASS)
    assert corr.configured_masses_kg() == pytest.approx((2.0, MASS - 2.0 - 0.5, 0.5))


def test_factory_errors() -> None:
    with pytest.raises(ValueError, match="unknown correction method"):
        make_corrector("magic", CFG)
    with pytest.raises(ValueError, match="needs an identified model"):
        make_corrector("thesis", CFG)


def test_feedforward_cancels_a_plus_x_force_with_minus_x_thrust() -> None:
    corr = make_corrector("feedforward", CFG)
    out = run(corr, 100, lambda t: Snapshot(t, wrench(t, fx=1.0), flat_preview(t, fx=1.0)))
    last = out[-1]
    assert last.status is CorrectionStatus.ACTIVE
    assert last.pitch_rad == pytest.approx(math.atan2(-1.0, MASS * 9.80665), rel=1e-6)
    assert last.pitch_rad < 0.0 and abs(last.roll_rad) < 1e-12
    out = run(
        make_corrector("feedforward", CFG),
        100,
        lambda t: Snapshot(t, wrench(t, fy=1.0), flat_preview(t, fy=1.0)),
    )
    assert out[-1].roll_rad > 0.0


def test_feedforward_yaw_cancels_the_torque_through_the_yaw_model() -> None:
    model = truth_model()
    gain = yaw_gain_from_model(model)
    assert gain == pytest.approx(0.6 / -0.05)  # sum b / c_ang of the yaw model
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, yaw_gain_rad_per_nm=-0.2)
    out = run(
        make_corrector("feedforward", cfg, model),
        200,
        lambda t: Snapshot(t, wrench(t, mz=0.1), flat_preview(t, mz=0.1)),
    )
    assert out[-1].yaw_rad == pytest.approx(-0.02)  # a +z torque is met by a -yaw offset


def test_feedforward_leads_through_the_preview() -> None:
    # The arm will push +x from t = 1.0 s on; the preview knows, the measured wrench does not.
    step_us = 1_000_000
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, tilt_rate_rad_s=10.0)

    def snap(t: int) -> Snapshot:
        w = np.tile([0.0, 0.0, FZ, 0.0, 0.0, 0.0], (32, 1))
        times = t + STEP_US * np.arange(32)
        w[times >= step_us, 0] = 1.0
        return Snapshot(
            t, wrench(t, fx=1.0 if t >= step_us else 0.0), WrenchPreview(t, STEP_US, w, t)
        )

    out = run(make_corrector("feedforward", cfg), 120, snap)
    lead_us = round(cfg.lead_s * 1e6)
    k_start = (step_us - lead_us) // STEP_US
    assert all(o.pitch_rad == 0.0 for o in out[:k_start])
    assert out[k_start + 2].pitch_rad < 0.0  # already tilting before the force arrives
    assert (k_start + 2) * STEP_US < step_us


def test_no_preview_falls_back_to_the_measured_wrench() -> None:
    out = run(
        make_corrector("feedforward", CFG), 100, lambda t: Snapshot(t, wrench(t, fx=1.0))
    )
    assert out[-1].pitch_rad < 0.0
    assert "no preview" in out[-1].reason


def test_clamp_and_rate_limit() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False)
    out = run(
        make_corrector("feedforward", cfg),
        200,
        lambda t: Snapshot(t, wrench(t, fx=30.0, fy=30.0)),
    )
    tilt = [math.hypot(o.roll_rad, o.pitch_rad) for o in out]
    assert max(tilt) == pytest.approx(math.radians(5.0))
    steps = np.abs(np.diff([0.0] + [o.pitch_rad for o in out]))
    assert steps.max() <= cfg.tilt_rate_rad_s * 0.01 + 1e-12
    assert tilt[3] < math.radians(5.0)  # ramping, not jumping


def test_staleness_fades_then_zeroes_then_ramps_back() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, mass_source="config")
    corr = make_corrector("feedforward", cfg)
    age_us = {"now": 0}

    def snap(t: int) -> Snapshot:
        return Snapshot(t, wrench(t - age_us["now"], fx=1.0))

    run(corr, 50, snap)
    full = stepped(corr, snap(50 * STEP_US), UavStateEstimate(50 * STEP_US)).pitch_rad
    age_us["now"] = 40_000  # 40 ms old: halfway between 30 and 50 ms
    fading = stepped(corr, snap(51 * STEP_US), UavStateEstimate(51 * STEP_US))
    assert fading.status is CorrectionStatus.FADING
    assert fading.pitch_rad == pytest.approx(0.5 * full)
    age_us["now"] = 60_000
    stale = [stepped(corr, snap(k * STEP_US), UavStateEstimate(k * STEP_US)) for k in range(52, 62)]
    for o in stale:
        assert o.status is CorrectionStatus.STALE and "ms old" in o.reason
        assert o.pitch_rad == 0.0 and o.roll_rad == 0.0 and o.yaw_rad == 0.0
    age_us["now"] = 0
    back = [stepped(corr, snap(k * STEP_US), UavStateEstimate(k * STEP_US)) for k in range(62, 70)]
    assert back[0].status is CorrectionStatus.ACTIVE
    assert abs(back[0].pitch_rad) == pytest.approx(cfg.tilt_rate_rad_s * 0.01)  # from zero
    assert back[-1].pitch_rad == pytest.approx(full)


def test_stale_uav_state_also_zeroes() -> None:
    corr = make_corrector("feedforward", CFG)
    out = [
        stepped(corr, Snapshot(t, wrench(t, fx=1.0)), UavStateEstimate(t - 80_000))
        for t in range(0, 500_000, STEP_US)
    ]
    assert out[-1].status is CorrectionStatus.STALE and out[-1].pitch_rad == 0.0
    assert "UAV state" in out[-1].reason
    # A state stamped in the sender's clock: its arrival time on the host decides.
    corr = make_corrector("feedforward", CFG)
    out = [
        stepped(corr, Snapshot(t, wrench(t, fx=1.0), state_rx_us=t - 5_000), UavStateEstimate(123))
        for t in range(0, 500_000, STEP_US)
    ]
    assert out[-1].status is CorrectionStatus.ACTIVE


def test_no_wrench_yet() -> None:
    out = run(make_corrector("feedforward", CFG), 5, lambda t: Snapshot(t, None))
    assert out[-1].status is CorrectionStatus.NO_DATA and out[-1].pitch_rad == 0.0


def test_preview_contradicting_the_measurement_switches_off() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_recover_s=0.5)
    corr = make_corrector("feedforward", cfg)
    bad = {"on": False}

    def snap(t: int) -> Snapshot:
        fx = 2.5 if bad["on"] else 0.3
        preview = flat_preview((t // 100_000) * 100_000, fx=0.3)  # a new preview every 100 ms
        return Snapshot(t, wrench(t, fx=fx), preview)

    out = run(corr, 100, snap)
    assert out[-1].status is CorrectionStatus.ACTIVE
    bad["on"] = True  # the arm hits something: measured force far from the preview
    more = [
        stepped(corr, snap(t), UavStateEstimate(t))
        for t in range(100 * STEP_US, 300 * STEP_US, STEP_US)
    ]
    off = [o for o in more if o.status is CorrectionStatus.OFF_RESIDUAL]
    assert off and "preview force" in off[0].reason
    assert abs(more[-1].pitch_rad) < 1e-12  # ramped to zero
    bad["on"] = False
    later = [
        stepped(corr, snap(t), UavStateEstimate(t))
        for t in range(300 * STEP_US, 600 * STEP_US, STEP_US)
    ]
    assert later[-1].status is CorrectionStatus.ACTIVE  # re-enabled after a calm spell


def test_model_residual_switches_off() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0)
    corr = make_corrector("thesis", cfg, truth_model())

    def shaking(t: int) -> UavStateEstimate:
        x = 0.3 * math.sin(2 * math.pi * 3.0 * t * 1e-6)  # 100 m/s^2: nothing the arm explains
        return UavStateEstimate(t, pos_w_m=(x, 0.0, 0.0))

    out = run(corr, 300, lambda t: Snapshot(t, wrench(t)), shaking)
    off = [o for o in out if o.status is CorrectionStatus.OFF_RESIDUAL]
    assert off and "model x" in off[0].reason


def test_a_noisier_uav_than_identified_does_not_switch_a_quiet_model_off() -> None:
    # 1 cm of white position noise, ~3x the identification flights', with the arm still: the
    # residual the model leaves then is noise, and the bound scales with it (QuietBaseline).
    # Without the scaling (residual_baseline_max = 1) the same flight switches off.
    def noisy(seed: int) -> Callable[[int], UavStateEstimate]:
        rng = np.random.default_rng(seed)
        return lambda t: UavStateEstimate(
            t, pos_w_m=(0.01 * rng.normal(), 0.01 * rng.normal(), 0.0)
        )

    def offs(cfg: CorrectionConfig, state: Callable[[int], UavStateEstimate]) -> int:
        out = run(make_corrector("thesis", cfg, truth_model()), 600,
                  lambda t: Snapshot(t, wrench(t)), state)  # fmt: skip
        return sum(o.status is CorrectionStatus.OFF_RESIDUAL for o in out)

    cfg = CorrectionConfig(uav_mass_kg=2.0)
    assert offs(cfg, noisy(3)) == 0
    assert offs(CorrectionConfig(uav_mass_kg=2.0, residual_baseline_max=1.0), noisy(3)) > 0
    # After that noisy quiet spell a motion the arm does not explain still switches it off.
    corr = make_corrector("thesis", cfg, truth_model())
    state = noisy(4)

    def later(t: int) -> UavStateEstimate:
        s = state(t)
        shake = 0.3 * math.sin(2 * math.pi * 3.0 * t * 1e-6) if t >= 3_000_000 else 0.0
        return UavStateEstimate(t, pos_w_m=(s.pos_w_m[0] + shake, s.pos_w_m[1], 0.0))

    def moving(t: int) -> Snapshot:
        return Snapshot(t, wrench(t, fx=0.3 * ((t // 200_000) % 2) if t >= 3e6 else 0.0))

    out = run(corr, 600, moving, later)
    assert all(o.status is not CorrectionStatus.OFF_RESIDUAL for o in out[:300])
    off = [o for o in out[300:] if o.status is CorrectionStatus.OFF_RESIDUAL]
    assert off and "model x" in off[0].reason
    with pytest.raises(ValueError, match="residual_baseline_max"):
        CorrectionConfig(uav_mass_kg=2.0, residual_baseline_max=0.5)


def test_a_still_plan_counts_as_quiet_when_the_shaken_arm_does_not() -> None:
    # Very noisy state estimates shake the UAV, and the arm on its servos: the measured wrench
    # then never looks quiet. A flat preview (the firmware commands no motion) still lets the
    # baseline learn the noise; without a preview the same flight switches off.
    def offs(with_preview: bool) -> int:
        rng = np.random.default_rng(5)
        corr = make_corrector("thesis", CorrectionConfig(uav_mass_kg=2.0), truth_model())
        out = []
        for k in range(600):
            t = k * STEP_US
            jitter = 0.2 * rng.normal()
            snap = Snapshot(
                t, wrench(t, fx=jitter), flat_preview(t) if with_preview else None
            )
            state = UavStateEstimate(t, pos_w_m=(0.01 * rng.normal(), 0.01 * rng.normal(), 0.0))
            out.append(stepped(corr, snap, state))
        return sum(o.status is CorrectionStatus.OFF_RESIDUAL for o in out)

    assert offs(with_preview=True) == 0
    assert offs(with_preview=False) > 0


def test_the_quiet_baseline_is_a_clamped_running_rms() -> None:
    from uavarm.host.correct.gate import QuietBaseline

    b = QuietBaseline(5.0, 10.0)
    assert b.factor == 1.0  # nothing seen: the held-out figure
    for v in (3.0, 4.0, math.nan):
        b.add(0.01, v)
    assert b.factor == pytest.approx(math.sqrt((9.0 + 16.0) / 2.0))  # expanding mean, NaN skipped
    for _ in range(5000):
        b.add(0.01, 0.2)
    assert b.factor == 1.0  # quieter than identified: never tighter than the bound
    for _ in range(5000):
        b.add(0.01, 50.0)
    assert b.factor == 10.0


def _step_force(fx: float, fy: float, mz: float = 0.0) -> Callable[[int], Snapshot]:
    def snap(t: int) -> Snapshot:
        on = t >= 200_000
        return Snapshot(
            t, wrench(t, fx=fx if on else 0.0, fy=fy if on else 0.0, mz=mz if on else 0.0)
        )

    return snap


def test_thesis_signs_follow_eq_55() -> None:
    # Eq. 42 with the thesis's shared parameters: +F_x -> +x acceleration predicted.
    cfg = CorrectionConfig(
        uav_mass_kg=2.0, residual_switch=False, sawtooth=False, thesis_model="thesis"
    )
    out = run(make_corrector("thesis", cfg, truth_model()), 60, _step_force(1.0, 0.0))
    assert out[-1].pitch_rad < 0.0  # mirrored: -x acceleration wanted -> pitch back
    assert abs(out[-1].roll_rad) < 1e-12
    out = run(make_corrector("thesis", cfg, truth_model()), 60, _step_force(0.0, 1.0))
    assert out[-1].roll_rad > 0.0  # -y acceleration wanted -> positive roll
    corr = make_corrector("thesis", cfg, truth_model())
    assert corr.q_rad_per_mps2 == pytest.approx(1 / 9.80665)  # type: ignore[attr-defined]
    cfg_q = replace(cfg, q_rad_per_mps2=1 / 6.35)
    small = _step_force(0.02, 0.0)  # small enough to stay inside the 5 degree clamp
    out_q = run(make_corrector("thesis", cfg_q, truth_model()), 60, small)
    out_g = run(make_corrector("thesis", cfg, truth_model()), 60, small)
    assert abs(out_q[-1].pitch_rad) < math.radians(4.0)
    assert out_q[-1].pitch_rad / out_g[-1].pitch_rad == pytest.approx(9.80665 / 6.35, rel=1e-6)


def test_thesis_yaw_mirrors_the_predicted_yaw() -> None:
    cfg = CorrectionConfig(
        uav_mass_kg=2.0, residual_switch=False, sawtooth=False, thesis_model="thesis"
    )
    out = run(make_corrector("thesis", cfg, truth_model()), 100, _step_force(0.0, 0.0, mz=0.05))
    # Eq. 46 with p7 > 0: +M_z -> +yaw deviation predicted -> negative yaw correction.
    assert out[-1].yaw_rad < 0.0


def test_thesis_sawtooth_weakens_the_correction() -> None:
    # Without JOINT_STATE the predicted acceleration starts the tooth.
    cfg = CorrectionConfig(
        uav_mass_kg=2.0, residual_switch=False, sawtooth_s=0.5, tilt_rate_rad_s=100.0,
        thesis_model="thesis",
    )  # fmt: skip
    out = run(make_corrector("thesis", cfg, truth_model()), 150, _step_force(1.0, 0.0))
    pitch = np.array([o.pitch_rad for o in out])
    peak = int(np.argmin(pitch))
    assert pitch[peak] < 0.0
    assert abs(pitch[peak + 60]) < 0.05 * abs(pitch[peak])  # the tooth is over after 0.5 s
    cfg_off = replace(cfg, sawtooth=False)
    flat = run(make_corrector("thesis", cfg_off, truth_model()), 150, _step_force(1.0, 0.0))
    assert abs(flat[peak + 60].pitch_rad) > 0.2 * abs(pitch[peak])


def _joint(t_us: int, rate_rad_s: float, trajectory: int) -> JointSample:
    zero = (0.0, 0.0)
    return JointSample(
        t_us, t_us, zero, zero, zero, (0.0, math.pi), (0.0, rate_rad_s), zero, zero, trajectory
    )


def _two_moves(t_us: int, joint_state: bool = True) -> Snapshot:
    """Two arm motions (0.5-1.0 s out, 2.0-2.5 s back), the force following each."""
    t = t_us * 1e-6
    first, second = 0.5 <= t < 1.0, 2.0 <= t < 2.5
    out = min(max((t - 0.5) / 0.5, 0.0), 1.0) - min(max((t - 2.0) / 0.5, 0.0), 1.0)
    joint = _joint(t_us, 1.0 if first or second else 0.0, 2 if t >= 2.0 else 1 if t >= 0.5 else 0)
    return Snapshot(t_us, wrench(t_us, fx=0.5 * out), joint=joint if joint_state else None)


def _weights(out: list[Correction]) -> np.ndarray:
    return np.array([float(o.reason.split("sawtooth ")[1][:4]) for o in out])


def test_thesis_sawtooth_starts_a_tooth_with_every_arm_motion() -> None:
    # A model that predicts small accelerations (a tenth of the thesis's F_x gain): the
    # prediction never reaches the 0.05 m/s^2 trigger, yet every commanded motion gets a tooth.
    base = truth_model()
    weak = replace(base, thesis=replace(base.thesis, shared_xy=(0.9718, -0.1876, 0.002, 0.0)))
    cfg = CorrectionConfig(
        uav_mass_kg=2.0, residual_switch=False, thesis_model="thesis", sawtooth_s=1.0
    )
    out = run(make_corrector("thesis", cfg, weak), 300, _two_moves)
    w = _weights(out)
    pitch = np.array([o.pitch_rad for o in out])
    assert np.all(w[:50] == 0.0)  # no motion yet
    assert w[51] > 0.95 and w[201] > 0.95  # a tooth from each onset
    assert 0.0 < w[140] < 0.2 and w[160] == 0.0  # gone 1 s after the first onset
    assert np.all(pitch[55:100] < 0.0) and np.all(pitch[205:250] > 0.0)  # active, mirrored
    # The same flight triggered by the prediction's size (no JOINT_STATE): never a tooth.
    blind = run(make_corrector("thesis", cfg, weak), 300, lambda t: _two_moves(t, False))
    assert np.all(_weights(blind) == 0.0) and all(o.pitch_rad == 0.0 for o in blind)
    prediction = replace(cfg, sawtooth_onset="prediction")
    assert np.all(_weights(run(make_corrector("thesis", prediction, weak), 300, _two_moves)) == 0)


def test_mirrored_offsets_the_reference_against_the_predicted_deviation() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, max_offset_m=5.0)
    model = truth_model()
    yaw = math.pi / 2  # heading along +y of W: H's x is W's y
    out = run(
        make_corrector("mirrored", cfg, model),
        150,
        _step_force(1.0, 0.0),
        lambda t: UavStateEstimate(t, yaw_rad=yaw),
    )
    ox, oy, _ = out[-1].offset_w_m
    assert oy < 0.0 and abs(ox) < 1e-9  # +x_H deviation mirrored to -x_H = -y_W
    assert out[-1].roll_rad == out[-1].pitch_rad == 0.0


def test_oracle_uses_the_true_wrench_and_says_so() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0)

    def snap(t: int) -> Snapshot:
        return Snapshot(
            t,
            wrench(t, fx=0.0),
            true_wrench=wrench(t, fx=1.0),
            true_preview=flat_preview(t, fx=1.0),
        )

    out = run(make_corrector("oracle", cfg), 100, snap)
    assert out[-1].oracle and out[-1].method == "oracle"
    assert out[-1].pitch_rad < 0.0 and "oracle" in out[-1].reason
    none = run(make_corrector("oracle", cfg), 5, lambda t: Snapshot(t, wrench(t)))
    assert none[-1].status is CorrectionStatus.NO_DATA


def test_mass_follows_the_payload_and_the_static_force() -> None:
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, mass_source="config")
    corr = make_corrector("mass_only", cfg)
    payload = {"kg": 0.5}
    snap = lambda t: Snapshot(t, wrench(t), payload_kg=payload["kg"])  # noqa: E731
    out = run(corr, 10, snap)
    assert out[-1].mass_kg == pytest.approx(MASS)
    payload["kg"] = 0.0  # released the payload
    more = [
        stepped(corr, snap(t), UavStateEstimate(t))
        for t in range(10 * STEP_US, 300 * STEP_US, STEP_US)
    ]
    masses = [o.mass_kg for o in more]
    assert masses[0] < MASS and masses[0] > MASS - 0.5  # ramping at mass_rate_kg_s
    assert masses[-1] == pytest.approx(MASS - 0.5)
    # Estimate: the static F_z of -6 N says the arm weighs 6/g kg.
    cfg_est = CorrectionConfig(uav_mass_kg=2.0, mass_source="estimate")
    est = run(make_corrector("mass_only", cfg_est), 200, lambda t: Snapshot(t, wrench(t)))
    assert est[-1].mass_kg == pytest.approx(2.0 + 6.0 / 9.80665, rel=1e-6)
    unknown = run(
        make_corrector("mass_only", CorrectionConfig()), 5, lambda t: Snapshot(t, wrench(t))
    )
    assert math.isnan(unknown[-1].mass_kg)


def test_yaw_inversion_of_the_model() -> None:
    from uavarm.host.correct import yaw_inversion
    from uavarm.host.ident.model import AxisModel
    from uavarm.host.ident.structure import AxisStructure

    # A yaw loop with integral action: the torque acts through a difference (sum b = 0).
    s = AxisStructure("yaw", 1, ("ang_err",), ("torque_b_z",), 2, 1)
    integrating = {"yaw": AxisModel(s, (0.95, -0.1, 0.5, -0.5))}
    model = truth_model(integrating)
    inv = yaw_inversion(model)
    assert inv is not None
    assert inv.lags_s == pytest.approx((0.01, 0.02))
    assert inv.gains_rad_per_nm == pytest.approx((-5.0, 5.0))
    assert inv.static_gain_rad_per_nm == pytest.approx(0.0)
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, yaw_rate_rad_s=100.0)
    out = run(make_corrector("feedforward", cfg, model), 100, _step_force(0.0, 0.0, mz=0.01))
    yaw = np.array([o.yaw_rad for o in out])
    assert yaw[:15].max() == 0.0
    assert abs(yaw).max() == pytest.approx(0.05, rel=1e-6)  # one-sample transient of -5*(-0.01)
    assert yaw[-1] == pytest.approx(0.0)  # a constant torque needs no standing offset
    # The thesis's eq. 46 form gives the static p7/p6.
    thesis = yaw_inversion(truth_model(), thesis=True)
    assert thesis is not None and thesis.static_gain_rad_per_nm == pytest.approx(0.0944 / -0.4686)


def test_mirrored_leaves_an_axis_without_a_position_term_alone() -> None:
    # The synthetic y model has no position term: under a standing force its predicted
    # deviation grows without bound, so mirroring it would walk the reference away.
    cfg = CorrectionConfig(uav_mass_kg=2.0, residual_switch=False, max_offset_m=5.0)
    out = run(make_corrector("mirrored", cfg, truth_model()), 300, _step_force(0.0, 1.0))
    ox, oy, _ = out[-1].offset_w_m
    assert ox == 0.0 and oy == 0.0
    assert "y: no position term" in out[-1].reason
    # x has one: a standing x force is mirrored, and settles (the position term bounds it).
    xs = run(make_corrector("mirrored", cfg, truth_model()), 600, _step_force(1.0, 0.0))
    assert xs[-1].offset_w_m[0] < 0.0
    assert xs[-1].offset_w_m[0] == pytest.approx(xs[-100].offset_w_m[0], rel=0.02)
    # With the thesis forms (no position term at all) mirrored refuses to start.
    thesis_cfg = CorrectionConfig(uav_mass_kg=2.0, mirrored_model="thesis")
    with pytest.raises(ValueError, match="position term"):
        make_corrector("mirrored", thesis_cfg, truth_model())
