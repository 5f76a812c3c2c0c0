"""The robustness suite's bookkeeping: what each suite tried and what it found.

Tests call ``tally(suite, tried=n)`` (inputs, examples, samples, sessions...) and
``tally(suite, found="...")`` for anything that went wrong but is tolerated (a finding,
not a failure). At the end of the session the totals are printed and merged into
``build/robustness/summary.json`` (keyed by suite, with the mode: short or soak), which
``tests/robustness/reliability_table.py`` turns into the README's reliability table.

``ERGOGLOVE_SOAK=1`` selects the long form (``make soak``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
SUMMARY = ROOT / "build" / "robustness" / "summary.json"
LONG = os.environ.get("ERGOGLOVE_SOAK") == "1"

sys.path.insert(0, str(Path(__file__).resolve().parent))

from robust_tally import FOUND as _FOUND  # noqa: E402
from robust_tally import TRIED as _TRIED  # noqa: E402
from robust_tally import UNIT as _UNIT  # noqa: E402

_FAILED: list[str] = []  # node ids of the tests that failed in this run


@pytest.fixture
def soak() -> bool:
    return LONG


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.failed and report.nodeid not in _FAILED:
        _FAILED.append(report.nodeid)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if not _TRIED:
        return
    tr = terminalreporter
    tr.section(f"robustness ({'soak' if LONG else 'short form'})")
    for suite in sorted(_TRIED):
        found = "; ".join(_FOUND[suite]) or "nothing"
        tr.write_line(f"{suite}: {_TRIED[suite]:,} {_UNIT[suite]} tried; found: {found}")


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if not _TRIED or hasattr(session.config, "workeroutput"):
        return  # an xdist worker holds a share: tests/conftest.py sends it to the controller
    SUMMARY.parent.mkdir(parents=True, exist_ok=True)
    try:
        data = json.loads(SUMMARY.read_text())
    except (OSError, ValueError):
        data = {}
    mode = "soak" if LONG else "short"
    for suite, n in _TRIED.items():
        data.setdefault(suite, {})[mode] = {
            "tried": n, "unit": _UNIT[suite], "found": _FOUND[suite],
            "passed": exitstatus == 0, "date": time.strftime("%Y-%m-%d")}
    # the table names the failed tests of a failed run (a failure is a finding, too)
    data.setdefault("_failed", {})[mode] = list(_FAILED)
    tmp = SUMMARY.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    tmp.replace(SUMMARY)
