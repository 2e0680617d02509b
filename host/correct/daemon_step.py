"""A correction method as the daemon's correction step.

The daemon (host/daemon) hands each cycle a snapshot of the firmware telemetry and the flight
stack's inputs; a :class:`~uavarm.host.correct.base.Corrector` wants the measured wrench,
the assembled preview, the desired attitude and the UAV state. :class:`CorrectorStep`
translates one into the other and the result back into the daemon's
:class:`~uavarm.host.daemon.step.CorrectionCommand`.

:func:`factory` is what ``[correction] factory = "uavarm.host.correct.daemon_step:factory"``
names in the daemon's config: ``mode`` picks the method, every other key is a
:class:`~uavarm.host.correct.config.CorrectionConfig` field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.config import ArmParams, ConfigError
from uavarm.host.correct.base import Corrector
from uavarm.host.correct.config import CorrectionConfig, correction_config_from_table
from uavarm.host.correct.factory import make_corrector
from uavarm.host.correct.types import (
    Correction,
    TelemetrySnapshot,
    UavState,
    VehicleInertia,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.daemon.step import CorrectionCommand
from uavarm.host.daemon.telemetry import Preview
from uavarm.host.daemon.telemetry import TelemetrySnapshot as DaemonSnapshot
from uavarm.host.ident.model import DisturbanceModel
from uavarm.host.ident.modelfile import load_model

# Ground truth for the labelled oracle: (now_us) -> the true wrench, or None.
TruthSource = Callable[[int], WrenchSample | None]


def measured_wrench(snap: DaemonSnapshot) -> WrenchSample | None:
    """Return the firmware's wrench from the measured joint state, on the host clock."""
    w = snap.wrench
    if w is None:
        return None
    msg = w.message
    return WrenchSample(
        round(w.t_us),
        (msg.measured_force_b_n[0], msg.measured_force_b_n[1], msg.measured_force_b_n[2]),
        (msg.measured_torque_b_nm[0], msg.measured_torque_b_nm[1], msg.measured_torque_b_nm[2]),
    )


def inertia_of(snap: DaemonSnapshot) -> VehicleInertia | None:
    """Return the firmware's UAV + arm inertia about r_c (measured joint state)."""
    w = snap.wrench
    if w is None:
        return None
    msg = w.message
    return VehicleInertia.from_six(msg.measured_combined_inertia_kgm2)


def preview_of(p: Preview | None) -> WrenchPreview | None:
    """Return the assembled WRENCH_PREVIEW as the correction methods take it."""
    if p is None or p.force_b_n.shape[0] < 1 or not np.isfinite(p.force_b_n).all():
        return None
    return WrenchPreview(round(p.t0_us), int(p.dt_us), np.hstack((p.force_b_n, p.torque_b_nm)),
                         p.rx_us)


class CorrectorStep:
    """Runs a :class:`Corrector` as the daemon's per-cycle step.

    Parameters
    ----------
    corrector
        The method.
    truth
        Only for the simulator's labelled ``oracle``: the true wrench at a time.
    """

    def __init__(self, corrector: Corrector, truth: TruthSource | None = None) -> None:
        if corrector.oracle and truth is None:
            raise ValueError("the oracle method needs the simulator's true wrench")
        self.corrector = corrector
        self.truth = truth
        self.true_preview: WrenchPreview | None = None  # oracle only: the truth's future
        self.last: Correction | None = None

    def __call__(self, snapshot: DaemonSnapshot) -> CorrectionCommand:
        """One cycle: translate, step the method, translate back."""
        flight = snapshot.flight
        mode = self.corrector.mode
        if flight.state is None:
            return CorrectionCommand(method=mode, status="no_data")
        s = flight.state
        state = UavState(
            t_us=s.t_us, pos_w_m=s.pos_w_m, vel_w_mps=s.vel_w_mps, roll_rad=s.roll_rad,
            pitch_rad=s.pitch_rad, yaw_rad=s.yaw_rad, ref_pos_w_m=s.ref_pos_w_m,
            ref_yaw_rad=s.ref_yaw_rad, ref_vel_w_mps=s.ref_vel_w_mps,
        )
        true_wrench = self.truth(snapshot.now_us) if self.truth is not None else None
        snap = TelemetrySnapshot(
            now_us=snapshot.now_us,
            measured=measured_wrench(snapshot) if snapshot.link_up else None,
            preview=preview_of(snapshot.preview) if snapshot.link_up else None,
            desired=flight.setpoint,
            state_rx_us=flight.state_rx_us,
            true_wrench=true_wrench,
            true_preview=self.true_preview,
            inertia=inertia_of(snapshot) if snapshot.link_up else None,
        )
        c = self.corrector.step(snap, state)
        self.last = c
        return CorrectionCommand(
            roll_rad=c.roll_rad, pitch_rad=c.pitch_rad, yaw_rad=c.yaw_rad,
            offset_w_m=c.offset_w_m, mass_kg=c.mass_kg, method=c.mode,
            status=c.status.value if not c.reason else f"{c.status.value}:{c.reason}",
        )


def build_corrector(
    mode: str,
    options: Mapping[str, Any],
    model_path: str | Path | None,
    arm: ArmParams | None = None,
) -> Corrector:
    """Make a corrector from a config table and a model file (clear errors for bad input)."""
    try:
        config: CorrectionConfig = correction_config_from_table(options)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    model: DisturbanceModel | None = None
    if model_path is not None:
        try:
            model = load_model(model_path)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"model {model_path}: {exc}") from exc
    try:
        return make_corrector(mode, config, model, arm)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc


def factory(options: Mapping[str, Any], model_path: str | None) -> CorrectorStep:
    """Build the daemon's ``[correction] factory`` step: ``mode`` (default feedforward) + keys."""
    table = dict(options)
    mode = str(table.pop("mode", "feedforward"))
    if mode == "oracle":
        raise ConfigError("the oracle method exists only in the simulator")
    uav_mass = table.get("uav_mass_kg", math.nan)
    if not isinstance(uav_mass, int | float) or math.isnan(float(uav_mass)):
        raise ConfigError("[correction] uav_mass_kg is required (the UAV without the arm)")
    return CorrectorStep(build_corrector(mode, table, model_path))
