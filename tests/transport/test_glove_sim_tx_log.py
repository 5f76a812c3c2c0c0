"""glove-sim --tx-log: the time each SAMPLE frame was made and written, on the host's
clock, for the latency breakdown (bench/bench_latency.py, bench_e2e.py). Every sample
the host got is in it with its own t_us, and the times are causal on one clock: the
sample's time <= frame queued <= write() called <= returned, and the write began
before the host's read of those bytes returned."""

from __future__ import annotations

import threading
from pathlib import Path

from ergoglove.sim.glove_sim import SimGlove
from ergoglove.stream import GloveSample, GloveStream
from ergoglove.transport import SerialTransport

T_MOD = 1 << 32


def read_log(path: Path) -> dict[int, tuple[int, int, int, int]]:
    out = {}
    for line in path.read_text().splitlines():
        seq, t_us, made, write, ret = (int(v) for v in line.split())
        out[seq] = (t_us, made, write, ret)
    return out


def test_every_received_sample_is_logged_with_causal_times(tmp_path: Path) -> None:
    log = tmp_path / "tx.log"
    rows: list[tuple[int, int, float, float]] = []
    enough = threading.Event()
    with SimGlove(["--clock-monotonic", "--tx-log", str(log)]) as sim:
        tr = SerialTransport(sim.port)
        stream = GloveStream(tr)

        def on_sample(s: GloveSample) -> None:
            assert tr.last_rx_time is not None
            rows.append((s.seq, s.raw.t_us, tr.last_rx_time, s.host_time))
            if len(rows) >= 80:
                enough.set()

        stream.add_sample_callback(on_sample)
        stream.start()
        try:
            assert enough.wait(15), f"{len(rows)} samples"
        finally:
            stream.close()
    logged = read_log(log)  # complete: glove-sim closes it on SIGTERM
    seqs = sorted(logged)
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # every frame sent, once
    for seq, t_us, rx, handed in rows:
        assert seq in logged, seq
        l_t_us, made, write, ret = logged[seq]
        assert l_t_us == t_us
        t_dev = made - ((made - t_us) % T_MOD)  # the 32-bit stamp on the whole clock
        assert made - t_dev < 1_000_000  # the same sample, not one 71 minutes before
        assert t_dev <= made <= write <= ret
        assert write <= rx * 1e6 + 1  # µs truncation: the read cannot end before the write began
        assert rx <= handed
