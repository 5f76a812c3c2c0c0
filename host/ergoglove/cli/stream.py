"""``ergoglove stream --port PORT [--count N] [--json]``: print decoded samples and a
summary (received, gaps, CRC errors, rate) on stderr."""

from __future__ import annotations

import argparse
import json
import sys
import time

from ..stream import GloveSample, GloveStream
from ..transport import create_transport
from ._common import CliError, add_port_args, interrupted_exit, no_data


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("stream", help="print decoded samples",
                       description="Decode the glove's stream and print each sample "
                       "(JSON lines with --json); a summary goes to stderr at the end.")
    add_port_args(p)
    p.add_argument("--count", "-n", type=int, default=0,
                   help="stop after N samples (default: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="one JSON object per sample")
    p.add_argument("--quiet", "-q", action="store_true", help="only the summary")
    p.set_defaults(run=run)


def _line(s: GloveSample) -> str:
    def q(r: object) -> str:
        from ..stream import SensorReading
        assert isinstance(r, SensorReading)
        if not r.valid:
            return f"{'-- invalid --':<31} flags {r.flags:#04x}"
        c = r.calib
        return (" ".join(f"{v:+.4f}" for v in r.quat)
                + f" cal {c.sys}{c.gyr}{c.acc}{c.mag}")
    gap = f"  GAP {s.gap}" if s.gap else ""
    return f"{s.seq:5d} {s.t_us / 1e6:12.6f}  hand {q(s.hand)}  forearm {q(s.forearm)}{gap}"


def run(a: argparse.Namespace) -> int:
    if a.count < 0:
        raise CliError("--count must be >= 0")
    transport = create_transport(a.port, baudrate=a.baudrate)
    stream = GloveStream(transport)
    it = stream.samples(timeout=a.timeout)
    stream.start()
    t0 = time.monotonic()
    n = 0
    gaps = 0
    interrupted = False
    try:
        for s in it:
            if n:
                gaps += s.gap
            n += 1
            if not a.quiet:
                print(json.dumps(s.to_json()) if a.json else _line(s), flush=a.json)
            if a.count and n >= a.count:
                break
    except TimeoutError:
        if n == 0:
            raise no_data(a.port, f"within {a.timeout:g} s") from None
        print(f"ergoglove: samples stopped for {a.timeout:g} s", file=sys.stderr)
    except KeyboardInterrupt:
        interrupted = True  # the summary still counts what arrived
    finally:
        elapsed = time.monotonic() - t0
        stream.close()
    c = stream.counters
    print(f"received {n} samples in {elapsed:.2f} s, gaps {gaps}, "
          f"CRC errors {c.crc_errors}, rate hand {stream.rate(0):.1f} Hz forearm "
          f"{stream.rate(1):.1f} Hz; decoder {c.as_dict()}", file=sys.stderr)
    if interrupted:
        return interrupted_exit()
    if n == 0:
        raise no_data(a.port)
    return 0
