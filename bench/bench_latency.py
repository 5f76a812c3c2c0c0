#!/usr/bin/env python3
"""Latency from a frame's write to the host's sample callback, over a pty.

Three figures, median and 99th percentile each:

1. baseline (same run): a Python writer puts SAMPLE frames on a pty at 100 Hz, stamping
   the time of each write.write(); the host path (SerialTransport read thread, Receiver,
   GloveStream, callback) reads them. Exact: both ends use the same monotonic clock.
2. glove-sim: the firmware built for Linux writes the frames. Its device clock is not
   exposed, so the method is the clock-offset estimate of the stream: latency_i =
   callback_i - (t_us_i + offset), offset = the lower envelope of host - device time.
   The figure is the latency *above the fastest sample*, which includes the firmware's
   own time from the start of the period's sensor reads (t_us) to the write.
   (glove-sim's clock is CLOCK_MONOTONIC too, but its epoch is unknown to the host.)
3. command round trip: GET_STATUS written -> its ACK delivered to the waiting caller,
   exact; an upper bound for twice the one-way latency.

Ratios are against the baseline's median.

    python bench/bench_latency.py [--seconds S] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
import tty
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))

from common import Figure, report, write_paced_samples  # noqa: E402
from ergoglove.cli.sim_glove import SimGlove  # noqa: E402
from ergoglove.device import Device  # noqa: E402
from ergoglove.protocol import SampleSensor  # noqa: E402
from ergoglove.stream import GloveSample, GloveStream  # noqa: E402
from ergoglove.transport import SerialTransport  # noqa: E402


def pct(xs: list[float], p: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(p / 100 * len(s)))]


def baseline(seconds: float) -> list[float]:
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    written: dict[int, float] = {}
    lat: list[float] = []
    stream = GloveStream(SerialTransport(path), synchronised=False)

    def on_sample(s: GloveSample) -> None:
        t = time.monotonic()
        w = written.get(s.seq)
        if w is not None:
            lat.append(t - w)

    stream.add_sample_callback(on_sample)
    stream.start()
    time.sleep(0.2)
    blk = SampleSensor((16384, 0, 0, 0), 0xFF, 1)
    write_paced_samples(master, seconds, blk, blk, written)
    stream.close()
    os.close(master)
    os.close(slave)
    return lat


def glove_sim(seconds: float) -> tuple[list[float], list[float]]:
    with SimGlove() as sim:
        transport = SerialTransport(sim.port)
        stream = GloveStream(transport)
        got: list[tuple[float, int]] = []
        lock = threading.Lock()

        def on_sample(s: GloveSample) -> None:
            t = time.monotonic()
            with lock:
                got.append((t, s.t_us))

        stream.add_sample_callback(on_sample)
        stream.start()
        dev = Device(stream, timeout=1.0)
        time.sleep(seconds)
        rtts = []
        for _ in range(200):
            t0 = time.monotonic()
            dev.get_status()
            rtts.append(time.monotonic() - t0)
            time.sleep(0.005)
        dev.close()
    offs = [t - tu * 1e-6 for t, tu in got]
    base = min(offs)
    return [o - base for o in offs], rtts


def summary(xs: list[float]) -> dict[str, float]:
    return {"n": len(xs), "median_ms": 1e3 * statistics.median(xs), "p99_ms": 1e3 * pct(xs, 99),
            "max_ms": 1e3 * max(xs)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    b = summary(baseline(a.seconds))
    sim_lat, rtt = glove_sim(a.seconds)
    s = summary(sim_lat)
    r = summary(rtt)
    cmd = "python bench/bench_latency.py"
    base = "a Python writer on the same pty path (exact)"
    figures = [
        Figure("glove-sim frame -> host callback latency, median (above clock envelope)",
               s["median_ms"], "ms", base, b["median_ms"], "lower", cmd),
        Figure("glove-sim frame -> host callback latency, p99 (above clock envelope)",
               s["p99_ms"], "ms", base, b["p99_ms"], "lower", cmd),
        Figure("GET_STATUS command round trip, p99", r["p99_ms"], "ms",
               "one-way " + base, b["p99_ms"], "lower", cmd),
    ]
    report(figures, str(a.json) if a.json else None)
    print(f"(baseline median {b['median_ms']:.3f} ms p99 {b['p99_ms']:.3f} ms; glove-sim "
          f"median {s['median_ms']:.3f} ms p99 {s['p99_ms']:.3f} ms over {s['n']} samples; "
          f"round trip median {r['median_ms']:.3f} ms p99 {r['p99_ms']:.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
