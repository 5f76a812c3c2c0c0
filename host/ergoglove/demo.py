"""The first demo: the glove built for the host, decoded live by the host codec.

`make demo` runs this until the full `ergoglove demo` (simulated worker, Baxter, live
monitor) replaces it. It starts build/glove-sim on stdin/stdout, decodes what it sends
and prints one line a second: samples, gaps, decoder errors and both quaternions.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from ergoglove.protocol import Flag, Identify, Receiver, Sample, Status

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ergoglove-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to run")
    ap.add_argument("--glove-sim", type=Path, default=ROOT / "build" / "glove-sim")
    a = ap.parse_args(argv)
    if not a.glove_sim.exists():
        print(f"error: {a.glove_sim} not found; run `make glove-sim`", file=sys.stderr)
        return 2
    proc = subprocess.Popen([str(a.glove_sim), "--duration", str(a.duration)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    rx = Receiver(synchronised=False)
    samples = gaps = 0
    last_seq: int | None = None
    last: Sample | None = None
    next_print = time.monotonic() + 1.0
    assert proc.stdout is not None
    while True:
        chunk = proc.stdout.read1(4096)  # type: ignore[attr-defined]
        if not chunk:
            break
        for m in rx.feed(chunk):
            if isinstance(m, Identify):
                print(f"glove: {m.board_name} firmware {'.'.join(map(str, m.fw_version))}, "
                      f"protocol {m.protocol_version}, {m.rate_hz} Hz")
            elif isinstance(m, Status):
                pass
            elif isinstance(m, Sample):
                samples += 1
                if last_seq is not None:
                    gaps += (m.seq - last_seq - 1) & 0xFFFF
                last_seq, last = m.seq, m
        if time.monotonic() >= next_print and last is not None:
            next_print += 1.0
            parts = []
            for name, s in (("hand", last.hand), ("forearm", last.forearm)):
                if s.flags & Flag.VALID:
                    q = " ".join(f"{v / 16384:+.3f}" for v in s.quat)
                    parts.append(f"{name} q=[{q}] calib={s.calib_stat:08b}")
                else:
                    parts.append(f"{name} (booting)")
            c = rx.counters
            print(f"seq {last.seq:5d}  samples {samples:5d}  gaps {gaps}  crc {c.crc_errors}  "
                  + "  ".join(parts))
    proc.wait()
    print(f"done: {samples} samples, {gaps} gaps, decoder {rx.counters}")
    return 0 if samples > 0 and gaps == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
