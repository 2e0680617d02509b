"""The loopback against the native firmware build on a pty, with virtual servos (SIL).

A short run with damage both ways: nothing lost, nothing executed twice, the garbage seen by
both decoders, every deliberately invalid command refused with its code. Skipped when the
native build is missing or older than the schema (``make native``).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavarm.commands.loopback import sil_target
from uavarm.host.link.ports import serial_opener
from uavarm.host.loopback.runner import LoopbackOptions, run_loopback

REPO = Path(__file__).resolve().parents[2]
PROGRAM = REPO / ".pio" / "build" / "native" / "program"
SCHEMA = REPO / "protocol" / "schema.toml"
pytestmark = pytest.mark.skipif(
    not PROGRAM.is_file() or PROGRAM.stat().st_mtime < SCHEMA.stat().st_mtime,
    reason="native firmware not built, or older than protocol/schema.toml (make native)",
)


def test_loopback_with_garbage_loses_and_duplicates_nothing() -> None:
    # Under test: the protocol against damaged bytes. Three processes on a loaded 2-core
    # machine can also stall each other for longer than the 250 ms heartbeat timeout or the
    # 180 ms retry budget: the firmware's heartbeat timeout, the host's link timeouts and the
    # retry budget get slack here (the CLI's defaults are the deployed values).
    options = LoopbackOptions(count=500, garbage_rate=0.002, seed=7, command_retries=40,
                              heartbeat_timeout_ms=3000, link_slack_ms=3000)  # fmt: skip
    with sil_target() as path:
        report = run_loopback(serial_opener(path), options)
    c = report.commands
    why = f"notes {report.notes}, mismatches {c.mismatches}, link {report.link}"
    assert c.sent == 500 and c.acked + c.nacked == 500, why
    assert c.lost == 0 and c.unanswered == 0, why
    assert c.duplicated == 0 and c.duplicated_trajectories == 0, why  # observed, not assumed
    assert c.motion_acks > 0 and c.readback_checks > 100 and c.readback_mismatches == 0
    # The garbage reached both decoders and both resynchronised.
    assert report.firmware["rx_bad_crc"] + report.firmware["rx_cobs_error"] > 0
    assert report.host_decoder["bad_crc"] > 0
    assert report.crc_errors > 0 and report.resyncs > 0
    assert report.retries > 0 and report.firmware["rx_duplicates"] <= report.retries
    # Commands built to be refused came back refused with their code (a fault latching
    # under a loaded machine may turn some into SERVO_FAULT, which the report tells apart).
    assert c.expected_nacks > 30
    assert c.expected_nacks_received >= c.expected_nacks - c.fault_refusals, why
    assert c.unexpected_acks == 0 and c.unexpected_nacks == 0 and c.wrong_nack_codes == 0, why


def test_cli_prints_one_json_object_with_the_issue_keys() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "uavarm", "loopback", "--sil", "--count", "150",
         "--garbage", "0.002", "--json", "--seed", "3", "--retries", "40",
         "--heartbeat-timeout-ms", "3000", "--link-slack-ms", "3000"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode in (0, 1) and out.stdout, out.stderr
    data = json.loads(out.stdout)
    for key in ("sent", "acked", "nacked", "lost", "duplicated", "crc_errors", "resyncs",
                "rtt_ms_p50", "rtt_ms_p99"):  # fmt: skip
        assert key in data
    assert data["sent"] == 150 and data["lost"] == 0 and data["duplicated"] == 0, data["notes"]
    assert data["injected"]["host_to_fw"]["damaged_fraction"] > 0
    assert out.returncode == (0 if data["ok"] else 1)


def test_cli_says_why_when_there_is_no_board() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "uavarm", "loopback", "--port", "/dev/nonexistent-board",
         "--count", "5", "--connect-timeout", "1"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 1  # it ran and the link did not come up (docs/cli.md)
    assert "handshake" in out.stderr and "open failures" in out.stderr
