from pathlib import Path

import pytest

from uavarm.cli import main
from uavarm.host.log import FlightLogWriter


def _flight(tmp_path: Path) -> Path:
    d = tmp_path / "flight"
    with FlightLogWriter(d) as w:
        w.event(0, "start", "daemon started")
        for i in range(101):  # 1 s at 100 Hz
            t = i * 10_000
            w.append("uav_state", [t] + [0.01 * i] * 16)
            w.append("wrench", [t, 1, 0, 0, -4.9, 0, 0.01, 0, 0, 0, -0.1])
            w.append("wrench", [t, 0, 0, 0, -4.9, 0, 0.01, 0, 0, 0, -0.1])
            w.append("joint_state", [t, t + 5] + [0.1] * 14)
            w.append("correction", [t, "thesis", 0.01, 0, 0, 0, 0, 0, 2.0, 0.0, "active"])
        w.event(500_000, "link", "down: read error")
        w.event(800_000, "link", "up: boot 2")
    return d


def test_log_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", str(_flight(tmp_path))]) == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.strip()}
    assert lines["uav_state"][1:5] == ["101", "101", "1.000", "100.00"]
    assert lines["wrench"][1:3] == ["202", "101"]
    assert "link x2" in out and "start x1" in out
    assert "down: read error" in out


def test_log_info_bad_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", str(tmp_path / "missing")]) == 2  # an input error
    assert "not a flight log directory" in capsys.readouterr().err


def test_log_plot(tmp_path: Path) -> None:
    out = tmp_path / "plot.png"
    assert main(["log", "plot", str(_flight(tmp_path)), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 10_000
