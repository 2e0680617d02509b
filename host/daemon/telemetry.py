"""The latest firmware telemetry, on the host clock, as one frozen snapshot per cycle (pure).

:class:`TelemetryStore` takes the link's :class:`~uavarm.host.link.session.Received` records
and turns each frame into the shared types of :mod:`uavarm.host.cycle` as it arrives: a WRENCH
into the measured and planned :class:`~uavarm.host.cycle.WrenchSample` and the vehicle's
:class:`~uavarm.host.cycle.VehicleInertia`, a JOINT_STATE into a
:class:`~uavarm.host.cycle.JointSample`, WRENCH_PREVIEW chunks into one whole
:class:`~uavarm.host.cycle.WrenchPreview`. :meth:`TelemetryStore.snapshot` freezes them with
the flight stack's latest inputs into the :class:`~uavarm.host.cycle.Snapshot` a correction
step sees.

A PAYLOAD becomes the :class:`~uavarm.host.cycle.PayloadInfo` of the snapshot, its firmware
times on the host clock.

A frame with a NaN or an infinity in it (the CRC only says the bytes arrived as sent) never
reaches a snapshot: the WRENCH, JOINT_STATE, PAYLOAD or preview it would have replaced is
dropped too (it is no longer current), and :meth:`TelemetryStore.take_nonfinite` names the
fields, for the daemon to switch the correction off.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from uavarm.host.cycle import (
    JointSample,
    Pair,
    PayloadInfo,
    Snapshot,
    Vec3,
    VehicleInertia,
    WrenchPayload,
    WrenchPreview,
    WrenchSample,
)
from uavarm.host.flightstack.types import FlightStackInput
from uavarm.host.link.session import Received
from uavarm.protocol.messages import JointState, Payload, Status, Wrench
from uavarm.protocol.messages import WrenchPreview as WrenchPreviewChunk


def nonfinite_fields(msg: object, prefix: str = "") -> list[str]:
    """Name the fields of a decoded message that hold a NaN or an infinity.

    Nested groups of fields are named with dots (``measured.force_b_n``).
    """
    bad: list[str] = []
    if not dataclasses.is_dataclass(msg):
        return bad
    for f in dataclasses.fields(msg):
        value = getattr(msg, f.name)
        if dataclasses.is_dataclass(value):
            bad += nonfinite_fields(value, f"{prefix}{f.name}.")
            continue
        items = value if isinstance(value, tuple) else (value,)
        if any(isinstance(x, float) and not math.isfinite(x) for x in items):
            bad.append(f"{prefix}{f.name}")
    return bad


def _vec3(v: tuple[float, ...]) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _pair(v: tuple[float, ...]) -> Pair:
    return (float(v[0]), float(v[1]))


def joint_sample(msg: JointState, t_us: float, rx_us: int) -> JointSample:
    """Return a JOINT_STATE sampled at host time ``t_us`` as the shared type."""
    return JointSample(
        t_us=round(t_us),
        rx_us=rx_us,
        measured_angle_rad=_pair(msg.measured_angle_rad),
        measured_rate_rad_s=_pair(msg.measured_rate_rad_s),
        measured_accel_rad_s2=_pair(msg.measured_accel_rad_s2),
        planned_angle_rad=_pair(msg.planned_angle_rad),
        planned_rate_rad_s=_pair(msg.planned_rate_rad_s),
        planned_accel_rad_s2=_pair(msg.planned_accel_rad_s2),
        servo_load=_pair(msg.servo_load),
        trajectory_id=msg.trajectory_id,
        mode=msg.mode,
    )


def wrench_samples(msg: Wrench, t_us: float) -> tuple[WrenchSample, WrenchSample]:
    """Return a WRENCH sampled at host time ``t_us``: (measured, planned), with its payload."""
    t = round(t_us)
    payload = WrenchPayload(
        float(msg.payload_kg), msg.payload_rev, msg.payload_changes, msg.payload_events
    )
    measured = WrenchSample(
        t,
        _vec3(msg.measured.force_b_n),
        _vec3(msg.measured.torque_b_nm),
        _vec3(msg.measured.combined_com_b_m),
        payload,
    )
    planned = WrenchSample(
        t,
        _vec3(msg.planned.force_b_n),
        _vec3(msg.planned.torque_b_nm),
        _vec3(msg.planned.combined_com_b_m),
        payload,
    )
    return measured, planned


def _fw_delta_us(later: int, earlier: int) -> int:
    """``later - earlier`` of two firmware u32 times, as a signed difference (wraps)."""
    d = (later - earlier) & 0xFFFFFFFF
    return d - (1 << 32) if d >= 1 << 31 else d


def payload_info(msg: Payload, t_us: float) -> PayloadInfo:
    """Return a PAYLOAD frame sampled at host time ``t_us``, its other times mapped alike.

    The firmware times in it (the last change, the next event) are placed on the host clock
    by their distance from the frame's own ``t_us`` (0 in the frame: none).
    """

    def mapped(fw_us: int) -> int | None:
        return None if fw_us == 0 else round(t_us + _fw_delta_us(fw_us, msg.t_us))

    return PayloadInfo(
        t_us=round(t_us),
        source=int(msg.source),
        in_use_kg=float(msg.in_use_kg),
        in_use_radius_m=float(msg.in_use_radius_m),
        configured_kg=float(msg.configured_kg),
        rev=msg.payload_rev,
        changes=msg.changes,
        events_applied=msg.events_applied,
        last_change_us=mapped(msg.last_change_us),
        last_event_kind=int(msg.last_event_kind),
        events_pending=msg.events_pending,
        next_event_us=mapped(msg.next_event_us) if msg.events_pending else None,
        next_event_kg=float(msg.next_event_kg),
        estimate_kg=float(msg.estimate_kg),
        estimate_sigma_kg=float(msg.estimate_sigma_kg),
        estimate_state=int(msg.estimate_state),
        estimate_confident=bool(msg.estimate_confident),
        estimate_samples=msg.estimate_samples,
        estimate_restarts=msg.estimate_restarts,
        hold_sin_theta2=float(msg.hold_sin_theta2),
        next_event_kind=int(msg.next_event_kind),
    )


class _PreviewAssembly:
    def __init__(self, chunk: WrenchPreviewChunk, t0_us: float) -> None:
        self.id = chunk.preview_id
        self.trajectory_id = chunk.trajectory_id
        self.payload_rev = chunk.payload_rev
        self.t0_us = t0_us
        self.dt_us = chunk.dt_us
        self.total = chunk.total_samples
        self.wrench = np.full((chunk.total_samples, 6), np.nan)
        self.filled = np.zeros(chunk.total_samples, dtype=bool)

    def fits(self, chunk: WrenchPreviewChunk) -> bool:
        """Tell whether a chunk belongs in this preview's sample range."""
        end = chunk.start_index + chunk.count
        return (
            chunk.total_samples == self.total
            and chunk.payload_rev == self.payload_rev
            and end <= self.total
            and chunk.count * 3 <= len(chunk.force_b_n)
        )

    def add(self, chunk: WrenchPreviewChunk) -> bool:
        """Take a chunk that fits; True once every sample is filled."""
        n, start = chunk.count, chunk.start_index
        self.wrench[start : start + n, :3] = np.reshape(chunk.force_b_n[: 3 * n], (n, 3))
        self.wrench[start : start + n, 3:] = np.reshape(chunk.torque_b_nm[: 3 * n], (n, 3))
        self.filled[start : start + n] = True
        return bool(self.filled.all())


class TelemetryStore:
    """Newest telemetry and assembled previews, as the shared types.

    Parameters
    ----------
    stale_us
        A wrench older than this (by its sample time) makes the snapshot stale.
    """

    def __init__(self, stale_us: int = 50_000) -> None:
        self.stale_us = stale_us
        self.measured: WrenchSample | None = None
        self.planned: WrenchSample | None = None
        self.inertia: VehicleInertia | None = None
        self.joint: JointSample | None = None
        self.preview: WrenchPreview | None = None
        self.status: Status | None = None
        self.payload: PayloadInfo | None = None
        self._wrench_t_us: float | None = None  # the newest wrench's host time, unrounded
        self._assembly: _PreviewAssembly | None = None
        # Chunks that fit no preview (lost chunk, inconsistent sizes), and previews with
        # non-finite samples.
        self.bad_previews = 0
        # Frames with a NaN or an infinity, per message name (dropped), and what was wrong
        # since the daemon last asked.
        self.nonfinite_frames: dict[str, int] = {}
        self._nonfinite: list[str] = []

    @property
    def wrench(self) -> WrenchSample | None:
        """Return the newest measured wrench (None: no WRENCH yet); ``uavarm monitor`` asks."""
        return self.measured

    def reset(self) -> None:
        """Forget everything (the firmware restarted: its samples are no longer current)."""
        self.measured = self.planned = None
        self.inertia = None
        self.joint = None
        self.preview = None
        self.status = None
        self.payload = None
        self._wrench_t_us = None
        self._assembly = None

    def take_nonfinite(self) -> list[str]:
        """Return the non-finite fields seen since the last call (``MESSAGE.field``), and forget."""
        out, self._nonfinite = self._nonfinite, []
        return out

    def _refuse_nonfinite(self, name: str, bad: list[str]) -> None:
        self.nonfinite_frames[name] = self.nonfinite_frames.get(name, 0) + 1
        self._nonfinite.extend(f"{name}.{field}" for field in bad)

    def add(self, r: Received) -> WrenchPreview | None:
        """Take one received message; returns a preview when this chunk completed one.

        A WRENCH or JOINT_STATE with a non-finite number is refused (see the module
        docstring): the store then holds no wrench (or joint sample) until the next good one.
        """
        t_us = r.host_t_us if r.host_t_us is not None else float(r.rx_us)
        msg = r.message
        if isinstance(msg, Wrench | JointState | Payload):
            bad = nonfinite_fields(msg)
            if bad:
                self._refuse_nonfinite(msg.NAME, bad)
                if isinstance(msg, Wrench):
                    self.measured = self.planned = None
                    self.inertia = None
                elif isinstance(msg, Payload):
                    self.payload = None
                else:
                    self.joint = None
                return None
        if isinstance(msg, JointState):
            self.joint = joint_sample(msg, t_us, r.rx_us)
        elif isinstance(msg, Wrench):
            self.measured, self.planned = wrench_samples(msg, t_us)
            self.inertia = VehicleInertia.from_six(msg.measured.combined_inertia_kgm2)
            self._wrench_t_us = t_us
        elif isinstance(msg, Status):
            self.status = msg
        elif isinstance(msg, Payload):
            self.payload = payload_info(msg, t_us)
        elif isinstance(msg, WrenchPreviewChunk):
            return self._add_chunk(msg, t_us, r.rx_us)
        return None

    def _add_chunk(
        self, chunk: WrenchPreviewChunk, t0_us: float, rx_us: int
    ) -> WrenchPreview | None:
        if chunk.total_samples == 0:
            self.bad_previews += 1
            return None
        a = self._assembly
        if a is None or a.id != chunk.preview_id:
            if a is not None:
                self.bad_previews += 1  # the previous one never completed: a chunk was lost
            a = self._assembly = _PreviewAssembly(chunk, t0_us)
        if not a.fits(chunk):
            self.bad_previews += 1
            self._assembly = None
            return None
        if not a.add(chunk):
            return None
        self._assembly = None
        if not np.isfinite(a.wrench).all():
            self.bad_previews += 1
            self._refuse_nonfinite(chunk.NAME, ["force_b_n/torque_b_nm"])
            self.preview = None  # nothing to go on: the older one is no longer the plan
            return None
        self.preview = WrenchPreview(
            t0_us=round(a.t0_us),
            step_us=int(a.dt_us),
            wrench_b=a.wrench,
            received_us=rx_us,
            preview_id=a.id,
            trajectory_id=a.trajectory_id,
            payload_rev=a.payload_rev,
        )
        return self.preview

    def snapshot(self, now_us: int, link_up: bool, flight: FlightStackInput) -> Snapshot:
        """Freeze the current state for one cycle (telemetry shows only while the link is up)."""
        age = now_us - self._wrench_t_us if self._wrench_t_us is not None else None
        stale = not link_up or age is None or age > self.stale_us
        return Snapshot(
            now_us=now_us,
            measured=self.measured if link_up else None,
            preview=self.preview if link_up else None,
            setpoint=flight.setpoint,
            state=flight.state,
            setpoint_rx_us=flight.setpoint_rx_us,
            state_rx_us=flight.state_rx_us,
            planned=self.planned if link_up else None,
            inertia=self.inertia if link_up else None,
            joint=self.joint if link_up else None,
            link_up=link_up,
            stale=stale,
            age_us=age,
            payload=self.payload if link_up else None,
        )
