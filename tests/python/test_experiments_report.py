"""The results document's templates: the same text as before the findings split."""

from __future__ import annotations

from report_cases import GOLDEN, render_cases


def test_every_case_renders_as_the_golden_document() -> None:
    # tests/python/report_golden.md was rendered by report.py before the findings split
    # (python tests/python/report_cases.py writes it again when a change is meant).
    assert render_cases() == GOLDEN.read_text()
