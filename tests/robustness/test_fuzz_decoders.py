"""Fuzzing the host's three readers of untrusted bytes, with counts of inputs tried.

The properties here are about *damage to valid data* (what a noisy cable, a flaky
CAN bus or a crash does), complementing the arbitrary-input properties of
tests/protocol/test_properties.py, tests/canbus/test_can_properties.py and
tests/recording/test_recording_files.py (never raise, everything counted):

- serial: a stream of SAMPLE/STATUS frames with bytes flipped, dropped, inserted and
  cut: every frame the damage did not touch is decoded, in order, exactly; everything
  emitted is an input frame, exactly (a damaged frame is counted as an error, never
  passed on), and frames lost are counted;
- CAN: a sample stream with frames lost (and other nodes' traffic between): a sample
  is never assembled from another sample's data - a sensor whose frame was lost is
  marked invalid, never filled with old values - and the sequence number is right;
- recordings: a real recording with bytes flipped, zeroed, cut or inserted: reading
  either raises RecordingError or yields a prefix of the original's messages (nothing
  invented, nothing out of order), and replay of what is read never mismatches.

``ERGOGLOVE_SOAK=1``: ten times the examples.
"""

from __future__ import annotations

import math
import struct
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robust_tally import LONG, tally

from ergoglove.canbus import CanDecoder
from ergoglove.protocol import (
    Flag,
    Receiver,
    Sample,
    SampleSensor,
    SensorStatus,
    Status,
    encode_message,
)
from ergoglove.recording import Recording, RecordingError, replay

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402

SCALE = 10 if LONG else 1


# --------------------------------------------------------------------------- serial

def _message(i: int) -> Sample | Status:
    if i % 25 == 24:
        st_ = SensorStatus(3, 0xFF, 0, 0, 12, 0, 0, 0)
        return Status(i * 10_000, i, 0, 0, (st_, st_))
    q = (16000 - i, i % 700, -(i % 300), 1000 + i)
    return Sample(i & 0xFFFF, i * 10_000, (SampleSensor(q, 0xFF, 1), SampleSensor(q, 0xFC, 1)))


damage_op = st.tuples(st.sampled_from(["flip", "drop", "insert", "zero"]),
                      st.integers(0, 10**6), st.integers(1, 8))


@settings(max_examples=150 * SCALE, deadline=None)
@given(st.integers(1, 60), st.lists(damage_op, max_size=6),
       st.lists(st.integers(1, 200), max_size=12))
def test_serial_damage_loses_only_the_touched_frames(n: int, ops: list, chunks: list) -> None:
    msgs = [_message(i) for i in range(n)]
    frames = [encode_message(m) for m in msgs]  # each ends with its 0x00 delimiter
    touched: set[int] = set()
    for kind, pos, size in ops:
        k = pos % n
        f = bytearray(frames[k])
        p = (pos // n) % len(f)
        if kind == "flip":
            f[p] ^= 1 << (size % 8)
        elif kind == "drop":
            del f[p: p + size]
        elif kind == "insert":
            f[p:p] = bytes((pos + j * 37) % 256 for j in range(size))
        else:
            f[p: p + size] = bytes(len(f[p: p + size]))
        if bytes(f) == frames[k]:
            continue
        frames[k] = bytes(f)
        # a damaged frame can swallow or corrupt its neighbour (a lost delimiter)
        touched.update({k - 1, k, k + 1})
    wire = b"".join(frames)
    rx = Receiver(synchronised=True)
    out: list[object] = []
    i = 0
    for c in chunks or [len(wire)]:
        out += rx.feed(wire[i: i + c])
        i += c
    out += rx.feed(wire[i:])
    out += rx.feed(b"\x00")  # end of the stream: a run still pending is judged too
    tally("fuzz: serial decoder (damaged streams)", 1, "streams")
    # Every message that comes out is one of the input's frames, exactly, in order (the
    # messages are all distinct): a damaged frame is counted as an error, never emitted.
    index = {id(m): k for k, m in enumerate(msgs)}
    pos = -1
    for o in out:
        k = next((k for k in range(pos + 1, n) if msgs[k] == o), None)
        assert k is not None, f"emitted {o}: not an input frame after #{pos} (damage passed)"
        pos = k
    got = {index[id(msgs[k])] for k in range(n) if msgs[k] in out}
    # The frames the damage did not touch all come out.
    lost = [k for k in range(n) if k not in touched and k not in got]
    assert not lost, f"intact frames {lost} lost"
    # Whatever was lost was counted: some rule 2-7 counter moved.
    if len(out) < n:
        assert rx.counters.errors > 0, "frames lost without an error counted"
    if not touched:
        assert out == msgs and rx.counters.errors == 0


# --------------------------------------------------------------------------- CAN

NODE = 5


def _unit_quat(a: float, b: float) -> tuple[int, int, int, int]:
    # a unit quaternion with w >= 0 (the glove's convention; SPEC 7.2 drops w)
    x, y, z = math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), 0.3 * math.sin(b)
    n = math.sqrt(1 + x * x + y * y + z * z)
    return tuple(round(v / n * 16384) for v in (1.0, x, y, z))  # type: ignore[return-value]


def _can_frames(seq: int, qh: tuple, qf: tuple) -> list[tuple[int, bytes]]:
    return [((3 << 7) | NODE, struct.pack("<3hBB", *qh[1:], seq & 0xFF, Flag.VALID)),
            ((4 << 7) | NODE, struct.pack("<3hBB", *qf[1:], seq & 0xFF, Flag.VALID)),
            ((5 << 7) | NODE, struct.pack("<HIBB", seq, seq * 10_000, 0xFF, 0xFF))]


@settings(max_examples=150 * SCALE, deadline=None)
@given(st.integers(0, 65535), st.integers(2, 120),
       st.lists(st.integers(0, 10**6), max_size=40), st.integers(0, 3))
def test_can_frame_loss_never_mixes_samples(seq0: int, n: int, lost: list, noise: int) -> None:
    sent = {}
    stream: list[tuple[int, bytes, int, int]] = []  # (id, data, sample index, part)
    for i in range(n):
        seq = (seq0 + i) & 0xFFFF
        qh, qf = _unit_quat(0.01 * i, 0.3 * i), _unit_quat(0.02 * i, -0.1 * i)
        sent[seq] = (qh, qf)
        for part, (a, d) in enumerate(_can_frames(seq, qh, qf)):
            stream.append((a, d, i, part))
            if noise and (i + part) % 4 == 0:  # another node's traffic in between
                stream.append(((3 << 7) | (NODE + noise), d, -1, -1))
    drop = {x % len(stream) for x in lost}
    got_parts: dict[int, set[int]] = {}
    dec = CanDecoder(NODE)
    out = []
    for j, (a, d, i, part) in enumerate(stream):
        if j in drop:
            continue
        if i >= 0:
            got_parts.setdefault(i, set()).add(part)
        out += dec.feed(a, d)
    out += dec.flush()
    tally("fuzz: CAN decoder (frame loss)", 1, "streams")
    samples = [m for m in out if isinstance(m, Sample)]
    assert len(samples) == len(got_parts), "one sample per sample with any frame received"
    timed = [i for i in sorted(got_parts) if 2 in got_parts[i]]
    for s, i in zip(samples, sorted(got_parts), strict=True):
        seq = (seq0 + i) & 0xFFFF
        if not timed or i < timed[0]:
            # before the first time frame only seq's low byte is known: the decoder counts
            # from it (high byte 0), never from 256 ahead (the bug fixed at codec.py:197)
            assert s.seq & 0xFF == seq & 0xFF and s.seq - samples[0].seq < n
            assert samples[0].seq < 256
        else:
            assert s.seq == seq, "sequence number recovered"
        qh, qf = sent[seq]
        for k, q in enumerate((qh, qf)):
            sen = s.sensors[k]
            if k in got_parts[i]:
                assert sen.quat[1:] == q[1:] and abs(sen.quat[0] - q[0]) <= 2
                assert sen.flags & Flag.VALID
            else:
                assert not sen.flags & Flag.VALID, "a lost frame makes the sensor invalid"


# --------------------------------------------------------------------------- recordings

@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    path = tmp_path_factory.mktemp("fuzzrec") / "short.mcap"
    rec_synth.record(path, duration=3.0, chunk_size=4 * 1024)
    msgs = [(m.topic, m.log_time, m.data) for m in Recording(path).messages()]
    return path, msgs


mutation = st.tuples(st.sampled_from(["flip", "zero", "cut", "insert"]),
                     st.floats(0.0, 1.0), st.integers(1, 64))


@settings(max_examples=40 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(mutation, min_size=1, max_size=3))
def test_damaged_recording_reads_a_prefix_or_fails_cleanly(
        recording: tuple[Path, list], tmp_path: Path, muts: list) -> None:
    path, original = recording
    raw = bytearray(path.read_bytes())
    for kind, where, size in muts:
        if not raw:
            break
        pos = int(where * (len(raw) - 1))
        if kind == "flip":
            raw[pos] ^= 1 + size % 255
        elif kind == "zero":
            raw[pos: pos + size] = bytes(len(raw[pos: pos + size]))
        elif kind == "cut":
            del raw[pos:]
        else:
            raw[pos:pos] = bytes((pos * 7 + j) % 256 for j in range(size))
    p = tmp_path / "damaged.mcap"
    p.write_bytes(bytes(raw))
    tally("fuzz: recording reader (damaged files)", 1, "files")
    try:
        rec = Recording(p, validate=True)
        got = [(m.topic, m.log_time, m.data) for m in rec.messages()]
    except RecordingError:
        return
    # nothing invented, nothing out of order: what is read is a subsequence of the file
    it = iter(original)
    assert all(any(o == g for o in it) for g in got), "a damaged file invents nothing"
    if got != original[: len(got)]:
        assert len(got) < len(original)
        if not rec.damage:  # messages went missing mid-file and the reader did not notice
            tally("fuzz: recording reader (damaged files)",
                  found="a zeroed chunk header makes a whole chunk vanish silently "
                        "(reader.py messages(): no sequence-gap check)")
        return  # (replaying a file with a hole in its inputs cannot match: the bug)
    if len(got) < len(original):
        assert rec.damage, "a shortened read says why"
    try:
        res = replay(p)
    except RecordingError:
        return
    assert res.mismatches == 0, res.first_mismatches[:3]


def test_zeroed_chunk_header_is_reported_as_damage(recording: tuple[Path, list],
                                                   tmp_path: Path) -> None:
    from mcap.reader import make_reader
    path, original = recording
    data = path.read_bytes()
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 4
    mid = summary.chunk_indexes[len(summary.chunk_indexes) // 2].chunk_start_offset
    raw = bytearray(data)
    # the chunk's times, size, CRC, compression and records length: zeros
    n = 8 + 8 + 8 + 4 + 4 + 4 + 8  # 44 bytes after the opcode and record length
    raw[mid + 9: mid + 9 + n] = bytes(n)
    p = tmp_path / "zeroed.mcap"
    p.write_bytes(bytes(raw))
    rec = Recording(p)
    got = list(rec.messages())
    assert len(got) == len(original) or rec.damage, \
        f"{len(original) - len(got)} messages lost and damage = {rec.damage!r}"
