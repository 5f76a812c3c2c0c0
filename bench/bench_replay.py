#!/usr/bin/env python3
"""Replay of MCAP recordings: throughput against decoding alone, and memory that does
not grow with the recording's length. Both baselines are measured in the same run.

Recordings: the synthetic worker of tests/recording/rec_synth.py (glove 100 Hz as wire
bytes read in uneven chunks, skeleton 30 Hz, decisions completed by a simulated robot),
written through the real Session and RecordingWriter.

Figures:
- replay throughput (glove samples/s): read the file, re-decode /glove/raw, score every
  sample and frame, run the assistant, compare every recorded output; baseline: reading
  the same file's /glove/raw and decoding it (Receiver + SampleTracker) alone.
- replay peak memory (tracemalloc) of a recording 30x as long vs the 10x one: a streaming
  replay holds one chunk and one input's outputs, so the ratio stays about 1. The 10x one
  is the baseline because a 1x (10 s) recording does not yet reach every state of a
  session (its first responses, the largest chunk): its peak is lower, and from 100 s
  on the peak is flat.

    python bench/bench_replay.py [--seconds S] [--json PATH]
"""

from __future__ import annotations

import argparse
import gc
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))
sys.path.insert(0, str(ROOT / "tests" / "recording"))

import rec_synth  # noqa: E402

from common import Figure, report  # noqa: E402
from ergoglove.recording import Recording, replay  # noqa: E402
from ergoglove.recording.codec import raw_bytes  # noqa: E402
from ergoglove.recording.schema import T_RAW  # noqa: E402
from ergoglove.recording.session import GloveDecoder  # noqa: E402


def decode_only(path: Path) -> tuple[int, float]:
    """Samples decoded from /glove/raw, seconds."""
    t0 = time.perf_counter()
    dec = GloveDecoder()
    n = 0
    for m in Recording(path).messages([T_RAW]):
        if m.data.get("event") == "connect":
            dec.connect()
        elif m.data.get("event") == "data":
            n += len(dec.feed(raw_bytes(m.data), float(m.data["t"])))
    return n, time.perf_counter() - t0


def timed_replay(path: Path) -> tuple[int, int, float, float]:
    """(samples, messages, seconds, session seconds) of a checked replay."""
    t0 = time.perf_counter()
    res = replay(path)
    dt = time.perf_counter() - t0
    if not res.exact:
        raise SystemExit(f"replay of {path} is not exact: {res.first_mismatches[:3]}")
    samples = res.compared.get("/glove/samples", 0)
    messages = sum(res.inputs.values()) + res.compared_total
    return samples, messages, dt, res.duration_s


def peak_memory(path: Path) -> float:
    gc.collect()
    tracemalloc.start()
    replay(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="length of the 1x recording (the long one is 10x; default 10)")
    ap.add_argument("--json", type=Path, help="append the figures to this JSON file")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        short, long_ = Path(tmp) / "1x.mcap", Path(tmp) / "10x.mcap"
        longest = Path(tmp) / "30x.mcap"
        rec_synth.record(short, a.seconds)
        rec_synth.record(long_, 10 * a.seconds)
        rec_synth.record(longest, 30 * a.seconds)
        timed_replay(short)  # warm-up (imports, caches)
        n_dec, t_dec = min((decode_only(long_) for _ in range(2)), key=lambda r: r[1])
        n_rep, msgs, t_rep, span = min((timed_replay(long_) for _ in range(2)),
                                       key=lambda r: r[2])
        assert n_dec == n_rep, (n_dec, n_rep)
        m10, m30 = peak_memory(long_), peak_memory(longest)
        size1, size10 = short.stat().st_size, long_.stat().st_size
    print(f"replay: {msgs} messages of {span:.0f} s session in {t_rep:.2f} s "
          f"({msgs / t_rep:,.0f} messages/s, {span / t_rep:.0f}x real time); "
          f"files {size1 / 1e6:.2f} MB (1x), {size10 / 1e6:.1f} MB (10x)")
    cmd = f"python bench/bench_replay.py --seconds {a.seconds:g}"
    figures = [
        Figure("replay throughput (re-decode, score, decide, compare every output)",
               n_rep / t_rep, "samples/s", "decoding /glove/raw alone", n_dec / t_dec,
               "higher", cmd),
        Figure(f"replay peak memory, recording of {30 * a.seconds:g} s", m30, "MiB",
               f"the {10 * a.seconds:g} s recording", m10, "lower", cmd),
    ]
    report(figures, str(a.json) if a.json else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
