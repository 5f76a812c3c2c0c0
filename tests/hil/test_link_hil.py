"""The link itself: bytes corrupted on the line by a proxy pty, and the link cut and
restored (a USB unplug)."""

from __future__ import annotations

import os
import random
import select
import threading
import time
import tty
from dataclasses import dataclass, field

from hil_helpers import StartGlove, open_device, seq_gaps, wait_until

from ergoglove.protocol import FrameDecoder, MsgType, parse_sample


@dataclass
class Forwarded:
    kind: int  # message type, or -1 if the clean frame did not decode (never expected)
    seq: int | None  # SAMPLE seq
    damage: str | None  # None, "flip", "drop", "dup"


@dataclass
class CorruptingProxy:
    """Sits between the glove's pty and a new pty the host opens. Device-to-host frames
    are forwarded whole; every ``every``-th one gets one byte flipped (never into 0x00),
    dropped or duplicated at a random position. Host-to-device bytes pass unchanged.
    Nothing is forwarded before ``forward`` is set (so the host sees only frames sent
    after it opened the port)."""

    glove_port: str
    every: int = 5
    seed: int = 7
    forward: threading.Event = field(default_factory=threading.Event)
    stop: threading.Event = field(default_factory=threading.Event)
    log: list[Forwarded] = field(default_factory=list)

    def start(self) -> str:
        self.gfd = os.open(self.glove_port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.gfd)
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.slave_path = os.ttyname(slave)
        self._slave = slave  # kept open so the master never sees a hang-up
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        return self.slave_path

    def _run(self) -> None:
        rng = random.Random(self.seed)
        pending = b""
        n = 0
        while not self.stop.is_set():
            r, _, _ = select.select([self.gfd, self.master], [], [], 0.05)
            if self.master in r:
                os.write(self.gfd, os.read(self.master, 4096))
            if self.gfd not in r:
                continue
            data = pending + os.read(self.gfd, 4096)
            *runs, pending = data.split(b"\x00")
            out = bytearray()
            for run in runs:
                if not self.forward.is_set() or not run:
                    continue
                n += 1
                fd = FrameDecoder(synchronised=True)
                fr = fd.feed(run + b"\x00")
                kind, seq = -1, None
                if fr:
                    kind = fr[0][0]
                    if kind == MsgType.SAMPLE:
                        seq = parse_sample(fr[0][1]).seq
                damage = None
                if n > 3 and n % self.every == 0:
                    damage = ("flip", "drop", "dup")[(n // self.every) % 3]
                    b = bytearray(run)
                    i = rng.randrange(len(b))
                    if damage == "flip":
                        mask = 1 << rng.randrange(8)
                        if b[i] ^ mask == 0:
                            mask = 0xFF
                        b[i] ^= mask
                    elif damage == "drop":
                        del b[i]
                    else:
                        b.insert(i, b[i])
                    run = bytes(b)
                self.log.append(Forwarded(kind, seq, damage))
                out += run + b"\x00"
            if out:
                os.write(self.master, bytes(out))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        for fd in (self.gfd, self.master, self._slave):
            os.close(fd)


def test_corrupted_bytes_lose_only_the_damaged_frames(start_glove: StartGlove) -> None:
    glove = start_glove()
    proxy = CorruptingProxy(glove.port)
    port = proxy.start()
    dev, rec = open_device(port)
    try:
        time.sleep(0.1)  # the host has opened (and flushed) the port
        proxy.forward.set()
        wait_until(lambda: len(proxy.log) >= 400, 8, "400 forwarded frames")
        proxy.forward.clear()
        time.sleep(0.3)  # everything forwarded has been read
        counters = dev.stream.counters.copy()
    finally:
        dev.close()
        proxy.close()
    log = proxy.log
    assert all(f.kind != -1 for f in log), "the glove sent a frame that does not decode"
    damaged = [f for f in log if f.damage]
    assert {f.damage for f in damaged} == {"flip", "drop", "dup"}
    assert len(damaged) >= 70
    # the first forwarded frame is lost to synchronisation (SPEC 1.3), uncounted
    clean_after_first = [f for f in log[1:] if not f.damage]
    assert log[0].damage is None
    # exactly the damaged frames are lost, each counted once as a framing error
    assert counters.frames == len(clean_after_first)
    assert counters.crc_errors + counters.truncated + counters.malformed \
        + counters.bad_version + counters.unknown_type + counters.oversize == len(damaged)
    assert counters.crc_errors > 0 and counters.truncated >= 0
    # and the samples missing are exactly the damaged SAMPLEs
    got = [s.seq for s in rec.snapshot()]
    want = [f.seq for f in log[1:] if f.kind == MsgType.SAMPLE and not f.damage]
    assert got == want
    # gaps are seen between received samples: a damaged last sample is not one yet
    lost = [f.seq for f in damaged if f.kind == MsgType.SAMPLE]
    inside = [q for q in lost if (q - got[0]) % 65536 < (got[-1] - got[0]) % 65536]
    assert len(lost) - len(inside) <= 1
    assert dev.stream.stats.gaps == len(inside) > 50


def test_link_cut_and_restored_resumes_by_itself(start_glove: StartGlove) -> None:
    glove = start_glove(link_drop="1.5:1.0")
    dev, rec = open_device(glove.port, stale_after=0.1)
    transport = dev.stream.transport
    try:
        wait_until(lambda: not dev.stream.is_stale(), 3, "valid samples")
        n_before_drop = len(rec.samples)
        wait_until(lambda: getattr(transport, "disconnects", 0) >= 1, 3, "the link to drop")
        wait_until(lambda: dev.stream.reconnects >= 1, 4, "the transport to reconnect")
        k = len(rec.samples)
        wait_until(lambda: len(rec.samples) >= k + 100, 3, "100 samples after the cut")
        # commands work again on the new connection
        assert dev.identify().board_name == glove.board_name
    finally:
        dev.close()
    samples = rec.snapshot()
    gaps = seq_gaps(samples)
    assert n_before_drop > 0
    assert len(gaps) == 1, gaps  # one hole: the samples produced while unplugged
    a, b = gaps[0]
    missing = (b - a) % 65536 - 1
    assert 80 <= missing <= 130, missing  # ~1 s at 100 Hz
    assert dev.stream.stats.gaps == missing
    # the staleness signal went up during the cut and down after it
    kinds = [s for _, s in rec.stale_events]
    assert True in kinds and kinds[-1] is False
