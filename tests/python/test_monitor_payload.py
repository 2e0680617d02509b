"""``uavarm monitor`` shows the payload: from a live link's store and from a daemon's log."""

from __future__ import annotations

import math
from pathlib import Path

from rich.console import Console

from uavarm.host.cycle import PayloadInfo
from uavarm.host.daemon import records
from uavarm.host.daemon.monitor import payload_pairs, render, view_from_tail
from uavarm.host.log.tail import LogTail
from uavarm.host.log.writer import FlightLogWriter
from uavarm.protocol import messages as m


class _Clock:
    def __call__(self) -> int:
        return 0


def _info() -> PayloadInfo:
    return PayloadInfo(
        t_us=2_000_000, source=int(m.PayloadSource.ESTIMATED_WHEN_CONFIDENT), in_use_kg=0.398,
        in_use_radius_m=0.0, configured_kg=0.28, rev=5, changes=3, events_applied=1,
        last_change_us=1_500_000, last_event_kind=int(m.PayloadEventKind.PICK_UP),
        events_pending=1, next_event_us=3_000_000, next_event_kg=0.0, estimate_kg=0.401,
        estimate_sigma_kg=0.004, estimate_state=int(m.PayloadEstimateState.UPDATING),
        estimate_confident=True, estimate_samples=12, estimate_restarts=0, hold_sin_theta2=0.57,
        next_event_kind=int(m.PayloadEventKind.RELEASE),
    )  # fmt: skip


def test_the_payload_lines_say_use_told_estimate_and_next() -> None:
    pairs = dict(payload_pairs(0.398, 0.28, (0.401, 0.004, 3, True, 0.57), (1.0, 0.0), 1,
                               "estimated_when_confident"))  # fmt: skip
    assert pairs["payload in use"] == "0.398 kg (estimated_when_confident)"
    assert pairs["configured (told)"] == "0.280 kg"
    assert pairs["estimate"] == "0.401 +- 0.004 kg, updating, confident, |sin theta2| 0.57"
    assert pairs["next change"] == "0.000 kg at +1.00 s"
    assert dict(payload_pairs(0.0, 0.0, (0.0, 0.3, 2, False, 0.0), None, 0))[
        "next change"] == "none pending"  # fmt: skip


def test_monitor_on_a_log_shows_the_payload_and_the_thrust_addition(tmp_path: Path) -> None:
    w = FlightLogWriter(tmp_path / "f", clock=_Clock())
    w.append("payload", records.payload_row(_info()))
    w.append("correction", [2_000_000, "feedforward", 0.0, 0.0, 0.0, 0, 0, 0, 3.183, 3.92,
                            "active"])  # fmt: skip
    w.flush()
    tail = LogTail(tmp_path / "f")
    tail.poll()
    view = view_from_tail(tail, (), 2_000_000)
    pairs = dict(view.payload)
    assert pairs["payload in use"].startswith("0.398 kg")
    assert pairs["estimate"].startswith("0.401 +- 0.004 kg, updating, confident")
    assert pairs["next change"] == "0.000 kg at +1.00 s"
    assert dict(view.correction)["thrust addition [N]"] == "3.92"
    console = Console(record=True, width=120)
    console.print(render(view))
    assert "payload in use" in console.export_text()
    w.close()
    assert not math.isnan(float(records.payload_row(_info())[10]))
