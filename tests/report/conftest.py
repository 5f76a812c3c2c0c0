from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402


@pytest.fixture(scope="session")
def synthetic_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 14 s synthetic session (five decisions, a lost and a corrupted frame)."""
    path = tmp_path_factory.mktemp("rec") / "synthetic.mcap"
    rec_synth.record(path)
    return path


@pytest.fixture(scope="session")
def short_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 s, small chunks: for the damage tests and the fuzzer."""
    path = tmp_path_factory.mktemp("rec") / "short.mcap"
    rec_synth.record(path, duration=4.0, chunk_size=8 * 1024)
    return path
