"""Counts of what the robustness suites tried and found (see conftest.py)."""

from __future__ import annotations

import os
from collections import defaultdict

LONG = os.environ.get("ERGOGLOVE_SOAK") == "1"

TRIED: dict[str, int] = defaultdict(int)
UNIT: dict[str, str] = {}
FOUND: dict[str, list[str]] = defaultdict(list)


def tally(suite: str, tried: int = 0, unit: str = "inputs", found: str | None = None) -> None:
    """Add ``tried`` to ``suite``'s count; ``found``: a tolerated finding, reported."""
    TRIED[suite] += tried
    UNIT.setdefault(suite, unit)
    if found is not None and found not in FOUND[suite]:
        FOUND[suite].append(found)
