"""Table cells: how the markdown tables of ``compare`` and the leaderboard print a value."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["cell"]


def cell(value: Any, fmt: str) -> str:
    """``fmt.format(value)``; ``"-"`` for ``None`` or NaN, ``"inf"`` for an infinity."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return fmt.format(value)
