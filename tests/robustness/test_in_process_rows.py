"""bench_e2e's host path alone, in process: the same frames at the glove's pace with the
thread sleeping between them (SPACED) and busy-waiting between them (SPACED_SPIN), so the
table separates what the path costs from what an idle core loses meanwhile."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import bench_e2e  # noqa: E402
from latency_stages import EXTRA, SPACED, SPACED_SPIN  # noqa: E402

N = 5


def _no_sleep(_s: float) -> None:
    raise AssertionError("the spinning row slept")


def test_spinning_row_busy_waits_the_gap_and_never_sleeps(monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    monkeypatch.setattr(bench_e2e.time, "sleep", _no_sleep)
    t0 = time.monotonic()
    got = bench_e2e.in_process(N, 0.002, spin=True)
    took = time.monotonic() - t0
    assert len(got) == N and all(math.isfinite(x) and x > 0 for x in got)
    assert took >= (200 + N) * 0.002  # the warm-up and the measured frames, each a gap


def test_sleeping_row_sleeps_the_gap(monkeypatch: pytest.MonkeyPatch) -> None:
    slept: list[float] = []
    monkeypatch.setattr(bench_e2e.time, "sleep", slept.append)
    got = bench_e2e.in_process(N, 0.002)
    assert len(got) == N and slept == [0.002] * (200 + N)


def test_both_rows_are_in_the_table_side_by_side() -> None:
    assert EXTRA.index(SPACED_SPIN) == EXTRA.index(SPACED) + 1
