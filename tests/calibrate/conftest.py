from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def glove_sim_binary() -> Path:
    """build/glove-sim, built if missing (a failed build fails the tests, as in tests/hil)."""
    import subprocess

    sim = ROOT / "build" / "glove-sim"
    if not sim.exists():
        subprocess.run(["make", "glove-sim"], cwd=ROOT, check=True, capture_output=True)
    return sim
