"""Autopilot logs: the real PX4 ULog of ../shared against pyulog's raw topics, a DataFlash log.

The ULog is ``../shared/px4-logs/px4-quad-sample.ulg`` (a real PX4 quadrotor log; its README
beside it). The DataFlash log is written here with pymavlink's own DataFlash formats.
docs/identification.md's "Fly, then identify" shows ``uavarm identify --uav-only --uav-log``
on the sample: run here.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink import DFReader
from pyulog import ULog

from uavarm.host.log.autopilot import (
    AutopilotLogError,
    as_flight_log,
    detect_format,
    read_autopilot_log,
)
from uavarm.host.log.summary import summarize
from uavarm.sim.experiments.px4log import ned_frd_quat_to_enu_flu_euler

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO.parent / "shared" / "px4-logs" / "px4-quad-sample.ulg"


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


@pytest.fixture(scope="module")
def raw() -> dict[str, dict[str, np.ndarray]]:
    assert SAMPLE.is_file(), f"{SAMPLE}: the shared PX4 log (see its README) is missing"
    ulog = ULog(str(SAMPLE))
    return {d.name: d.data for d in ulog.data_list if d.multi_id == 0}


def test_the_sample_is_a_ulog_and_a_directory_is_a_flight_log(tmp_path: Path) -> None:
    assert detect_format(SAMPLE) == "ulog"
    assert detect_format(tmp_path) == "flight_log"
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a log at all")
    with pytest.raises(AutopilotLogError, match="not a flight log directory"):
        detect_format(junk)


def test_position_and_velocity_are_enu_of_the_raw_ned(raw: dict) -> None:
    log = read_autopilot_log(SAMPLE)
    lp = raw["vehicle_local_position"]
    assert log.format == "ulog" and log.autopilot == "px4"
    assert np.array_equal(log.position.t_us, lp["timestamp"].astype(np.int64))
    p = log.position.values
    assert np.allclose(p[:, 0], lp["y"]) and np.allclose(p[:, 1], lp["x"])  # east, north
    assert np.allclose(p[:, 2], -lp["z"])  # up
    assert np.allclose(p[:, 3], lp["vy"]) and np.allclose(p[:, 4], lp["vx"])
    assert np.allclose(p[:, 5], -lp["vz"])


def test_attitude_is_the_enu_flu_of_the_raw_quaternion(raw: dict) -> None:
    log = read_autopilot_log(SAMPLE)
    att = raw["vehicle_attitude"]
    q = np.column_stack([att[f"q[{i}]"] for i in range(4)]).astype(float)
    # An independent conversion (rotation matrices, sim/experiments/px4log.py).
    ref = ned_frd_quat_to_enu_flu_euler(q)
    got = log.attitude.values
    # (float32 quaternions: this one normalizes them, that one does not)
    assert np.allclose(got[:, 0:2], ref[:, 0:2], atol=1e-6)
    assert np.allclose(_wrap(got[:, 2] - ref[:, 2]), 0.0, atol=1e-6)
    # The heading agrees with the estimator's own NED yaw: ENU yaw = 90 deg - NED yaw.
    lp = raw["vehicle_local_position"]
    yaw_at = np.interp(lp["timestamp"], att["timestamp"], np.unwrap(got[:, 2]))
    err = _wrap(yaw_at - (math.pi / 2 - lp["yaw"]))
    assert np.percentile(np.abs(err), 90) < math.radians(2.0)


def test_attitude_setpoint_is_the_enu_flu_of_the_raw_setpoint(raw: dict) -> None:
    log = read_autopilot_log(SAMPLE)
    sp = raw["vehicle_attitude_setpoint"]
    got = log.setpoint.values
    assert log.setpoint.n == sp["timestamp"].shape[0]
    assert np.allclose(got[:, 0], sp["roll_body"], atol=1e-5)  # roll stays
    assert np.allclose(got[:, 1], -sp["pitch_body"], atol=1e-5)  # pitch flips
    assert np.allclose(_wrap(got[:, 2] - (math.pi / 2 - sp["yaw_body"])), 0.0, atol=1e-5)
    assert np.allclose(got[:, 3], sp["thrust"])
    # The log's constant yaw setpoint of -37 deg NED is 127 deg ENU.
    assert math.degrees(float(np.median(got[:, 2]))) == pytest.approx(127.0, abs=1.0)


def test_as_a_flight_log_it_has_the_uav_state_only() -> None:
    log = as_flight_log(read_autopilot_log(SAMPLE))
    s = summarize(log)
    rows = {st.name: st.rows for st in s.streams}
    assert rows["uav_state"] == 678 and rows["wrench"] == 0
    assert log.problems == ()


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavarm.cli", *args], capture_output=True,
                          text=True, cwd=REPO, timeout=120)  # fmt: skip


def test_log_info_plot_and_identify_uav_side_on_the_sample(tmp_path: Path) -> None:
    info = _cli("log", "info", str(SAMPLE), "--json")
    assert info.returncode == 0, info.stderr
    d = json.loads(info.stdout)
    assert d["format"] == "ulog" and d["uav_state"]["position"]["samples"] == 678
    png = tmp_path / "sample.png"
    plot = _cli("log", "plot", str(SAMPLE), "--out", str(png))
    assert plot.returncode == 0 and png.stat().st_size > 10_000
    side = _cli("identify", "--uav-only", "--uav-log", str(SAMPLE), "--json")
    assert side.returncode == 0, side.stderr
    u = json.loads(side.stdout)
    assert u["armed_fraction"] == 0.0 and u["stretches"] == 0  # it never flew, 10 Hz position
    assert "vehicle_local_position faster" in u["verdict"]
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"\x00" * 64)
    bad = _cli("log", "info", str(junk))
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


# ------------------------------------------------------------------ DataFlash


def _record(fmt: DFReader.DFFormat, values: list) -> bytes:
    return struct.pack("BBB", 0xA3, 0x95, fmt.type) + struct.pack(fmt.msg_struct, *values)


def _write_dataflash(path: Path) -> None:
    """A short ArduPilot-like log, framed with pymavlink's DataFlash format definitions."""
    fmt_fmt = DFReader.DFFormat(0x80, "FMT", 89, "BBnNZ", "Type,Length,Name,Format,Columns")
    kinds = [
        DFReader.DFFormat(10, "ATT", 0, "Qffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw"),
        DFReader.DFFormat(
            11, "XKF1", 0, "QBfffffffff", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,PN,PE,PD"
        ),
        DFReader.DFFormat(12, "PSCN", 0, "Qffff", "TimeUS,TPN,PN,TVN,VN"),
        DFReader.DFFormat(13, "PSCE", 0, "Qffff", "TimeUS,TPE,PE,TVE,VE"),
        DFReader.DFFormat(14, "PSCD", 0, "Qffff", "TimeUS,TPD,PD,TVD,VD"),
        DFReader.DFFormat(15, "CTUN", 0, "Qf", "TimeUS,ThO"),
    ]
    out = bytearray(_record(fmt_fmt, [0x80, 89, b"FMT", b"BBnNZ",
                                      b"Type,Length,Name,Format,Columns"]))  # fmt: skip
    for k in kinds:
        out += _record(fmt_fmt, [k.type, struct.calcsize(k.msg_struct) + 3, k.name.encode(),
                                 k.format.encode(), ",".join(k.columns).encode()])  # fmt: skip
    att, kf, pn, pe, pd, ctun = kinds
    for i in range(200):
        t = 1_000_000 + i * 10_000
        out += _record(att, [t, 1.0, 2.0, -3.0, 4.0, 80.0, 90.0])  # deg, NED/FRD
        out += _record(kf, [t, 0, 2.0, 4.0, 90.0, 0.5, -0.25, 0.1, 3.0, 1.0, -2.0])
        out += _record(kf, [t, 1, 0.0, 0.0, 0.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0])  # core 1: not used
        out += _record(pn, [t, 3.5, 3.0, 0.6, 0.5])
        out += _record(pe, [t, 1.5, 1.0, -0.2, -0.25])
        out += _record(pd, [t, -2.5, -2.0, 0.0, 0.1])
        out += _record(ctun, [t, 0.42])
    path.write_bytes(bytes(out))


def test_a_dataflash_log_in_the_project_frames(tmp_path: Path) -> None:
    path = tmp_path / "copter.bin"
    _write_dataflash(path)
    assert detect_format(path) == "dataflash"
    log = read_autopilot_log(path)
    assert log.format == "dataflash" and log.autopilot == "ardupilot"
    assert log.position.n == 200  # core 0 only
    assert log.position.values[0] == pytest.approx((1.0, 3.0, 2.0, -0.25, 0.5, -0.1), abs=1e-6)
    roll, pitch, yaw = log.attitude.values[0]
    assert (math.degrees(roll), math.degrees(pitch)) == pytest.approx((2.0, -4.0), abs=1e-5)
    assert math.degrees(yaw) == pytest.approx(0.0, abs=1e-5)  # NED 90 deg: east, ENU 0
    des = log.setpoint.values[0]
    assert np.degrees(des[0:3]) == pytest.approx((1.0, 3.0, 10.0), abs=1e-5)
    assert des[3] == pytest.approx(0.42)
    ref = log.reference.values[0]
    assert ref[0:6] == pytest.approx((1.5, 3.5, 2.5, -0.2, 0.6, -0.0), abs=1e-6)
    info = _cli("log", "info", str(path), "--json")
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["topics"]["XKF1"]["rows"] == 200
