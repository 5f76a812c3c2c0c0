#!/usr/bin/env python3
"""End-to-end latency: a SAMPLE -> the assistant has decided on it, over the pty, exact.

Host path measured: SerialTransport read thread -> Receiver -> GloveStream -> callback ->
Pipeline.push_sample (glove clock, StreamScorer, Assistant.update) -> verdict, with a
camera skeleton pushed every 1/30 s so the assistant evaluates real frames. The decider
plays a robot that completes every move at once (``Pipeline.robot_done``), so decisions
keep being made and every sample takes the assistant's full path, not the early return
of "executing".

Method, one clock, nothing subtracted, figures from the first sample with both sensors
valid, median / p99 / max:
- glove-sim (``--clock-monotonic``: t_us is the host's CLOCK_MONOTONIC): decided - t_us
  (the sample's time in the firmware), and the host-added part, decided - the time the
  bytes were handed to the stream;
- baseline (same run, same host path): a Python writer puts the frames on a pty at 100 Hz,
  stamping each write: decided - written, and its host-added part likewise;
- ``--qemu``: the STM32F405 image under QEMU (its clock is QEMU's, not the host's, so only
  the host-added part is exact and only that is reported).

    python bench/bench_e2e.py [--seconds S] [--qemu] [--json PATH]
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
        # (decided, raw t_us, seq, bytes handed to the stream)
        self.out: list[tuple[float, int, int, float]] = []
        self.decisions = 0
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
        _, step = self.pipe.push_sample(s)  # scored, then the assistant decides (or not)
        decided = time.monotonic()
        if step is not None and step.decision is not None:
            self.decisions += 1
            self.pipe.robot_done(step.decision.id)  # the move is done: decide again
        if not self.out and not (s.hand.valid and s.forearm.valid):
            return  # the sensors still booting: figures start at the first valid sample
        with self.lock:
            self.out.append((decided, s.raw.t_us, s.seq, s.host_time))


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


T_MOD = 1 << 32


def device_time(t_us: int, host_now: float) -> float:
    """Host-clock time of a 32-bit CLOCK_MONOTONIC microsecond stamp before ``host_now``."""
    now_us = int(host_now * 1e6)
    return (now_us - ((now_us - t_us) % T_MOD)) * 1e-6


def exact_latency(d: Decider) -> tuple[list[float], list[float]]:
    """(t_us -> decided, handed to the stream -> decided) per sample, seconds."""
    with d.lock:
        rows = list(d.out)
    if not rows:
        raise SystemExit("no valid samples received")
    return ([t - device_time(tu, t) for t, tu, _, _ in rows],
            [t - h for t, _, _, h in rows])


def baseline(seconds: float) -> tuple[list[float], list[float]]:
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
        rows = [(t, seq, h) for t, _, seq, h in d.out if seq in written]
    return [t - written[seq] for t, seq, _ in rows], [t - h for t, _, h in rows]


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
        with SimGlove([*args, "--clock-monotonic"]) as sim:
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


def summary(xs: list[float]) -> tuple[float, float, float]:
    return 1e3 * statistics.median(xs), 1e3 * pct(xs, 99), 1e3 * max(xs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--qemu", action="store_true", help="also the STM32F405 image (host part)")
    ap.add_argument("--no-qemu", action="store_true", help=argparse.SUPPRESS)  # the old default
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    b_tot, b_host = baseline(a.seconds)
    with glove_sim() as port:
        d = stream_on(port, a.seconds + 1.5)
    s_tot, s_host = exact_latency(d)
    cmd = "python bench/bench_e2e.py"
    base = "a Python writer on the same pty and host path, write -> decision (exact)"
    what = "end to end, glove-sim sample (t_us) -> assistant decision (exact, one clock)"
    figures = []
    for stat, i in (("median", 0), ("p99", 1), ("max", 2)):
        figures.append(Figure(f"{what}, {stat}", summary(s_tot)[i], "ms", f"{base}, {stat}",
                              summary(b_tot)[i], "lower", cmd))
    figures.append(Figure(
        "end to end, host-added (bytes handed to the stream -> decision), glove-sim, p99",
        summary(s_host)[1], "ms", "the same for the Python writer's frames, p99",
        summary(b_host)[1], "lower", cmd))
    if a.qemu:
        with qemu() as port:
            dq = stream_on(port, a.seconds + 1.5)
        _, q_host = exact_latency(dq)
        figures.append(Figure(
            "end to end, host-added (bytes handed to the stream -> decision), STM32F405 "
            "image under QEMU, p99", summary(q_host)[1], "ms",
            "the same for the Python writer's frames, p99", summary(b_host)[1], "lower", cmd))
    report(figures, str(a.json) if a.json else None)
    print(f"glove-sim: {len(s_tot)} samples, {d.decisions} decisions (each move completed "
          "at once); median / p99 / max ms: sample -> decision "
          + " / ".join(f"{v:.3f}" for v in summary(s_tot)) + "; of it the host "
          + " / ".join(f"{v:.3f}" for v in summary(s_host)) + "; baseline write -> decision "
          + " / ".join(f"{v:.3f}" for v in summary(b_tot)) + ", its host part "
          + " / ".join(f"{v:.3f}" for v in summary(b_host)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
