#!/usr/bin/env python3
"""Latency from a sample to the host's sample callback, over a pty, exact on one clock.

glove-sim runs with ``--clock-monotonic``: its t_us is CLOCK_MONOTONIC in microseconds
(mod 2^32), the clock of Python's ``time.monotonic()``, so nothing is estimated and
nothing is subtracted. Per sample, from the first sample with both sensors valid:

- sample -> callback: the callback's time minus the sample's t_us (the start of the
  period's sensor reads in the firmware), median / p99 / max;
- the breakdown: sample -> bytes handed to the stream (the firmware's reads and write, the
  pty, the reader thread, scheduling) and bytes handed to the stream -> callback (what the
  host adds: Receiver, tracker, dispatch).

Baseline (same run, same host path, exact): a Python writer puts SAMPLE frames on a pty at
100 Hz, stamping each write; write -> callback, and its host-added part likewise.
GET_STATUS round trip (written -> ACK delivered to the caller), exact, against the same
round trip answered by a Python responder on a pty.

    python bench/bench_latency.py [--seconds S] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import select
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


T_MOD = 1 << 32


def baseline(seconds: float) -> tuple[list[float], list[float]]:
    """(write -> callback, bytes handed to the stream -> callback), seconds."""
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    written: dict[int, float] = {}
    lat: list[float] = []
    host: list[float] = []
    stream = GloveStream(SerialTransport(path), synchronised=False)

    def on_sample(s: GloveSample) -> None:
        t = time.monotonic()
        w = written.get(s.seq)
        if w is not None:
            lat.append(t - w)
            host.append(t - s.host_time)

    stream.add_sample_callback(on_sample)
    stream.start()
    time.sleep(0.2)
    blk = SampleSensor((16384, 0, 0, 0), 0xFF, 1)
    write_paced_samples(master, seconds, blk, blk, written)
    stream.close()
    os.close(master)
    os.close(slave)
    return lat, host


def baseline_rtt(n: int = 200) -> list[float]:
    """GET_STATUS round trips against a Python responder on a pty (exact): the same host
    path as glove-sim's (Device, GloveStream, SerialTransport), the same two crossings."""
    from ergoglove.protocol import Ack, Cmd, SensorStatus, Status, encode_message
    from ergoglove.protocol.framing import FrameDecoder

    master, slave = os.openpty()
    tty.setraw(slave)
    st_ = SensorStatus(3, 0xFF, 0, 0, 12, 0, 0, 0)
    status = Status(0, 0, 0, 0, (st_, st_)).body()
    stop = threading.Event()

    def respond() -> None:
        fd = FrameDecoder(synchronised=True)  # the host writes whole frames from the start
        os.write(master, b"\x00")
        while not stop.is_set():
            r, _, _ = select.select([master], [], [], 0.05)
            if not r:
                continue
            for ftype, body, _ in fd.feed(os.read(master, 4096)):
                if ftype == Cmd.GET_STATUS and body:
                    # a lone delimiter first, as the glove leads every answer (SPEC 1.3)
                    os.write(master, b"\x00" + encode_message(
                        Ack(body[0], Cmd.GET_STATUS, status)))

    th = threading.Thread(target=respond, daemon=True)
    th.start()
    stream = GloveStream(SerialTransport(os.ttyname(slave)), synchronised=False)
    stream.start()
    dev = Device(stream, timeout=1.0)
    rtts = []
    try:
        for _ in range(n):
            t0 = time.monotonic()
            dev.get_status()
            rtts.append(time.monotonic() - t0)
            time.sleep(0.005)
    finally:
        dev.close()
        stop.set()
        th.join()
        os.close(master)
        os.close(slave)
    return rtts


def device_time(t_us: int, host_now: float) -> float:
    """The host-clock time of a 32-bit CLOCK_MONOTONIC microsecond stamp taken before
    ``host_now`` (unwrapped to the latest 2^32 us period that does not pass it)."""
    now_us = int(host_now * 1e6)
    t = now_us - ((now_us - t_us) % T_MOD)
    return t * 1e-6


def glove_sim(seconds: float) -> tuple[dict[str, list[float]], list[float]]:
    with SimGlove(["--clock-monotonic"]) as sim:
        transport = SerialTransport(sim.port)
        stream = GloveStream(transport)
        got: list[tuple[float, float, int]] = []  # (callback, handed to stream, raw t_us)
        lock = threading.Lock()

        def on_sample(s: GloveSample) -> None:
            t = time.monotonic()
            if not got and not (s.hand.valid and s.forearm.valid):
                return  # the sensors still booting: figures start at the first valid one
            with lock:
                got.append((t, s.host_time, s.raw.t_us))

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
    if not got:
        raise SystemExit("glove-sim delivered no valid sample")
    parts: dict[str, list[float]] = {"total": [], "to_stream": [], "host": []}
    for cb, handed, t_us in got:
        t_dev = device_time(t_us, cb)
        parts["total"].append(cb - t_dev)
        parts["to_stream"].append(handed - t_dev)
        parts["host"].append(cb - handed)
    return parts, rtts


def summary(xs: list[float]) -> dict[str, float]:
    return {"n": len(xs), "median_ms": 1e3 * statistics.median(xs), "p99_ms": 1e3 * pct(xs, 99),
            "max_ms": 1e3 * max(xs)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    b_lat, b_host = baseline(a.seconds)
    b, bh = summary(b_lat), summary(b_host)
    parts, rtt = glove_sim(a.seconds)
    s, sp, sh = summary(parts["total"]), summary(parts["to_stream"]), summary(parts["host"])
    r = summary(rtt)
    br = summary(baseline_rtt())
    cmd = "python bench/bench_latency.py"
    base = "a Python writer on the same pty path, write -> callback (exact)"
    what = "glove-sim sample (t_us) -> host callback latency (exact, one clock)"
    figures = [
        Figure(f"{what}, median", s["median_ms"], "ms", base + ", median", b["median_ms"],
               "lower", cmd),
        Figure(f"{what}, p99", s["p99_ms"], "ms", base + ", p99", b["p99_ms"], "lower", cmd),
        Figure(f"{what}, max", s["max_ms"], "ms", base + ", max", b["max_ms"], "lower", cmd),
        Figure("host-added latency (bytes handed to the stream -> callback), glove-sim, p99",
               sh["p99_ms"], "ms", "the same for the Python writer's frames, p99",
               bh["p99_ms"], "lower", cmd),
        Figure("GET_STATUS command round trip, p99", r["p99_ms"], "ms",
               "a Python responder on the same pty and host path (exact), p99",
               br["p99_ms"], "lower", cmd),
    ]
    report(figures, str(a.json) if a.json else None)
    print(f"breakdown over {s['n']} glove-sim samples, median / p99 / max ms: sample -> "
          f"stream {sp['median_ms']:.3f} / {sp['p99_ms']:.3f} / {sp['max_ms']:.3f} "
          "(firmware reads and write, pty, reader thread, scheduling); stream -> callback "
          f"{sh['median_ms']:.3f} / {sh['p99_ms']:.3f} / {sh['max_ms']:.3f} (host). "
          f"Baseline write -> callback {b['median_ms']:.3f} / {b['p99_ms']:.3f} / "
          f"{b['max_ms']:.3f}; its host part {bh['median_ms']:.3f} / {bh['p99_ms']:.3f}. "
          f"Round trip {r['median_ms']:.3f} / {r['p99_ms']:.3f}; Python responder "
          f"{br['median_ms']:.3f} / {br['p99_ms']:.3f}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
