"""Recordings in-process: the MCAP file as the mcap library sees it, exact replay,
interrupted and damaged files, the pipeline's determinism, the mcap: transport."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import rec_synth
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from ergoglove.assistant import AssistantConfig
from ergoglove.pipeline import GloveClock, Pipeline, PipelineConfig
from ergoglove.recording import (
    SCHEMAS,
    T_DECISIONS,
    T_RAW,
    T_RULA,
    Recording,
    RecordingError,
    replay,
)
from ergoglove.recording.foxglove_channels import FOXGLOVE_TOPICS
from ergoglove.recording.schema import SchemaError, validate_message


def test_mcap_library_reads_channels_schemas_counts(synthetic_recording: Path) -> None:
    with open(synthetic_recording, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        # the exact channels, and Foxglove's standard ones beside them (test_foxglove.py)
        assert set(SCHEMAS) <= set(topics) <= set(SCHEMAS) | set(FOXGLOVE_TOPICS)
        for ch in (topics[t] for t in SCHEMAS):
            assert ch.message_encoding == "json"
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        counts = {c.topic: summary.statistics.channel_message_counts.get(c.id, 0)
                  for c in summary.channels.values()}
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        attachments = [a.name for a in r.iter_attachments()]
    assert counts[T_RAW] > 500 and counts["/glove/samples"] > 1300
    assert counts["/skeleton"] == 420
    assert counts[T_RULA] == counts["/angles"] == counts["/glove/samples"] + 420
    assert counts[T_DECISIONS] >= 4 and counts["/robot/commands"] >= counts[T_DECISIONS] - 1
    session = {k: json.loads(v) for k, v in meta["session"].items()}
    assert session["format"] == "ergoglove-recording"
    assert session["calibration"]["person"] == "p01"
    assert "scoring" in session["config"] and "mcap" in session["versions"]
    assert json.loads(meta["session_end"]["counts"]) == counts
    assert attachments == ["session.json"]


def test_every_message_matches_its_schema(synthetic_recording: Path) -> None:
    rec = Recording(synthetic_recording, validate=True)
    s = rec.scan()
    assert rec.complete and rec.damage is None
    assert s.messages == sum(s.counts.values()) > 5000


def test_validator_names_the_field(synthetic_recording: Path) -> None:
    m = next(Recording(synthetic_recording).messages([T_RULA]))
    validate_message(T_RULA, m.data)
    with pytest.raises(SchemaError, match=r"/rula.arm_score: expected integer"):
        validate_message(T_RULA, m.data | {"arm_score": "high"})
    with pytest.raises(SchemaError, match=r"/rula.scores: missing 'lower_arm'"):
        validate_message(T_RULA, m.data | {"scores": {"upper_arm": 1}})


def test_replay_reproduces_every_output_exactly(synthetic_recording: Path) -> None:
    res = replay(synthetic_recording)
    assert res.mismatches == 0, res.first_mismatches
    assert res.exact and res.complete
    rec = Recording(synthetic_recording).scan().counts
    for topic in ("/glove/samples", "/angles", T_RULA, T_DECISIONS):
        assert res.compared[topic] == rec[topic] > 0
    assert res.decisions == rec[T_DECISIONS] >= 4
    assert res.decoder["crc_errors"] == 1  # the corrupted frame, decoded again


def test_replay_check_is_not_vacuous(synthetic_recording: Path) -> None:
    """Scoring with another threshold changes decisions: replay must say so."""
    cfg = PipelineConfig(assistant=AssistantConfig(threshold=3))
    res = replay(synthetic_recording, config=cfg)
    assert res.mismatches > 0
    assert any("/assistant/decisions" in m or "/rula" in m for m in res.first_mismatches)


def test_replay_writes_a_rescored_copy(synthetic_recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "copy.mcap"
    replay(synthetic_recording, out=out)
    again = replay(out)
    assert again.exact and again.compared[T_RULA] == replay(synthetic_recording).compared[T_RULA]


def test_replay_paces_at_speed() -> None:
    clock = [0.0]
    slept: list[float] = []

    def sleep(s: float) -> None:
        slept.append(s)
        clock[0] += s

    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "r.mcap"
        rec_synth.record(p, duration=2.0)
        replay(p, speed=2.0, sleep=sleep, clock=lambda: clock[0])
    assert 0.9 < clock[0] < 1.2  # ~2.1 s of session time at twice real time


@pytest.mark.parametrize("fraction", [0.15, 0.5, 0.93])
def test_interrupted_file_reads_and_replays_its_prefix(short_recording: Path, tmp_path: Path,
                                                      fraction: float) -> None:
    data = short_recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    rec = Recording(cut)
    s = rec.scan()
    assert not rec.complete and "without the MCAP footer" in (rec.damage or "")
    res = replay(cut)
    assert res.mismatches == 0, res.first_mismatches
    assert res.compared.get(T_RULA, 0) == s.counts.get(T_RULA, 0)
    assert res.damage and not res.complete


def test_corrupted_chunk_is_reported_and_reading_goes_on(short_recording: Path,
                                                         tmp_path: Path) -> None:
    # 16 zeroed bytes in the middle: the damage is reported, and the reader goes on from
    # the next chunk of the file's own chunk index (issue 15), so messages after the
    # damage are still read. How many /rula messages the damaged chunk held depends on
    # where the bytes land (the session's metadata, which names the command line, moves
    # them), so the count is only bounded.
    data = bytearray(short_recording.read_bytes())
    mid = len(data) // 2
    data[mid: mid + 16] = bytes(16)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    rec = Recording(bad)
    s = rec.scan()
    assert rec.damage and not rec.complete and rec.skipped
    full = Recording(short_recording).scan()
    assert 0 < s.counts[T_RULA] <= full.counts[T_RULA]
    assert s.last_t is not None and full.first_t is not None and full.last_t is not None
    assert s.last_t > (full.first_t + full.last_t) / 2  # read past the middle of the file


@pytest.mark.parametrize("content", [b"", b"hello", b"\x89MCAP0\r\n" + b"\xff" * 40,
                                     b"{\"not\": \"mcap\"}"])
def test_not_a_recording_is_a_clean_error(tmp_path: Path, content: bytes) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(RecordingError):
        Recording(p).require_session()
        list(Recording(p).messages())


def test_missing_file_is_a_clean_error(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="cannot open"):
        Recording(tmp_path / "nope.mcap")


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_damaged_bytes_only_raise_recording_error(short_recording: Path, tmp_path: Path,
                                                       data: st.DataObject) -> None:
    raw = bytearray(short_recording.read_bytes())
    n = len(raw)
    for _ in range(data.draw(st.integers(1, 4))):
        kind = data.draw(st.sampled_from(["flip", "zero", "cut", "insert", "dup"]))
        pos = data.draw(st.integers(0, max(len(raw) - 1, 0)))
        if kind == "flip" and raw:
            raw[pos] ^= data.draw(st.integers(1, 255))
        elif kind == "zero":
            raw[pos: pos + data.draw(st.integers(1, 64))] = bytes(64)[:64]
        elif kind == "cut":
            del raw[pos:]
        elif kind == "insert":
            raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=32))
        elif kind == "dup":
            raw[pos:pos] = raw[max(0, pos - 200): pos]
    p = tmp_path / "fuzz.mcap"
    p.write_bytes(bytes(raw[: 2 * n]))
    try:
        rec = Recording(p, validate=True)
        list(rec.messages())
        replay(rec)
    except RecordingError:
        pass


def test_killed_writer_leaves_a_readable_file(tmp_path: Path) -> None:
    """Without close(): everything flushed is there, the reader recovers it."""
    import ergoglove.recording.writer as wmod
    p = tmp_path / "open.mcap"
    info = rec_synth.session_info()
    w = wmod.RecordingWriter(p, info, flush_interval=0.05)
    from ergoglove.recording import Session
    s = Session(Pipeline.from_config(info.calibration, info.config), w, robot_done_after=0.7)
    for kind, t, x in rec_synth.events(2.0):
        s.raw(t, x) if kind == "raw" else s.skeleton(x)
    w.flush()
    shutil.copy(p, tmp_path / "snapshot.mcap")  # the file as a kill -9 would leave it
    w.close()
    rec = Recording(tmp_path / "snapshot.mcap")
    counts = rec.scan().counts
    assert not rec.complete
    assert counts[T_RULA] == w.counts[T_RULA]
    assert replay(tmp_path / "snapshot.mcap").mismatches == 0


# --------------------------------------------------------------------------- pipeline


def test_pipeline_is_deterministic_and_refuses_time_going_back() -> None:
    cal, glove = rec_synth.calibration()
    outs = []
    for _ in range(2):
        p = Pipeline(cal)
        steps = []
        last = None
        for kind, _t, x in rec_synth.events(3.0):
            if kind == "skeleton":
                steps.append(p.push_skeleton(x))
                last = x
        outs.append([(s.frame.t, s.frame.scores, s.status) for s in steps if s])
        assert p.push_skeleton(last) is None  # the same timestamp again
        assert p.counters.rejected == 1 and "increase" in p.counters.last_rejection
    assert outs[0] == outs[1]
    q = np.array([1.0, 0, 0, 0])
    p = Pipeline(cal)
    assert p.push_glove(1.0, q, q) is not None
    assert p.push_glove(1.0, q, q) is None
    assert p.push_glove(1.01, np.zeros(4), q) is None


def test_pipeline_config_round_trips_through_json() -> None:
    from ergoglove.ergonomics.filters import OneEuroConfig
    c = PipelineConfig(assistant=AssistantConfig(threshold=3, execution_timeout_s=4.0),
                       smoothing=OneEuroConfig(beta=2.5))
    assert PipelineConfig.from_json(json.loads(json.dumps(c.to_json()))) == c
    assert PipelineConfig.from_json({"smoothing": None}).smoothing is None
    # A recording from before the assistant's hysteresis replays with the rules of then;
    # a current one keeps what it says.
    assert PipelineConfig.from_json({"assistant": {"threshold": 2}}).assistant.hysteresis_deg == 0
    assert c.to_json()["assistant"]["hysteresis_deg"] == 3.0
    with pytest.raises(ValueError, match="unknown keys"):
        PipelineConfig.from_json({"scoring": {"abduction": 3}})


def test_glove_clock_maps_device_time_and_always_increases() -> None:
    clock = GloveClock()
    rng = np.random.default_rng(1)
    out = []
    for i in range(3000):
        dev = i * 0.01
        host = 500.0 + dev * (1 + 40e-6) + 0.001 + abs(rng.normal(0, 0.003))
        out.append(clock(dev, host))
    assert np.all(np.diff(out) > 0)
    # late samples: within a millisecond of the true (drifting) host time of the device
    true = 500.0 + np.arange(3000) * 0.01 * (1 + 40e-6) + 0.001
    assert np.max(np.abs(np.array(out[-500:]) - true[-500:])) < 1e-3
    assert math.isfinite(out[-1])


# --------------------------------------------------------------------------- transport


def test_mcap_transport_feeds_the_glove_stream(synthetic_recording: Path) -> None:
    from ergoglove.recording.transport import register
    from ergoglove.stream import GloveStream
    from ergoglove.transport import TransportError, create_transport
    register()
    stream = GloveStream(create_transport(f"mcap:{synthetic_recording}?speed=0"))
    it = stream.samples()
    stream.start()
    n = sum(1 for _ in it)
    stream.close()
    assert n == Recording(synthetic_recording).scan().counts["/glove/samples"]
    assert stream.counters.crc_errors == 1
    with pytest.raises(TransportError):
        create_transport("mcap:/nonexistent.mcap").open()


@pytest.mark.parametrize("kind", ["mcap", "replay"])
def test_playback_transports_end_idle_keep_writes_and_refuse_after_close(
        synthetic_recording: Path, kind: str) -> None:
    # Both playbacks share PlaybackTransport: the same end, writes and closed state.
    from ergoglove.recording.transport import McapTransport
    from ergoglove.transport import PlaybackTransport, ReplayTransport, TransportError
    t: PlaybackTransport = (McapTransport(synthetic_recording, speed=0) if kind == "mcap"
                            else ReplayTransport(b"\x00abc\x00"))
    t.open()
    assert t.is_open
    got = b""
    while not t.exhausted:
        got += t.read(0.01)
    assert got and t.read(0.02) == b""  # the end is an idle link, not an error
    t.write(b"\x00cmd")
    t.max_written = 6
    t.write(b"more")  # kept until the cap is reached, then dropped
    t.write(b"dropped")
    assert bytes(t.written) == b"\x00cmdmore"
    t.close()
    assert not t.is_open and t.read(0.01) == b""
    with pytest.raises(TransportError, match="closed"):
        t.write(b"x")
