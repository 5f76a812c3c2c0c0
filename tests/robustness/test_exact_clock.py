"""glove-sim --clock-monotonic: t_us is the host's time.monotonic(), so latency is exact.

bench/bench_latency.py and bench/bench_e2e.py subtract nothing: they take each sample's
t_us as a time on the host's clock. This checks that it is one: every t_us lies between
the host's clock readings before glove-sim started and after it ended.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GLOVE_SIM = ROOT / "build" / "glove-sim"
T_MOD = 1 << 32


@pytest.mark.skipif(not GLOVE_SIM.exists() and os.environ.get("CI") != "true",
                    reason="build/glove-sim not built (make glove-sim)")
def test_t_us_is_clock_monotonic(tmp_path: Path) -> None:
    truth = tmp_path / "truth.txt"
    before = time.monotonic()
    subprocess.run([str(GLOVE_SIM), "--pty", "--clock-monotonic", "--duration", "1.0",
                    "--truth", str(truth)], check=True, capture_output=True, timeout=20)
    after = time.monotonic()
    stamps = [int(line.split()[1]) for line in truth.read_text().splitlines()]
    assert len(stamps) > 20
    lo = int(before * 1e6)
    for t in stamps:  # within [before, after] on the host clock, modulo the 32-bit wrap
        assert (t - lo) % T_MOD <= int((after - before) * 1e6), (t, before, after)
