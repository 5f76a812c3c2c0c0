#!/usr/bin/env python3
"""Decoder throughput, streaming on one core, against a baseline measured in the same run:
parsing the same samples as Arduino-style text lines ("w,x,y,z,w,x,y,z\\n", 4 decimals).

Figures: samples per second for (a) the protocol receiver alone (COBS, CRC, typed
Sample), (b) receiver + stream bookkeeping (unwrapping, gaps, clock fit, rates: what a
GloveStream does per sample), each as a ratio to the text baseline, and the share of one
core needed for a 921600-baud link full of SAMPLE frames (2880 samples/s, SPEC 5).

    python bench/bench_decoder.py [--samples N] [--chunk BYTES] [--json PATH]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))

from common import Figure, report  # noqa: E402
from ergoglove.protocol import COBS_IMPL, Receiver, Sample, SampleSensor, encode_message  # noqa: E402
from ergoglove.stream import SampleTracker  # noqa: E402

LINK = 921600 / 10 / 32  # 8N1, 32 wire bytes per SAMPLE


def quats(n: int) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    out = []
    for i in range(n):
        a, b = 0.01 * i, 0.013 * i
        h = (math.cos(a), math.sin(a) * 0.6, math.sin(a) * 0.8, 0.0)
        f = (math.cos(b), 0.0, math.sin(b) * 0.28, math.sin(b) * 0.96)
        out.append((h, f))
    return out


def binary_stream(qs: list[tuple[tuple[float, ...], tuple[float, ...]]]) -> bytes:
    parts = []
    for i, (h, f) in enumerate(qs):
        sh = SampleSensor(tuple(round(v * 16384) for v in h), 0xFF, 1)  # type: ignore[arg-type]
        sf = SampleSensor(tuple(round(v * 16384) for v in f), 0xFF, 1)  # type: ignore[arg-type]
        parts.append(encode_message(Sample(i & 0xFFFF, (i * 10_000) & 0xFFFFFFFF, (sh, sf))))
    return b"".join(parts)


def text_stream(qs: list[tuple[tuple[float, ...], tuple[float, ...]]]) -> bytes:
    return "".join(",".join(f"{v:.4f}" for v in (*h, *f)) + "\n" for h, f in qs).encode()


def chunks(data: bytes, size: int) -> list[bytes]:
    return [data[i : i + size] for i in range(0, len(data), size)]


def parse_text(cs: list[bytes]) -> int:
    """A careful text parser: split lines across chunks, 8 floats per line."""
    n = 0
    pending = b""
    for c in cs:
        lines = (pending + c).split(b"\n")
        pending = lines.pop()
        for line in lines:
            vals = [float(x) for x in line.split(b",")]
            if len(vals) == 8:
                n += 1
    return n


def decode_binary(cs: list[bytes]) -> int:
    rx = Receiver(synchronised=True)
    n = 0
    for c in cs:
        n += len(rx.feed(c))
    return n


def decode_and_track(cs: list[bytes]) -> int:
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    now = time.monotonic
    for c in cs:
        t = now()
        for m in rx.feed(c):
            tr.add(m, t)  # type: ignore[arg-type]
            n += 1
    return n


def best_rate(fn: Callable[[list[bytes]], int], cs: list[bytes], expect: int,
              repeat: int) -> float:
    best = 0.0
    for _ in range(repeat):
        t0 = time.process_time()
        n = fn(cs)
        dt = time.process_time() - t0
        assert n == expect, (fn.__name__, n, expect)
        best = max(best, n / dt)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--chunk", type=int, default=4096, help="bytes per read (default 4096)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args()
    qs = quats(a.samples)
    bin_cs = chunks(binary_stream(qs), a.chunk)
    txt = text_stream(qs)
    txt_cs = chunks(txt, a.chunk)
    base = best_rate(parse_text, txt_cs, a.samples, a.repeat)
    dec = best_rate(decode_binary, bin_cs, a.samples, a.repeat)
    full = best_rate(decode_and_track, bin_cs, a.samples, a.repeat)
    cmd = "python bench/bench_decoder.py"
    text_base = f"text lines ({len(txt) / a.samples:.0f} B/sample) parsed in Python"
    figures = [
        Figure(f"host decoder throughput (COBS {COBS_IMPL}, CRC, typed samples)", dec,
               "samples/s", text_base, base, "higher", cmd),
        Figure("host decoder + stream bookkeeping throughput", full, "samples/s", text_base,
               base, "higher", cmd),
        Figure("host decoder throughput against a full 921600-baud link", dec, "samples/s",
               "921600 baud 8N1 full of 32-byte SAMPLE frames", LINK, "higher", cmd),
        Figure("host decoder + bookkeeping against a full 921600-baud link", full,
               "samples/s", "921600 baud 8N1 full of 32-byte SAMPLE frames", LINK, "higher",
               cmd),
        Figure("host core share for a 921600-baud link full of samples", 100 * LINK / full,
               "% of a core", text_base, 100 * LINK / base, "lower", cmd),
    ]
    report(figures, str(a.json) if a.json else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
