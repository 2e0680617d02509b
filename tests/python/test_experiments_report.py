"""The results document's templates: the same text as before the findings split, and the
constants they quote taken from where the code defines them."""

from __future__ import annotations

import re
from pathlib import Path

from report_cases import GOLDEN, render_cases

from uavarm.config import ArmParams
from uavarm.sim.experiments import report_limits
from uavarm.sim.servos.xl320 import STALL_TORQUE_NM

REPO = Path(__file__).resolve().parents[2]


def test_every_case_renders_as_the_golden_document() -> None:
    # tests/python/report_golden.md was rendered by report.py before the findings split
    # (python tests/python/report_cases.py writes it again when a change is meant).
    assert render_cases() == GOLDEN.read_text()


def test_the_jerk_limit_quoted_is_the_firmware_planners() -> None:
    header = (REPO / "firmware/core/arm/trajectory.hpp").read_text()
    m = re.search(r"max_jerk_rad_s3\[2\]\s*=\s*\{\s*([\d.]+)f,\s*([\d.]+)f\s*\}", header)
    assert m is not None, "MotionLimits::max_jerk_rad_s3 not found"
    assert tuple(float(g) for g in m.groups()) == report_limits.FIRMWARE_JERK_LIMIT_RAD_S3


def test_the_servo_load_sentence_follows_the_servo_and_the_belt_stage() -> None:
    gear = ArmParams().joint2.gear_ratio
    text = report_limits.SERVO_LOAD_TEXT
    assert f"stall torque {STALL_TORQUE_NM:g} N m" in text
    assert f"{STALL_TORQUE_NM * gear:.2f} N m at joint 2" in text
    assert text.endswith("through the 8:3 stage")
