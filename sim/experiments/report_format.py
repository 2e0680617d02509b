"""How the results document writes a number: lengths in cm, angles in deg, ratios as change.

A value that is missing or not finite is written ``-``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping


def cm(v: float | None) -> str:
    """Write a length in metres as centimetres (``1.23 cm``)."""
    return "-" if v is None or not math.isfinite(v) else f"{v * 100.0:.2f} cm"


def pct_change(r: float | None) -> str:
    """Write a ratio to a baseline as its change (``-40 %`` = 40 % less)."""
    return "-" if r is None or not math.isfinite(r) else f"{(r - 1.0) * 100.0:+.0f} %"


def deg(v: float) -> str:
    """Write an angle in radians as degrees, one decimal."""
    return "-" if not math.isfinite(v) else f"{math.degrees(v):.1f}"


def deg_fine(v: float) -> str:
    """Write an angle in radians as degrees, four decimals."""
    return "-" if not math.isfinite(v) else f"{math.degrees(v):.4f}"


def figure(figures: Mapping[str, str], name: str, caption: str) -> str:
    """Link the figure ``name`` with its caption, or say it is missing."""
    path = figures.get(name)
    return f"![{caption}]({path})\n\n*{caption}*\n" if path else f"*(figure {name} missing)*\n"
