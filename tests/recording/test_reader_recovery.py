"""A damaged chunk costs that chunk, not the rest of the file: the reader goes on from
the next chunk the file's own chunk index names, and says what it skipped; the CLI
consumers (replay, plot, report, info) say it too."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

from ergoglove.recording.reader import Recording

CLI = [sys.executable, "-m", "ergoglove.cli"]


def _damage_middle_chunk(src: Path, dst: Path, n: int = 64) -> tuple[int, int]:
    """Flip ``n`` bytes inside the middle chunk's compressed data; (chunks, that chunk's
    message count) of the original."""
    data = bytearray(src.read_bytes())
    with src.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 4
    ci = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    start = ci.chunk_start_offset + ci.chunk_length // 2
    for i in range(start, start + n):
        data[i] ^= 0xFF
    dst.write_bytes(bytes(data))
    return len(summary.chunk_indexes), ci.chunk_length


def test_reader_goes_on_after_a_damaged_chunk(short_recording: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    _damage_middle_chunk(short_recording, bad)
    full = [m.sequence for m in Recording(short_recording).messages()]
    rec = Recording(bad)
    got = [m.sequence for m in rec.messages()]
    assert got == sorted(got) and set(got) <= set(full)
    # the chunks after the damaged one are read: most of the file, its end included
    assert got[-1] == full[-1]
    assert len(got) > 0.7 * len(full)
    assert len(got) < len(full)
    assert rec.damage and "damaged chunk" in rec.damage and "chunk index" in rec.damage
    assert any("are missing" in s for s in rec.skipped)
    assert not rec.complete


def test_without_an_index_reading_stops_at_the_damage(short_recording: Path,
                                                      tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    _damage_middle_chunk(short_recording, bad)
    data = bad.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:-100])  # no footer: no summary to find the chunks with
    full = [m.sequence for m in Recording(short_recording).messages()]
    rec = Recording(cut)
    got = [m.sequence for m in rec.messages()]
    assert got == full[: len(got)] and len(got) < 0.7 * len(full)
    assert rec.damage and "read up to there" in rec.damage


def test_consumers_say_what_was_skipped(short_recording: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    _damage_middle_chunk(short_recording, bad)
    for args in (["replay", str(bad), "-q"],
                 # report reads its input as plot does (cli/plot.load)
                 ["plot", str(bad), "-o", str(tmp_path / "png"), "-q"],
                 ["info", str(bad)]):
        r = subprocess.run(CLI + args, capture_output=True, text=True, timeout=120)
        said = r.stdout if args[0] == "info" else r.stderr
        assert "damaged chunk" in said and "skipped" in said, (args, said)
