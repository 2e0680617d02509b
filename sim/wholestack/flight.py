"""A simulated flight of the whole stack: world + native firmware + host daemon, in lockstep.

Every part runs on simulated time:

- the world (physics, servos, sensors, the MRS-style pipeline) and the native firmware
  process advance together (:class:`~uavarm.sim.wholestack.stack.LockstepStack`);
- the host daemon (:class:`~uavarm.host.daemon.loop.DaemonLoop`) talks to the firmware over
  the real pseudo-terminal with pyserial and publishes its corrections through the ``sim``
  flight-stack adapter, whose output this module copies into the world's adder;
- the mission (who asks the arm to move, as a user would) sends the scenario's arm moves to
  the firmware through the daemon's link, after configuring the firmware's parameters for
  the scenario's arm, and announces each pick-up and release (the gripper's, which the host
  commands) as a PAYLOAD_EVENT at the event's time, ``[sim] payload_notice_s`` ahead, with
  the payload the firmware is told (``[arm] m3_told_kg``, ``told_kg``, ``--payload-error``).

The compensation sees only what the real daemon would: firmware telemetry and the noisy,
delayed state estimate. Only ``oracle`` is handed the true wrench (and says so).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from uavarm.host.correct.factory import make_corrector
from uavarm.host.cycle import AttitudeSetpoint, CorrectionStep, UavStateEstimate
from uavarm.host.daemon.app import build_loop, close_loop
from uavarm.host.daemon.config import DaemonConfig
from uavarm.host.daemon.loop import DaemonLoop
from uavarm.host.flightstack.sim import SimFlightStack
from uavarm.host.link.commands import Outcome
from uavarm.host.link.transport import SerialTransport
from uavarm.protocol import messages as m
from uavarm.sim.flight.physics_only import FlightResult, joint_moves
from uavarm.sim.flight.recorder import Recorder, summarize
from uavarm.sim.flight.world import World
from uavarm.sim.scenario.config import Scenario, told_m3_kg, told_payload_kg
from uavarm.sim.scenario.maneuvers import CartesianMove, JointMove, PayloadEvent
from uavarm.sim.wholestack.firmware_process import FirmwareProcess
from uavarm.sim.wholestack.stack import LockstepStack

DAEMON_PERIOD_US = 10_000  # the daemon's 100 Hz loop
SESSION_TIMEOUT_US = 5_000_000


class WholeStackError(RuntimeError):
    """The stack did not come up (no session, no servos, torque refused)."""


def firmware_params(scenario: Scenario) -> list[tuple[int, float]]:
    """SET_PARAM values that describe the scenario's arm and UAV to the firmware.

    A user configures the firmware for the arm it drives; the simulator does the same, so the
    firmware's model of the arm is the configured one, not the simulator's truth: every
    ``[arm]`` parameter SET_PARAM takes with torque on (the generated mapping; the servo
    settings, torque-off only, are the virtual servos' as built), the payload as the
    firmware is told it (``[arm] m3_told_kg``), then the UAV, the joint speed limits the
    scenario flies with and ``[sim] payload_source``.
    """
    told = replace(scenario.arm, m3_kg=told_m3_kg(scenario))
    arm = m.param_values(m.PARAM_FIELDS["arm"], told, policy="any_time")
    u = scenario.uav
    p = m.ParamId
    values: list[tuple[int, float]] = [
        (p.UAV_MASS_KG, u.mass_kg),
        (p.UAV_JXX_KGM2, u.inertia_kgm2[0]), (p.UAV_JYY_KGM2, u.inertia_kgm2[1]),
        (p.UAV_JZZ_KGM2, u.inertia_kgm2[2]),
        (p.J1_MAX_VEL_RAD_S, scenario.sim.joint_max_speed_rad_s),
        (p.J2_MAX_VEL_RAD_S, scenario.sim.joint_max_speed_rad_s),
        (p.J1_MAX_ACCEL_RAD_S2, scenario.sim.joint_max_accel_rad_s2),
        (p.J2_MAX_ACCEL_RAD_S2, scenario.sim.joint_max_accel_rad_s2),
        (p.PAYLOAD_SOURCE, int(m.PayloadSource[scenario.sim.payload_source.upper()])),
    ]
    return arm + [(int(pid), float(v)) for pid, v in values]


def payload_command(
    event: PayloadEvent, told_kg: float, before_kg: float, fw_t_us: int | None, delay_us: int
) -> m.PayloadEvent:
    """Return the PAYLOAD_EVENT announcing ``event``: at firmware ``fw_t_us``, else after a delay.

    A pick-up is a payload from none, a release none from one; anything else (the told
    payload changes, or stays what it was, as when the firmware is told 0 kg) a change.
    """
    if told_kg > 0.0 and before_kg == 0.0:
        kind = m.PayloadEventKind.PICK_UP
    elif told_kg == 0.0 and before_kg > 0.0:
        kind = m.PayloadEventKind.RELEASE
    else:
        kind = m.PayloadEventKind.CHANGE
    if fw_t_us is None:
        timing, t = m.PayloadTiming.AFTER_DELAY, max(0, delay_us)
    else:
        timing, t = m.PayloadTiming.AT_TIME, fw_t_us
    return m.PayloadEvent(t_us=t, timing=timing, kind=kind, mass_kg=told_kg,
                          radius_m=event.radius_m)


@dataclass
class Mission:
    """Sends the scenario's arm moves through the daemon's link at their times."""

    moves: list[JointMove | CartesianMove]
    params: list[tuple[int, float]]
    start_theta_rad: tuple[float, float]
    # Payload pick-ups and releases: the mission commands the gripper, so it tells the
    # firmware ahead (notice_us) what it will pick up, as far as it knows (told_kg: the
    # payload after each event; told0_kg: at the start).
    payloads: list[PayloadEvent] = field(default_factory=list)
    told_kg: list[float] = field(default_factory=list)
    told0_kg: float = 0.0
    notice_us: int = 0
    next_payload: int = 0
    torque_sent: bool = False
    next_move: int = 0
    target_rad: list[float] = field(default_factory=list)
    refused: int = 0
    # One line per command the firmware did not accept: when it was sent, what, the outcome.
    refusals: list[str] = field(default_factory=list)
    pending: dict[int, str] = field(default_factory=dict)

    def update(self, loop: DaemonLoop, t_us: int) -> None:
        """Send what is due: parameters and torque once the session is up, then the moves."""
        link = loop.link
        for result in loop.command_results:
            if result.seq in self.pending:
                name = self.pending.pop(result.seq)
                if result.outcome is not Outcome.ACKED:
                    self.refused += 1
                    why = result.outcome.name
                    if result.nack_code is not None:
                        why += f" {_nack_name(result.nack_code)} (detail {result.nack_detail})"
                    self.refusals.append(
                        f"{name} sent at t = {result.sent_us * 1e-6:g} s not accepted: {why}"
                    )
                    loop.event(t_us, "mission", f"{name} not accepted: {result.outcome.name}")
        loop.command_results.clear()
        if not link.is_up:
            return
        if not self.torque_sent:
            for pid, value in self.params:
                self._send(link, m.SetParam(param_id=pid, value=value), t_us)
            self._send(link, m.Torque(enable=1), t_us)
            self.torque_sent = True
            self.target_rad = list(self.start_theta_rad)
            return
        while (self.next_payload < len(self.payloads)
               and self.payloads[self.next_payload].t_s * 1e6 - self.notice_us <= t_us):
            k = self.next_payload
            event = self.payloads[k]
            self.next_payload += 1
            at_us = round(event.t_s * 1e6)
            before = self.told_kg[k - 1] if k > 0 else self.told0_kg
            fw_t = link.host_to_fw_us(at_us) if at_us > t_us else None
            self._send(link, payload_command(event, self.told_kg[k], before, fw_t, at_us - t_us),
                       t_us)  # fmt: skip
        while self.next_move < len(self.moves) and self.moves[self.next_move].t_s * 1e6 <= t_us:
            move = self.moves[self.next_move]
            self.next_move += 1
            duration = 0.0 if move.duration_s is None else move.duration_s
            if isinstance(move, JointMove):
                if move.theta1_rad is not None:
                    self.target_rad[0] = move.theta1_rad
                if move.theta2_rad is not None:
                    self.target_rad[1] = move.theta2_rad
                msg: m.Message = m.SetJointTarget(joint_angle_rad=tuple(self.target_rad),
                                                  duration_s=duration, max_speed_rad_s=0.0)
            else:
                msg = m.SetCartesianTarget(point_m_m=tuple(move.target_m_m),
                                           ik_branch=m.IkBranch.NEAREST,
                                           duration_s=duration, max_speed_rad_s=0.0)
            self._send(link, msg, t_us)

    def _send(self, link: Any, msg: m.Message, t_us: int) -> None:
        seq = link.send_command(msg, t_us)
        self.pending[seq] = _describe(msg)


def _describe(msg: m.Message) -> str:
    if isinstance(msg, m.SetJointTarget):
        j1, j2 = (math.degrees(a) for a in msg.joint_angle_rad)
        return f"{msg.NAME} (joint 1 {j1:.6g} deg, joint 2 {j2:.6g} deg)"
    if isinstance(msg, m.SetCartesianTarget):
        x, y, z = msg.point_m_m
        return f"{msg.NAME} ([{x:g}, {y:g}, {z:g}] m)"
    if isinstance(msg, m.SetParam):
        return f"{msg.NAME} (param {msg.param_id} = {msg.value:g})"
    if isinstance(msg, m.PayloadEvent):
        return f"{msg.NAME} ({msg.kind.name} {msg.mass_kg:g} kg, {msg.timing.name} {msg.t_us})"
    return msg.NAME


def _nack_name(code: int) -> str:
    try:
        return m.NackCode(code).name
    except ValueError:
        return f"code {code}"


def _setpoint(world: World) -> AttitudeSetpoint:
    c = world.latest_command
    return AttitudeSetpoint(world.t_us, c.roll_rad, c.pitch_rad, c.yaw_rad, c.thrust_n)


def _state(world: World) -> UavStateEstimate | None:
    est = world.latest_estimate
    if est is None:
        return None
    ref = world.reference()
    return UavStateEstimate(
        t_us=round(est.t_s * 1e6), pos_w_m=est.pos_w_m, vel_w_mps=est.vel_w_mps,
        roll_rad=est.roll_rad, pitch_rad=est.pitch_rad, yaw_rad=est.yaw_rad,
        ref_pos_w_m=ref.pos_w_m, ref_yaw_rad=ref.yaw_rad, ref_vel_w_mps=ref.vel_w_mps,
    )


class AdderBridge:
    """Both sides of the flight-stack seam in the simulator.

    At each control cycle of the world (before its pipeline runs) it hands the daemon's
    adapter the position controller's last output and the latest state estimate, and puts
    the daemon's last published correction into the world's adder and mass parameter.
    """

    def __init__(self, flight_stack: SimFlightStack) -> None:
        self.flight_stack = flight_stack

    def __call__(self, world: World) -> None:
        """Exchange inputs and the correction with the daemon's adapter."""
        now = world.t_us
        if world.control_cycles > 0:
            self.flight_stack.submit_setpoint(_setpoint(world), now)
        state = _state(world)
        if state is not None:
            self.flight_stack.submit_state(state, now)
        out = self.flight_stack.latest_output()
        if out is None or now - out.t_us > 50_000:
            world.set_correction(0.0, 0.0, 0.0)
            return
        world.set_correction(out.roll_rad, out.pitch_rad, out.yaw_rad, out.thrust_n)
        world.set_position_offset(out.offset_w_m)
        if math.isfinite(out.mass_kg):
            world.set_mass_parameter(out.mass_kg)


StepFactory = Callable[[World, Scenario], CorrectionStep]


def _default_step(world: World, scenario: Scenario) -> CorrectionStep:
    return make_corrector("none")  # no correction, and no mass parameter (none configured)


def fly(
    scenario: Scenario,
    *,
    duration_s: float | None = None,
    seed: int = 0,
    compensation: str = "none",
    eval_from_s: float = 0.0,
    step_factory: StepFactory | None = None,
    log_dir: Path | None = None,
    flight_stack: str = "sim",
    mavlink_mode: str = "proxy",
    tlog: Path | None = None,
) -> FlightResult:
    """Fly ``scenario`` with the whole stack and return the outcome.

    Parameters
    ----------
    step_factory
        Builds the daemon's correction step for this world (the compensation method);
        None: zero corrections (``none``).
    log_dir
        Where the daemon writes its flight log (no log when None).
    flight_stack
        ``sim``: the in-process adder; ``mavlink``: the world as a MAVLink vehicle on loopback
        UDP and the daemon's MAVLink adapter (:mod:`uavarm.sim.wholestack.mavlink_stack`).
    mavlink_mode
        With ``mavlink``: ``proxy`` (the simulated offboard application's setpoints,
        corrected by the daemon) or ``hold`` (the daemon holds position itself).
    tlog
        With ``mavlink``: record the vehicle's MAVLink traffic here (pymavlink's tlog).
    """
    if flight_stack not in ("sim", "mavlink"):
        raise ValueError(f"flight stack must be sim or mavlink, not {flight_stack!r}")
    duration = scenario.duration_s if duration_s is None else duration_s
    if not duration > 0.0:
        raise ValueError("duration must be positive")
    world = World(scenario, seed)
    recorder = Recorder()
    rig = None
    adapter: Any
    if flight_stack == "mavlink":
        from uavarm.sim.wholestack.mavlink_stack import MavlinkRig

        rig = MavlinkRig(world, mavlink_mode, tlog)
        adapter = rig.flight_stack
    else:
        adapter = SimFlightStack()
        world.on_control(AdderBridge(adapter))
    world.on_control(recorder)
    firmware = FirmwareProcess.start(lockstep=True)
    loop: DaemonLoop | None = None
    t0 = time.perf_counter()
    try:
        stack = LockstepStack(world, firmware)
        step = (step_factory or _default_step)(world, scenario)
        config = DaemonConfig(port=firmware.host_link_path)
        loop = build_loop(config, opener=lambda: SerialTransport(firmware.host_link_path),
                          flight_stack=adapter, step=step, log_dir=log_dir,
                          write_log=log_dir is not None,
                          clock=lambda: world.t_us)
        if loop.log is not None:
            loop.log.update_meta(scenario=scenario.name, seed=seed, compensation=compensation,
                                 mass_parameter_kg=world.mass_parameter_kg)
        payloads = sorted(
            (e for e in scenario.maneuvers if isinstance(e, PayloadEvent)), key=lambda e: e.t_s
        )
        mission = Mission(
            joint_moves(scenario, seed), firmware_params(scenario), scenario.start_theta_rad,
            payloads, [told_payload_kg(scenario, e.mass_kg, e.told_kg) for e in payloads],
            told_m3_kg(scenario), round(scenario.sim.payload_notice_s * 1e6),
        )  # fmt: skip
        end_us = round(duration * 1e6)
        t_us = 0
        while t_us < end_us:
            t_us += DAEMON_PERIOD_US
            stack.advance_to(t_us)
            if rig is not None:
                rig.before_cycle(t_us)
            loop.poll_link(t_us)
            mission.update(loop, t_us)
            loop.cycle(t_us)
            if rig is not None:
                rig.after_cycle()
            if t_us > SESSION_TIMEOUT_US and not loop.link.is_up:
                raise WholeStackError("the daemon never opened a session with the firmware")
        wall = time.perf_counter() - t0
    finally:
        if loop is not None:
            close_loop(loop, "flight ended", clock=lambda: world.t_us)
        firmware.stop()
        if rig is not None:
            rig.close()
    series = recorder.series()
    return FlightResult(
        scenario=scenario.name, seed=seed, mode="whole-stack", compensation=compensation,
        duration_s=duration, physics_rate_hz=scenario.sim.physics_rate_hz,
        summary=summarize(series, eval_from_s), series=series, wall_s=wall,
        goal_write_errors=0, rejected_moves=mission.refused, rejected=tuple(mission.refusals),
    )

