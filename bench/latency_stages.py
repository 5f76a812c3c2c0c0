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

import os
import statistics
from dataclasses import dataclass
from pathlib import Path

T_MOD = 1 << 32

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
#: host-added, split by what else the consumer did first (bench_e2e: a camera frame)
SPLITS = {
    "host-added, samples with a camera frame pushed before them": True,
    "host-added, samples alone": False,
}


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
    behind_frame: bool | None = None  # a camera frame was pushed first (None: no camera)


def breakdown(rows: list[Stamps], log: dict[int, tuple[int, float, float, float]]
              ) -> dict[str, list[float]]:
    """Per stage, the seconds of every sample found in the log. A seq the log lacks, or
    whose t_us differs (the 16-bit seq wrapped onto another sample), is left out."""
    out: dict[str, list[float]] = {k: [] for k in (*STAGES, *SPLITS)}
    for r in rows:
        for name, behind in SPLITS.items():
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


def load() -> str:
    """The machine's load average, for beside every figure (the bench is not alone)."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores"


def print_breakdown(title: str, parts: dict[str, list[float]], load_before: str,
                    load_after: str) -> dict[str, dict[str, float]]:
    print(f"{title} ({load_before} before, {load_after} after), median / p99 / max ms:")
    table = {}
    for name, xs in parts.items():
        if not xs:
            continue
        s = summary_ms(xs)
        table[name] = s
        print(f"  {name:58s} {s['median_ms']:7.3f} / {s['p99_ms']:7.3f} / {s['max_ms']:7.3f}")
    return table
