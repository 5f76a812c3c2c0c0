"""The latency breakdown shared by bench_latency.py and bench_e2e.py: where the time of
one SAMPLE goes, stage by stage, every stamp on the host's CLOCK_MONOTONIC.

glove-sim runs with ``--clock-monotonic`` (its t_us is that clock, mod 2^32) and
``--tx-log`` (per SAMPLE: the frame queued, the write() of its last byte called and
returned, in whole microseconds). The host adds the time its serial read thread took
the bytes from the OS (``Transport.last_rx_time``), the time the stream took them
(``GloveSample.host_time``) and the time the consumer was done. Nothing is estimated or
subtracted; every figure is from the first sample with both sensors valid.
"""

from __future__ import annotations

import gc
import os
import statistics
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

T_MOD = 1 << 32
ROOT = Path(__file__).resolve().parents[1]

#: stage name -> (from, to) of the stamps of one sample, in order along the path
STAGES = {
    "sensor reads (t_us -> frame queued, firmware)": ("t", "made"),
    "queued -> write() called (glove-sim)": ("made", "write"),
    "write() -> read by the transport thread (pty, scheduling)": ("write", "rx"),
    "read -> handed to the stream (transport thread)": ("rx", "handed"),
    "handed to the stream -> done (decode, dispatch, consumer)": ("handed", "done"),
    "host-added: read by the transport -> done": ("rx", "done"),
    "frame written -> done": ("write", "done"),
    "sample (t_us) -> done": ("t", "done"),
}
#: host-added, split by what else the consumer did first (bench_e2e: a camera frame was
#: being scored on the camera's thread when the sample came, so it waited for it)
SPLITS = {
    "host-added, samples that came while a camera frame was scored": True,
    "host-added, samples alone": False,
}
#: measured beside the stages, not of the same samples
FLOOR = "floor: a C writer -> a C reader blocked in read() on a pty (no Python)"
FLOOR_FIFO = ("floor, the C reader at SCHED_FIFO (as SerialTransport(realtime=True)): a C "
              "writer -> a C reader on a pty")
#: bench_e2e again with the read thread at SCHED_FIFO (SerialTransport(realtime=True))
REALTIME = ("write() -> read by the transport thread, read thread at SCHED_FIFO",
            "frame written -> done, read thread at SCHED_FIFO (realtime=True)",
            "host-added, read thread at SCHED_FIFO (realtime=True)")
GC = "garbage collector pauses during the run (any thread)"
GC_HIT = "host-added, samples a garbage collection fell within"
#: bench_e2e again beside a thread computing 5 ms in every 50 ms (a monitor's drawing),
#: at Python's default switch interval and at the one a read thread sets
DRAWING = {
    interval: (f"frame written -> done beside a drawing thread, switch interval {what}",
               f"host-added beside a drawing thread, switch interval {what}")
    for interval, what in ((5e-3, "5 ms (Python's default)"),
                           (1e-4, "0.1 ms (transport/switch.py)"))}
#: bench_e2e again with the camera frame scored on the read thread in front of the
#: glove sample it came before (``--camera inline``, the place it had before issue 18)
INLINE = ("host-added, samples with a camera frame scored in front of them on the read "
          "thread (the old place)")
#: bench_e2e's host path alone, in process, no pty and no camera: what the same work
#: costs with the caches warm, and at the glove's pace (the process sleeps between)
HOT = "host path alone, handed -> decided, back to back (in process, no pty)"
SPACED = "host path alone, handed -> decided, one per 10 ms (in process, no pty)"
#: the same at the same pace, the thread busy-waiting between instead of sleeping: its
#: core never idles, so nothing else is given it meanwhile - what SPACED costs beyond it
#: is what an idle core costs the next sample (docs/reliability.md), not more work
SPACED_SPIN = ("host path alone, handed -> decided, one per 10 ms, the thread spinning "
               "between (its core never idle; in process, no pty)")
#: record's path: the Session writing an MCAP recording (its Foxglove channels too)
SESSION_SPACED = ("record's path alone (Session + MCAP recording), handed -> on_step, one "
                  "per 10 ms (in process, no pty)")
#: bench_e2e: the read thread's wall time against its own CPU time (time.thread_time_ns)
#: between four stamps of each sample (bytes read, the sample callback, scored - the
#: assistant called - and decided): where wall >> CPU the thread was off the CPU
#: (preempted, or waiting for the GIL or the pipeline's lock), where they match it is our
#: code running; segment -> (from, to) of the stamps
CPU_SEGMENTS = {
    "read -> sample callback (decode, tracker, dispatch)": (0, 1),
    "callback -> scored (glove clock, scorers)": (1, 2),
    "scored -> decided (assistant, step)": (2, 3),
    "read -> decided": (0, 3),
}
CPU_KINDS = ("wall", "on the read thread's CPU", "off the CPU (wall - CPU)")
CPU_ROWS = tuple(f"{seg}: {kind}" for seg in CPU_SEGMENTS for kind in CPU_KINDS)
#: bench_e2e's headline run cut into WINDOW_S pieces, each piece's host-added: how far
#: the p99 of the same code moves within one run on this machine
WINDOW_S = 10.0
WINDOWS = 3  # the table's rows: a default (30 s) run's


def window_row(i: int) -> str:
    return (f"host-added, seconds {i * WINDOW_S:g}-{(i + 1) * WINDOW_S:g} of the headline "
            "run")


def windows(rows: list[Stamps]) -> dict[str, list[float]]:
    """The run's host-added per WINDOW_S of it (from its first valid sample; a last piece
    shorter than WINDOW_S is left out): the p99 of each piece beside the run's."""
    if not rows:
        return {}
    t0 = rows[0].rx
    pieces: dict[int, list[float]] = {}
    for r in rows:
        pieces.setdefault(int((r.rx - t0) // WINDOW_S), []).append(r.done - r.rx)
    whole = int((rows[-1].rx - t0) // WINDOW_S)  # the pieces before it are whole
    return {window_row(i): pieces.get(i, []) for i in range(whole)}


#: the run those four stamps are taken in (a run of its own: they are inside the
#: host-added window, three thread_time_ns system calls and a wrapper of the assistant),
#: its host-added beside them
STAMPED = "host-added, the run with the CPU split's stamps (below)"
#: bench_e2e: record's path over glove-sim (LiveRecorder, Session, an MCAP recording, a
#: live camera at 30 Hz), 'done' = on_step; with the records written after the decisions
#: (recording/session.py) and, for comparison, each at once (the order before issue 18)
RECORD = {
    at_once: (f"record's path (LiveRecorder, Session, MCAP, camera), {what}: frame "
              "written -> on_step",
              f"record's path (LiveRecorder, Session, MCAP, camera), {what}: host-added")
    for at_once, what in ((False, "records after the decisions"),
                          (True, "each record written at once (the old order)"))}
EXTRA = (*(window_row(i) for i in range(WINDOWS)), FLOOR, FLOOR_FIFO, *REALTIME, GC, GC_HIT,
         INLINE, HOT, SPACED, SPACED_SPIN, SESSION_SPACED,
         *(row for rows in RECORD.values() for row in rows),
         *(row for rows in DRAWING.values() for row in rows), STAMPED, *CPU_ROWS)


def pct(xs: list[float], p: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(p / 100 * len(s)))]


def summary_ms(xs: list[float]) -> dict[str, float]:
    return {"n": len(xs), "median_ms": 1e3 * statistics.median(xs),
            "p99_ms": 1e3 * pct(xs, 99), "max_ms": 1e3 * max(xs)}


def device_time(t_us: int, host_now: float) -> float:
    """Host-clock time of a 32-bit CLOCK_MONOTONIC microsecond stamp before ``host_now``."""
    now_us = int(host_now * 1e6)
    return (now_us - ((now_us - t_us) % T_MOD)) * 1e-6


def read_tx_log(path: Path) -> dict[int, tuple[int, float, float, float]]:
    """glove-sim --tx-log: seq -> (t_us, made, write called, write returned), seconds."""
    out: dict[int, tuple[int, float, float, float]] = {}
    for line in path.read_text().splitlines():
        seq, t_us, made, write, ret = (int(v) for v in line.split())
        out[seq] = (t_us, made * 1e-6, write * 1e-6, ret * 1e-6)
    return out


@dataclass
class Stamps:
    """One sample's stamps on the host side: seq, raw t_us, read, handed, done."""

    seq: int
    t_us: int
    rx: float
    handed: float
    done: float
    behind_frame: bool | None = None  # a camera frame held it (None: no camera)
    #: perf_counter_ns and thread_time_ns of the read thread at read, callback, scored,
    #: decided (CPU_SEGMENTS; None: not stamped)
    wall_ns: tuple[int, int, int, int] | None = None
    cpu_ns: tuple[int, int, int, int] | None = None


def cpu_split(rows: list[Stamps]) -> dict[str, list[float]]:
    """CPU_ROWS: per segment, its wall, on-CPU and off-CPU seconds over the samples with
    both stamps."""
    out: dict[str, list[float]] = {k: [] for k in CPU_ROWS}
    for r in rows:
        if r.wall_ns is None or r.cpu_ns is None:
            continue
        for seg, (a, b) in CPU_SEGMENTS.items():
            wall = (r.wall_ns[b] - r.wall_ns[a]) * 1e-9
            cpu = (r.cpu_ns[b] - r.cpu_ns[a]) * 1e-9
            for kind, v in zip(CPU_KINDS, (wall, cpu, wall - cpu), strict=True):
                out[f"{seg}: {kind}"].append(v)
    return out


def breakdown(rows: list[Stamps], log: dict[int, tuple[int, float, float, float]]
              ) -> dict[str, list[float]]:
    """Per stage, the seconds of every sample found in the log. A seq the log lacks, or
    whose t_us differs (the 16-bit seq wrapped onto another sample), is left out."""
    camera = any(r.behind_frame is not None for r in rows)  # else the splits are not
    out: dict[str, list[float]] = {k: [] for k in (*STAGES, *(SPLITS if camera else ()))}
    for r in rows:
        for name, behind in SPLITS.items() if camera else ():
            if r.behind_frame is behind:
                out[name].append(r.done - r.rx)
        entry = log.get(r.seq)
        if entry is None or entry[0] != r.t_us:
            continue
        _, made, write, _ret = entry
        at = {"t": device_time(r.t_us, made), "made": made, "write": write, "rx": r.rx,
              "handed": r.handed, "done": r.done}
        for name, (a, b) in STAGES.items():
            out[name].append(at[b] - at[a])
    return out


def pty_floor(seconds: float, period_us: int = 10_000, fifo: bool = False) -> list[float]:
    """write() -> read() returned, seconds, of bench/c/pty_floor.c (built here with cc)
    at the glove's 100 Hz: what the pty and the scheduler cost with no Python at all.
    ``fifo``: the reader at SCHED_FIFO (empty if the kernel refuses it)."""
    exe = ROOT / "build" / "bench" / "pty_floor"
    src = ROOT / "bench" / "c" / "pty_floor.c"
    if not exe.exists() or exe.stat().st_mtime < src.stat().st_mtime:
        exe.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(["cc", "-std=c11", "-O2", "-Wall", "-o", str(exe), str(src), "-lutil"],
                       check=True)
    n = max(1, int(seconds * 1e6 / period_us))
    run = subprocess.run([str(exe), str(n), str(period_us), *(["fifo"] if fifo else [])],
                         capture_output=True, text=True, timeout=seconds + 30)
    if fifo and run.returncode == 3:
        return []  # SCHED_FIFO refused: said as "none" beside the rows
    run.check_returncode()
    out = run.stdout
    return [int(line.split()[1]) * 1e-9 for line in out.splitlines()]


@dataclass
class GcPauses:
    """Every collection while it is installed: (start, end, generation), monotonic."""

    pauses: list[tuple[float, float, int]] = field(default_factory=list)
    _t0: float = 0.0

    def _cb(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.monotonic()
        else:
            self.pauses.append((self._t0, time.monotonic(), info["generation"]))

    def within(self, rows: list[Stamps]) -> list[float]:
        """Host-added of the samples whose read -> done held a collection."""
        return [r.done - r.rx for r in rows
                if any(r.rx <= b and a <= r.done for a, b, _ in self.pauses)]

    def add_to(self, parts: dict[str, list[float]], rows: list[Stamps]) -> None:
        parts[GC] = [b - a for a, b, _ in self.pauses]
        parts[GC_HIT] = self.within(rows)


@contextmanager
def gc_pauses() -> Iterator[GcPauses]:
    g = GcPauses()
    gc.callbacks.append(g._cb)
    try:
        yield g
    finally:
        gc.callbacks.remove(g._cb)


def load() -> str:
    """The machine's load average, for beside every figure (the bench is not alone)."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores"


def print_breakdown(title: str, parts: dict[str, list[float]], load_before: str,
                    load_after: str) -> dict[str, dict[str, float]]:
    print(f"{title} ({load_before} before, {load_after} after), median / p99 / max ms (n):")
    table = {}
    for name, xs in parts.items():
        if not xs:  # measured, and no sample was such: said so, not "not measured"
            table[name] = {"n": 0}
            print(f"  {name:66s} none")
            continue
        s = summary_ms(xs)
        table[name] = s
        print(f"  {name:66s} {s['median_ms']:7.3f} / {s['p99_ms']:7.3f} / {s['max_ms']:7.3f}"
              f" ({len(xs)})")
    return table
