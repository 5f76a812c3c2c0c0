"""bench_e2e's headline run cut into WINDOW_S pieces (latency_stages.windows): each
piece's host-added beside the run's, so the table shows how far the p99 of one code
moves within one run."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from latency_stages import EXTRA, WINDOW_S, WINDOWS, Stamps, window_row, windows  # noqa: E402


def _rows(times: list[float], added: list[float]) -> list[Stamps]:
    return [Stamps(i, i, t, t, t + a) for i, (t, a) in enumerate(zip(times, added,
                                                                     strict=True))]


def test_each_whole_piece_holds_its_samples_and_the_last_short_one_is_left_out() -> None:
    t0 = 100.0
    times = [t0 + 0.01 * k for k in range(3150)]  # 31.5 s at 100 Hz
    added = [1e-4 * (k // 1000) + 1e-6 * (k % 7) for k in range(3150)]
    got = windows(_rows(times, added))
    assert list(got) == [window_row(0), window_row(1), window_row(2)]
    for i, xs in enumerate(got.values()):
        want = [(t + a) - t for t, a in zip(times, added, strict=True)
                if i * WINDOW_S <= t - t0 < (i + 1) * WINDOW_S]
        assert xs == want and len(xs) == 1000


def test_a_piece_without_samples_is_said_so_and_a_short_run_has_no_piece() -> None:
    times = [0.0, 1.0, 25.0, 31.0]  # nothing between 10 and 20 s
    got = windows(_rows(times, [0.5] * 4))  # exact in binary: done - rx is 0.5
    assert got[window_row(1)] == [] and got[window_row(0)] == [0.5, 0.5]
    assert windows(_rows([0.0, 5.0], [0.5, 0.5])) == {}
    assert windows([]) == {}


def test_the_table_lists_a_default_runs_pieces() -> None:
    assert window_row(0) == "host-added, seconds 0-10 of the headline run"
    assert [window_row(i) for i in range(WINDOWS)] == list(EXTRA[:WINDOWS])
