#!/usr/bin/env python3
"""End-to-end latency: the firmware writes a SAMPLE frame -> the assistant has decided on
it, over the pty, for the host build (build/glove-sim) and for the STM32F405 image under
QEMU (qemu-system-arm -M netduinoplus2, as tests/hil_qemu/qemu_glove.py launches it).

Host path measured: SerialTransport read thread -> Receiver -> GloveStream -> callback ->
Pipeline.push_sample (glove clock, StreamScorer, Assistant.update) -> verdict, with a
camera skeleton pushed every 1/30 s so the assistant evaluates real frames.

Method: the firmware's clock is not the host's, so latency_i = decided_i - (t_us_i +
offset), offset = the lower envelope of host - device time (bench_latency.py's method):
the figure is the latency above the fastest sample. Baseline (same run, same path, exact
because both ends use the host clock): a Python writer puts the frames on a pty at
100 Hz, stamping each write. Median and p99; ratio = baseline / measured.

    python bench/bench_e2e.py [--seconds S] [--no-qemu] [--json PATH]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import sys
import tempfile
import threading
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))
sys.path.insert(0, str(ROOT / "tests" / "recording"))
sys.path.insert(0, str(ROOT / "tests" / "hil_qemu"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rec_synth  # noqa: E402
import synth  # noqa: E402

from common import Figure, report, write_paced_samples  # noqa: E402
from ergoglove.cli.sim_glove import SimGlove  # noqa: E402
from ergoglove.pipeline import Pipeline  # noqa: E402
from ergoglove.protocol import Flag, SampleSensor  # noqa: E402
from ergoglove.stream import GloveSample, GloveStream  # noqa: E402
from ergoglove.transport import SerialTransport  # noqa: E402

POSE = {"abduction": 35.0, "elbow": 90.0}


def pct(xs: list[float], p: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(p / 100 * len(s)))]


class Decider:
    """The host's path behind the stream: pipeline + assistant, one verdict per sample."""

    def __init__(self) -> None:
        cal, self._glove = rec_synth.calibration()
        self.pipe = Pipeline(cal)
        self._sk = synth.skeleton(timestamp=0.0, arm="right", **POSE)
        self._next_sk = 0.0
        self.out: list[tuple[float, int, int]] = []  # (decided, t_us, seq)
        self.lock = threading.Lock()

    def quats(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        qh, qf = self._glove.for_pose(synth.body_points(arm="right", **POSE), "right")
        return (tuple(round(float(v) * 16384) for v in qh),
                tuple(round(float(v) * 16384) for v in qf))

    def on_sample(self, s: GloveSample) -> None:
        now = time.monotonic()
        if now >= self._next_sk:  # the camera, at 30 Hz on the host clock
            sk = type(self._sk)(self._sk.positions, timestamp=now, camera=self._sk.camera)
            with contextlib.suppress(ValueError):
                self.pipe.push_skeleton(sk)
            self._next_sk = now + 1 / 30
        self.pipe.push_sample(s)  # scored, then the assistant decides (or says why not)
        decided = time.monotonic()
        with self.lock:
            self.out.append((decided, s.t_us, s.seq))


def stream_on(port: str, seconds: float, synchronised: bool = True,
              before: Callable[[], None] | None = None) -> Decider:
    d = Decider()
    stream = GloveStream(SerialTransport(port), synchronised=synchronised)
    stream.add_sample_callback(d.on_sample)
    stream.start()
    try:
        if before is not None:
            before()
        time.sleep(seconds)
    finally:
        stream.close()
    return d


def envelope_latency(d: Decider, skip_s: float = 1.5) -> list[float]:
    with d.lock:
        rows = list(d.out)
    if not rows:
        raise SystemExit("no samples received")
    t_first = rows[0][0]
    offs = [t - tu * 1e-6 for t, tu, _ in rows if t - t_first >= skip_s]  # sensors booted
    base = min(offs)
    return [o - base for o in offs]


def baseline(seconds: float) -> list[float]:
    """Exact: a Python writer on a pty, stamping each write; the same host path."""
    master, slave = os.openpty()
    tty.setraw(slave)
    written: dict[int, float] = {}
    d = Decider()
    qh, qf = d.quats()
    blk_h = SampleSensor(qh, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    blk_f = SampleSensor(qf, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    stream = GloveStream(SerialTransport(os.ttyname(slave)), synchronised=False)
    stream.add_sample_callback(d.on_sample)
    stream.start()
    try:
        time.sleep(0.2)
        write_paced_samples(master, seconds, blk_h, blk_f, written)
    finally:
        stream.close()
        os.close(master)
        os.close(slave)
    with d.lock:
        return [t - written[seq] for t, _, seq in d.out if seq in written]


@contextlib.contextmanager
def glove_sim() -> Iterator[str]:
    with tempfile.TemporaryDirectory() as tmp:
        d = Decider()
        args = []
        for name, q in zip(("hand", "forearm"), d.quats(), strict=True):
            f = Path(tmp) / f"{name}.motion"
            line = " ".join(f"{v / 16384:.9f}" for v in q)
            f.write_text(f"0 {line}\n100000 {line}\n")
            args += [f"--motion-{name}", str(f)]
        with SimGlove(args) as sim:
            yield sim.port


@dataclass
class _QemuOptions:
    rate: int | None = None
    seq0: int | None = None
    t0_us: int | None = None
    faults: list[str] = field(default_factory=list)
    link_drop: str | None = None
    truth: bool = False
    store: Path | None = None
    seed: int | None = None


@contextlib.contextmanager
def qemu() -> Iterator[str]:
    import qemu_glove

    why = qemu_glove.missing_tools()
    if why:
        raise SystemExit(f"QEMU glove unavailable: {why} (or pass --no-qemu)")
    qemu_glove.build_image()
    with tempfile.TemporaryDirectory() as tmp:
        g = qemu_glove.QemuGlove(_QemuOptions(), Path(tmp))
        try:
            yield g.port
        finally:
            g.stop()


def summary(xs: list[float]) -> tuple[float, float]:
    return 1e3 * statistics.median(xs), 1e3 * pct(xs, 99)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--no-qemu", action="store_true")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    b_med, b_p99 = summary(baseline(a.seconds))
    with glove_sim() as port:
        s_med, s_p99 = summary(envelope_latency(stream_on(port, a.seconds + 1.5)))
    runs = [("glove-sim (host build)", s_med, s_p99)]
    if not a.no_qemu:
        with qemu() as port:
            q_med, q_p99 = summary(envelope_latency(stream_on(port, a.seconds + 1.5)))
        runs.append(("STM32F405 image under QEMU", q_med, q_p99))
    cmd = "python bench/bench_e2e.py"
    base = "a Python writer on the same pty and host path (exact)"
    figures = []
    for name, med, p99 in runs:
        figures += [
            Figure(f"end to end, firmware write -> assistant decision, {name}, median",
                   med, "ms", base + ", median", b_med, "lower", cmd),
            Figure(f"end to end, firmware write -> assistant decision, {name}, p99",
                   p99, "ms", base + ", p99", b_p99, "lower", cmd),
        ]
    report(figures, str(a.json) if a.json else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
