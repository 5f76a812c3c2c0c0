"""The recordings the recording and report tests share (one definition, imported by both
conftests so that pytest sees the fixtures in each directory)."""

from __future__ import annotations

from pathlib import Path

import pytest
import rec_synth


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
