import pytest

from uavarm.host.link.commands import CommandTracker, Outcome


def test_retry_reuses_the_frame_then_times_out() -> None:
    tr = CommandTracker(timeout_us=50, max_retries=2)
    tr.add(7, 0x06, "TORQUE", b"frame-7", now_us=0)
    assert tr.due(49) == ([], [])
    resend, failed = tr.due(50)
    assert [(r.seq, r.frame) for r in resend] == [(7, b"frame-7")] and failed == []
    resend, _ = tr.due(100)
    assert len(resend) == 1 and tr.retries == 2
    resend, failed = tr.due(150)
    assert resend == [] and len(failed) == 1
    assert failed[0].outcome is Outcome.TIMED_OUT and failed[0].attempts == 3
    assert len(tr) == 0


def test_answers_match_sequence_and_id() -> None:
    tr = CommandTracker()
    tr.add(1, 0x03, "SET_JOINT_TARGET", b"a", 0)
    tr.add(2, 0x05, "STOP", b"b", 10)
    assert tr.answer(1, 0x05, 20) is None  # same sequence, other command: not ours
    nack = tr.answer(2, 0x05, 30, nack_code=8, nack_detail=1)
    assert nack is not None and nack.outcome is Outcome.NACKED and nack.nack_code == 8
    ack = tr.answer(1, 0x03, 40)
    assert ack is not None and ack.outcome is Outcome.ACKED and ack.rtt_us == 40
    assert tr.answer(1, 0x03, 50) is None and tr.late_answers == 2
    tr.add(3, 1, "X", b"", 0)
    with pytest.raises(ValueError, match="still pending"):
        tr.add(3, 1, "X", b"", 0)


def test_link_loss_ends_everything_pending() -> None:
    tr = CommandTracker()
    tr.add(1, 0x06, "TORQUE", b"a", 0)
    tr.add(2, 0x06, "TORQUE", b"b", 0)
    lost = tr.drop_all(99)
    assert {r.seq for r in lost} == {1, 2} and all(r.outcome is Outcome.LINK_LOST for r in lost)
    assert tr.due(10**9) == ([], [])


def test_an_answer_to_a_later_frame_resends_an_unanswered_copy_at_once() -> None:
    """The firmware answers in the order frames were written: an answer to 11 while 10 has
    none means 10's frame or its answer was lost; 10 goes again now, long before its timeout,
    and 12 (written after 11) is left alone."""
    tr = CommandTracker(timeout_us=50_000, max_retries=3)
    for seq in (10, 11, 12):
        tr.add(seq, 0x06, "TORQUE", f"frame-{seq}".encode(), now_us=0)
    assert tr.answer(11, 0x06, 100) is not None
    resend = tr.passed(11, newest_seq=12, now_us=100)
    assert [(r.seq, r.frame) for r in resend] == [(10, b"frame-10")]
    assert tr.retries == 1 and tr.fast_resends == 1
    # 12's answer says nothing about 10's second copy, written after 12.
    assert tr.answer(12, 0x06, 150) is not None
    assert tr.passed(12, newest_seq=12, now_us=150) == []
    # An answer to a frame written after the second copy (a HEARTBEAT, 13): that copy is lost too.
    assert [r.seq for r in tr.passed(13, newest_seq=13, now_us=200)] == [10]
    ack = tr.answer(10, 0x06, 250)
    assert ack is not None and ack.outcome is Outcome.ACKED and ack.attempts == 3
    assert tr.due(10**9) == ([], []) and tr.retries == 2 and tr.fast_resends == 2


def test_resends_at_once_keep_the_retry_limit_and_the_timeout_ends_the_command() -> None:
    tr = CommandTracker(timeout_us=50, max_retries=1)
    tr.add(5, 0x06, "TORQUE", b"f", now_us=0)
    assert [r.seq for r in tr.passed(6, newest_seq=6, now_us=1)] == [5]
    assert tr.passed(7, newest_seq=7, now_us=2) == []  # out of retries: no third copy
    resend, failed = tr.due(52)
    assert resend == [] and [f.outcome for f in failed] == [Outcome.TIMED_OUT]
    assert failed[0].attempts == 2


def test_a_timeout_resend_moves_the_horizon_and_sequences_wrap() -> None:
    tr = CommandTracker(timeout_us=50, max_retries=5)
    tr.add(0xFFFF, 0x06, "TORQUE", b"f", now_us=0)
    assert tr.passed(0xFFFE, newest_seq=0xFFFF, now_us=1) == []  # written before it
    assert [r.seq for r in tr.passed(0x0000, newest_seq=0, now_us=2)] == [0xFFFF]  # after
    resend, _ = tr.due(60, newest_seq=3)  # the next copy after a timeout, with 1..3 sent
    assert [r.seq for r in resend] == [0xFFFF]
    assert tr.passed(2, newest_seq=3, now_us=61) == []  # 2 was written before that copy
    assert [r.seq for r in tr.passed(4, newest_seq=4, now_us=62)] == [0xFFFF]
