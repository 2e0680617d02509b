"""Accounting of a loopback run: lost, duplicated (from the firmware's side), expected NACKs."""

import numpy as np
import pytest

from uavarm.host.link.commands import CommandResult, Outcome
from uavarm.host.loopback.ledger import Ledger
from uavarm.host.loopback.mix import CommandMix, CommandSpec, FirmwareModel, Planned, f32
from uavarm.protocol.messages import (
    PARAMS,
    GetParam,
    NackCode,
    ParamValue,
    SetJointTarget,
    SetParam,
    Stop,
    Torque,
)


def mix(torque_on: bool = True) -> CommandMix:
    model = FirmwareModel({p.id: f32(p.default) for p in PARAMS}, torque_on=torque_on)
    return CommandMix(model, np.random.default_rng(0))


def spec(kind: str, msg: object) -> CommandSpec:
    return CommandSpec(kind, msg, False, frozenset(), frozenset())  # type: ignore[arg-type]


def answer(p: Planned, seq: int, outcome: Outcome, code: int | None = None, detail: int = 0,
           done_us: int = 1_500, attempts: int = 1) -> CommandResult:  # fmt: skip
    name = p.spec.message.NAME
    nack_detail = detail if code is not None else None
    return CommandResult(seq, p.spec.message.MSG_ID, name, outcome, attempts, 1_000, done_us,
                         code, nack_detail)  # fmt: skip


def test_counts_acks_nacks_lost_and_round_trips() -> None:
    m, ledger = mix(), Ledger()
    a = m.commit(spec("get_param", GetParam(0x02)))
    b = m.commit(spec("stop", Stop(0)))
    c = m.commit(spec("get_param_unknown", GetParam(0x99)))
    d = m.commit(spec("stop", Stop(1)))
    for seq, p in enumerate((a, b, c, d), start=10):
        ledger.sent(p, seq, "mix")
    ledger.result(answer(a, 10, Outcome.ACKED, done_us=2_000))
    ledger.result(answer(b, 11, Outcome.ACKED, done_us=3_000, attempts=3))
    ledger.result(answer(c, 12, Outcome.NACKED, NackCode.UNKNOWN_PARAM, 0x99, done_us=4_000))
    ledger.result(answer(d, 13, Outcome.TIMED_OUT, done_us=9_000, attempts=9))
    s = ledger.summary()
    assert (s.sent, s.acked, s.nacked, s.lost, s.unanswered) == (4, 2, 1, 1, 0)
    assert s.expected_nacks == s.expected_nacks_received == 1
    assert s.nack_codes == {"UNKNOWN_PARAM": 1}
    assert s.rtt_ms_p50 == pytest.approx(2.0) and s.rtt_ms_max == pytest.approx(3.0)
    assert s.attempts_max == 9


def test_a_command_never_answered_counts_as_lost() -> None:
    m, ledger = mix(), Ledger()
    ledger.sent(m.commit(spec("stop", Stop(0))), 5, "mix")
    s = ledger.summary()
    assert s.lost == 1 and s.unanswered == 1


def test_a_second_param_value_for_one_command_is_a_duplicate_execution() -> None:
    m, ledger = mix(), Ledger()
    p = m.commit(spec("set_param", SetParam(0x05, 0.75)))
    ledger.sent(p, 7, "mix")
    ledger.param_value(ParamValue(7, 0x05, 0.75, 4, 40))
    ledger.result(answer(p, 7, Outcome.ACKED))
    assert ledger.summary().duplicated == 0
    ledger.param_value(ParamValue(7, 0x05, 0.75, 4, 40))  # executed again
    s = ledger.summary()
    assert s.duplicated == s.duplicated_param_values == 1
    assert s.readback_checks == 1 and s.readback_mismatches == 0


def test_readback_compares_with_the_value_that_must_be_in_force() -> None:
    m, ledger = mix(), Ledger()
    w = m.commit(spec("set_param", SetParam(0x05, 1.5)))
    r = m.commit(spec("get_param", GetParam(0x05)))
    g = m.commit(spec("get_param", GetParam(0x02)))
    for seq, p in ((1, w), (2, r), (3, g)):
        ledger.sent(p, seq, "mix")
        ledger.result(answer(p, seq, Outcome.ACKED))
    ledger.param_value(ParamValue(1, 0x05, 1.5, 4, 40))
    ledger.param_value(ParamValue(2, 0x05, 0.5, 4, 40))  # the old value: the write got lost
    s = ledger.summary()
    assert s.readback_checks == 2 and s.readback_mismatches == 1 and s.readback_missing == 1


def test_trajectory_counter_beyond_the_motion_acks_is_duplicated() -> None:
    m, ledger = mix(), Ledger()
    moves = [
        m.commit(spec("joint_target", SetJointTarget((0.2, 3.1), 0.0, 0.0))),
        m.commit(spec("stop", Stop(0))),
        m.commit(spec("torque_on", Torque(1))),
    ]
    for seq, p in enumerate(moves):
        ledger.sent(p, seq, "mix")
        ledger.result(answer(p, seq, Outcome.ACKED))
    ledger.trajectory_ids(65534, 1)  # wraps: 3 increments
    s = ledger.summary()
    assert s.trajectory_id_delta == 3 and s.motion_acks == 3 and s.duplicated == 0
    ledger.trajectory_ids(65534, 2)
    assert ledger.summary().duplicated_trajectories == 1


def test_a_lost_motion_command_may_have_run_without_being_a_duplicate() -> None:
    m, ledger = mix(), Ledger()
    p = m.commit(spec("stop", Stop(0)))
    ledger.sent(p, 1, "mix")
    ledger.result(answer(p, 1, Outcome.LINK_LOST))
    ledger.trajectory_ids(10, 11)
    s = ledger.summary()
    assert s.lost == 1 and s.duplicated == 0


def test_unobserved_trajectory_counter_is_reported_as_unknown() -> None:
    s = Ledger().summary()
    assert s.duplicated_trajectories is None and s.trajectory_id_delta is None


def test_unexpected_answers_are_counted_apart_from_expected_nacks() -> None:
    m, ledger = mix(), Ledger()
    ok = m.commit(spec("get_param", GetParam(0x02)))
    bad = m.commit(spec("stop_bad_kind", Stop(7)))
    odd = m.commit(spec("get_param_unknown", GetParam(0x99)))
    for seq, p in ((1, ok), (2, bad), (3, odd)):
        ledger.sent(p, seq, "mix")
    ledger.result(answer(ok, 1, Outcome.NACKED, NackCode.BUSY))
    ledger.result(answer(bad, 2, Outcome.ACKED))
    ledger.result(answer(odd, 3, Outcome.NACKED, NackCode.BAD_VALUE))
    s = ledger.summary()
    assert (s.unexpected_nacks, s.unexpected_acks, s.wrong_nack_codes) == (1, 1, 1)
    assert s.expected_nacks == 2 and s.expected_nacks_received == 0
    assert [x.kind for x in s.mismatches] == ["get_param", "stop_bad_kind", "get_param_unknown"]


def test_refusals_as_a_fault_latches_are_told_apart() -> None:
    m, ledger = mix(), Ledger(fault_window_us=100_000)
    near = m.commit(spec("joint_target", SetJointTarget((0.2, 3.1), 0.0, 0.0)))
    far = m.commit(spec("joint_target", SetJointTarget((0.3, 3.1), 0.0, 0.0)))
    ledger.sent(near, 1, "mix")
    ledger.sent(far, 2, "mix")
    ledger.result(answer(near, 1, Outcome.NACKED, NackCode.SERVO_FAULT, done_us=1_000_000))
    ledger.result(answer(far, 2, Outcome.NACKED, NackCode.SERVO_FAULT, done_us=3_000_000))
    ledger.fault_latched(1_050_000)
    s = ledger.summary()
    assert s.fault_refusals == 1 and s.unexpected_nacks == 1
    assert [x.after_fault for x in s.mismatches] == [True, False]


def test_other_phases_are_summed_apart() -> None:
    m, ledger = mix(), Ledger()
    ledger.sent(m.commit(spec("stop", Stop(0))), 1, "setup")
    p = m.commit(spec("stop", Stop(0)))
    ledger.sent(p, 2, "teardown")
    ledger.result(answer(p, 2, Outcome.ACKED))
    s = ledger.summary()
    assert s.sent == 0 and s.other_phases.sent == 2 and s.other_phases.lost == 1


def test_the_firmware_holding_after_clear_faults_is_not_a_duplicate() -> None:
    m, ledger = mix(), Ledger()
    p = m.commit(spec("stop", Stop(0)))
    ledger.sent(p, 1, "mix")
    ledger.result(answer(p, 1, Outcome.ACKED))
    ledger.trajectory_ids(10, 12)  # the STOP, and the hold after a CLEAR_FAULTS
    assert ledger.summary().duplicated_trajectories == 1
    ledger.firmware_may_hold()
    s = ledger.summary()
    assert s.duplicated_trajectories == 0 and s.firmware_holds == 1
