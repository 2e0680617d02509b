import json
import mmap
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from uavarm.host.log import STREAMS, FlightLogWriter, new_flight_dir, read_log
from uavarm.host.log.format import format_row


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _uav_row(t_us: int, x: float = 0.0) -> list[object]:
    return [t_us, x, 2.0, 3.0, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03, 1.0, 2.0, 3.0, 0.5, 0, 0, 0]


def test_round_trip_every_stream(tmp_path: Path) -> None:
    d = new_flight_dir(tmp_path)
    with FlightLogWriter(d, meta={"port": "loop://"}) as w:
        w.append("uav_state", _uav_row(10, x=1.0 / 3.0))
        w.append("wrench", [20, 1, 0.1, -0.2, -4.9, 0.01, 0.02, -0.03, 0.0, 0.0, -0.1])
        w.append("joint_state", [30, 123456789012] + [0.5] * 14)
        w.append("preview", [40, 7, 50, 10000, 3, 1, 2, 3, 4, 5, 6])
        w.append("correction", [60, "thesis", 0.01, -0.02, 0.0, 0, 0, 0, 2.5, 0.0, "active"])
        w.event(70, "link", 'up: fw "1.0", boot 7\nsecond line')
        w.append("link", [80, "up", 1, 2, 3, 4, 5, 6, 100.0, 900.0, -1.5e9, 12.5])
    log = read_log(d)
    assert log.problems == ()
    assert log.closed_cleanly
    assert log.meta["flight"]["port"] == "loop://"
    assert log.meta["closed"]["rows"]["uav_state"] == 1
    assert log["uav_state"]["pos_w_m_x"][0] == 1.0 / 3.0  # exact double round trip
    assert log["uav_state"]["t_us"].dtype == np.int64
    assert log["joint_state"]["fw_t_us"][0] == 123456789012
    assert log["wrench"]["source"][0] == 1
    assert log["correction"]["method"][0] == "thesis"
    assert log["events"]["text"][0] == 'up: fw "1.0", boot 7\nsecond line'
    assert log["link"]["clock_offset_us"][0] == -1.5e9
    for name, schema in STREAMS.items():
        header = (d / schema.file_name).read_text().splitlines()[0]
        assert header.split(",") == list(schema.column_names), name


def test_identification_columns_are_exactly_the_agreed_ones() -> None:
    assert STREAMS["uav_state"].column_names == (
        "t_us", "pos_w_m_x", "pos_w_m_y", "pos_w_m_z", "vel_w_mps_x", "vel_w_mps_y",
        "vel_w_mps_z", "roll_rad", "pitch_rad", "yaw_rad", "ref_pos_w_m_x", "ref_pos_w_m_y",
        "ref_pos_w_m_z", "ref_yaw_rad", "ref_vel_w_mps_x", "ref_vel_w_mps_y", "ref_vel_w_mps_z",
    )  # fmt: skip
    assert STREAMS["wrench"].column_names == (
        "t_us", "source", "force_b_n_x", "force_b_n_y", "force_b_n_z", "torque_b_nm_x",
        "torque_b_nm_y", "torque_b_nm_z", "com_b_m_x", "com_b_m_y", "com_b_m_z",
    )  # fmt: skip
    assert STREAMS["correction"].column_names == (
        "t_us", "method", "roll_rad", "pitch_rad", "yaw_rad", "offset_w_m_x", "offset_w_m_y",
        "offset_w_m_z", "mass_kg", "thrust_n", "status",
    )  # fmt: skip
    assert STREAMS["events"].column_names == ("t_us", "kind", "text")
    assert STREAMS["joint_state"].column_names[:2] == ("t_us", "fw_t_us")


def test_bad_rows_are_refused_with_a_clear_error(tmp_path: Path) -> None:
    with FlightLogWriter(tmp_path / "f") as w:
        with pytest.raises(ValueError, match="expected 17 values"):
            w.append("uav_state", [1, 2, 3])
        with pytest.raises(ValueError, match="t_us: expected an integer"):
            w.append("events", [float("nan"), "x", "y"])
        with pytest.raises(ValueError, match="force_b_n_x: expected a number"):
            w.append("wrench", [1, 0, "a", 0, 0, 0, 0, 0, 0, 0, 0])
        with pytest.raises(KeyError):
            w.append("no_such_stream", [1])
        assert w.rows("uav_state") == 0


def test_never_overwrites_an_existing_log(tmp_path: Path) -> None:
    FlightLogWriter(tmp_path / "f").close()
    with pytest.raises(FileExistsError):
        FlightLogWriter(tmp_path / "f")
    first = new_flight_dir(tmp_path)
    first.mkdir()
    assert new_flight_dir(tmp_path) != first


def test_rows_reach_the_file_within_the_flush_interval(tmp_path: Path) -> None:
    clock = FakeClock()
    w = FlightLogWriter(tmp_path / "f", clock=clock, flush_interval_s=0.1)
    path = tmp_path / "f" / "uav_state.csv"
    w.append("uav_state", _uav_row(1))
    assert len(path.read_text().splitlines()) == 1  # header only: buffered
    clock.t = 0.099
    assert not w.maybe_flush()
    clock.t = 0.1
    assert w.maybe_flush()
    assert len(path.read_text().splitlines()) == 2
    w.close()


def test_flush_thread_flushes_without_appends(tmp_path: Path) -> None:
    w = FlightLogWriter(tmp_path / "f", flush_interval_s=0.05)
    w.start_flush_thread()
    w.append("uav_state", _uav_row(1))
    path = tmp_path / "f" / "uav_state.csv"
    deadline = time.monotonic() + 5.0
    while len(path.read_text().splitlines()) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(path.read_text().splitlines()) == 2
    w.close()


def test_row_count_triggers_an_early_flush(tmp_path: Path) -> None:
    w = FlightLogWriter(tmp_path / "f", clock=FakeClock(), flush_rows=10)
    for i in range(10):
        w.append("uav_state", _uav_row(i))
    assert len((tmp_path / "f" / "uav_state.csv").read_text().splitlines()) == 11
    w.close()


_CHILD = textwrap.dedent(
    """
    import mmap, struct, sys
    from uavarm.host.log import FlightLogWriter

    now = [0.0]
    w = FlightLogWriter(sys.argv[1], clock=lambda: now[0], flush_interval_s=0.1)
    with open(sys.argv[2], "r+b") as fh:
        shared = mmap.mmap(fh.fileno(), 8)
        i = 0
        while True:
            now[0] = i * 0.001  # one row per virtual millisecond
            w.append("uav_state", [i * 1000] + [float(i)] * 16)
            shared[:8] = struct.pack("<q", i)
            i += 1
    """
)


def test_killed_writer_loses_at_most_the_last_100_ms(tmp_path: Path) -> None:
    shared_path = tmp_path / "progress"
    shared_path.write_bytes(struct.pack("<q", -1))
    log_dir = tmp_path / "flight"
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(log_dir), str(shared_path)])
    try:
        with shared_path.open("r+b") as fh:
            shared = mmap.mmap(fh.fileno(), 8)
            deadline = time.monotonic() + 30.0
            # Let it run past several flush intervals of virtual time.
            while struct.unpack("<q", shared[:8])[0] < 2000 and time.monotonic() < deadline:
                time.sleep(0.01)
            os.kill(child.pid, signal.SIGKILL)
            child.wait(timeout=10)
            last_appended = struct.unpack("<q", shared[:8])[0]
    finally:
        if child.poll() is None:
            child.kill()
    assert last_appended >= 2000
    log = read_log(log_dir)
    assert not log.closed_cleanly
    assert json.loads((log_dir / "meta.json").read_text())["closed"] is None
    t_us = log["uav_state"]["t_us"]
    on_disk = len(t_us)
    # Whole rows, in order, nothing skipped: the file is an exact prefix of what was appended.
    np.testing.assert_array_equal(t_us, np.arange(on_disk) * 1000)
    assert log["uav_state"].bad_rows == 0
    # The row appended just after last_appended may exist too (killed before the mmap store).
    lost_ms = last_appended - (on_disk - 1)
    assert -1 <= lost_ms <= 100


def test_format_row_is_exact_for_doubles() -> None:
    line = format_row(STREAMS["events"], [1, "plain", " padded "])
    assert line == '1,plain," padded "\n'
