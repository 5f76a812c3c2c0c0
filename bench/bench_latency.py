#!/usr/bin/env python3
"""Latency from a sample to the host's sample callback, over a pty, exact on one clock.

glove-sim runs with ``--clock-monotonic`` (its t_us is CLOCK_MONOTONIC in microseconds,
mod 2^32, the clock of Python's ``time.monotonic()``) and ``--tx-log`` (when each frame
was queued and written), so nothing is estimated and nothing is subtracted. Per sample,
from the first one with both sensors valid, median / p99 / max:

- frame written (glove-sim calls write() with its last byte) -> callback, against the
  same from a Python writer;
- host-added: the bytes read by the transport's thread -> callback, against the same
  for the Python writer's frames;
- the breakdown (bench/latency_stages.py): sensor reads in the firmware, glove-sim's
  queue, the pty and scheduling, the read thread, decode and dispatch; printed and
  written into the results file with the machine's load; beside it the pty's floor (a
  C writer -> a C reader, bench/c/pty_floor.c) and the garbage collector's pauses.

Baseline (same run, same host path, exact): a Python writer puts SAMPLE frames on a pty at
100 Hz, stamping each write. GET_STATUS round trip (written -> ACK delivered to the
caller), exact, against the same round trip answered by a Python responder on a pty.

    python bench/bench_latency.py [--seconds S] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import tempfile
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
from latency_stages import (  # noqa: E402
    FLOOR,
    Stamps,
    breakdown,
    gc_pauses,
    load,
    print_breakdown,
    pty_floor,
    read_tx_log,
    summary_ms,
)


def baseline(seconds: float) -> tuple[list[float], list[float]]:
    """(write -> callback, read by the transport -> callback), seconds."""
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    written: dict[int, float] = {}
    lat: list[float] = []
    host: list[float] = []
    transport = SerialTransport(path)
    stream = GloveStream(transport, synchronised=False)

    def on_sample(s: GloveSample) -> None:
        t = time.monotonic()
        w = written.get(s.seq)
        if w is not None and transport.last_rx_time is not None:
            lat.append(t - w)
            host.append(t - transport.last_rx_time)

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


def glove_sim(seconds: float) -> tuple[dict[str, list[float]], list[float], str]:
    """(the breakdown per stage, GET_STATUS round trips, the load while it ran)."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "tx.log"
        got: list[Stamps] = []
        with SimGlove(["--clock-monotonic", "--tx-log", str(log)]) as sim:
            transport = SerialTransport(sim.port)
            stream = GloveStream(transport)

            def on_sample(s: GloveSample) -> None:
                t = time.monotonic()
                if not got and not (s.hand.valid and s.forearm.valid):
                    return  # the sensors still booting: figures start at the first valid one
                assert transport.last_rx_time is not None
                got.append(Stamps(s.seq, s.raw.t_us, transport.last_rx_time, s.host_time, t))

            stream.add_sample_callback(on_sample)
            with gc_pauses() as gcs:
                stream.start()
                dev = Device(stream, timeout=1.0)
                time.sleep(seconds)
            during = load()
            rtts = []
            for _ in range(200):
                t0 = time.monotonic()
                dev.get_status()
                rtts.append(time.monotonic() - t0)
                time.sleep(0.005)
            dev.close()
        if not got:
            raise SystemExit("glove-sim delivered no valid sample")
        parts = breakdown(got, read_tx_log(log))  # complete once glove-sim has exited
        gcs.add_to(parts, got)
    if not parts["frame written -> done"]:
        raise SystemExit("no received sample is in glove-sim's --tx-log")
    return parts, rtts, during


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    load_before = load()
    b_lat, b_host = baseline(a.seconds)
    b, bh = summary_ms(b_lat), summary_ms(b_host)
    parts, rtt, during = glove_sim(a.seconds)
    parts[FLOOR] = pty_floor(a.seconds)
    r = summary_ms(rtt)
    br = summary_ms(baseline_rtt())
    load_after = load()
    table = print_breakdown(f"breakdown over {len(parts['frame written -> done'])} glove-sim "
                            "samples, 'done' = the sample callback", parts, load_before,
                            load_after)
    s = table["frame written -> done"]
    sh = table["host-added: read by the transport -> done"]
    cmd = "python bench/bench_latency.py"
    base = "a Python writer on the same pty path, write -> callback (exact)"
    what = "glove-sim frame written -> host callback latency (exact, one clock)"
    figures = [
        Figure(f"{what}, median", s["median_ms"], "ms", base + ", median", b["median_ms"],
               "lower", cmd),
        Figure(f"{what}, p99", s["p99_ms"], "ms", base + ", p99", b["p99_ms"], "lower", cmd),
        Figure(f"{what}, max", s["max_ms"], "ms", base + ", max", b["max_ms"], "lower", cmd),
        Figure("host-added latency (bytes read by the transport -> callback), glove-sim, p99",
               sh["p99_ms"], "ms", "the same for the Python writer's frames, p99",
               bh["p99_ms"], "lower", cmd),
        Figure("GET_STATUS command round trip, p99", r["p99_ms"], "ms",
               "a Python responder on the same pty and host path (exact), p99",
               br["p99_ms"], "lower", cmd),
    ]
    details = {f.name: {"load": os.getloadavg()[0], "load_text": f"{load_before} before, "
                        f"{during} during the glove-sim run, {load_after} after"}
               for f in figures}
    details[figures[1].name]["breakdown_ms"] = table
    report(figures, str(a.json) if a.json else None, details)
    print(f"Baseline write -> callback {b['median_ms']:.3f} / {b['p99_ms']:.3f} / "
          f"{b['max_ms']:.3f}; its host part {bh['median_ms']:.3f} / {bh['p99_ms']:.3f}. "
          f"Round trip {r['median_ms']:.3f} / {r['p99_ms']:.3f}; Python responder "
          f"{br['median_ms']:.3f} / {br['p99_ms']:.3f} ({load_after}).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
