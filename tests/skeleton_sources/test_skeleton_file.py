"""Recorded skeleton files: round trips in both encodings, every source's naming through
the adapters, each kind of bad line (raised with file:line, or skipped and counted),
the handedness check, and property tests that the parsers only ever raise their error."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from skeleton_helpers import native, tracker_joints

from ergoglove.ergonomics import sources as adapters
from ergoglove.ergonomics.skeleton import JOINTS, MirroredSkeletonError, Skeleton
from ergoglove.skeleton_sources import (
    FileSource,
    RawFrame,
    SkeletonFormatError,
    SkeletonSourceError,
    SkeletonWriter,
    open_source,
    read_file,
    write_frames,
)
from ergoglove.skeleton_sources.file import read_raw_frames
from ergoglove.skeleton_sources.frames import CsvFrameParser, parse_json_frame, to_skeleton


def frames(n: int = 5) -> list[Skeleton]:
    return [native(0.1 + i / 30.0, flex=0.1 * i) for i in range(n)]


def same(a: Skeleton, b: Skeleton) -> None:
    np.testing.assert_array_equal(a.positions, b.positions)
    assert float(a.timestamp) == float(b.timestamp)
    np.testing.assert_array_equal(a.up, b.up)
    np.testing.assert_array_equal(a.camera, b.camera)


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_round_trip_is_exact(tmp_path: Path, suffix: str) -> None:
    src = frames()
    # A missing joint survives the trip as missing.
    src[2] = src[2].with_joint("nose", [np.nan] * 3)
    path = tmp_path / f"f{suffix}"
    assert write_frames(path, src) == len(src)
    back = read_file(path)
    assert len(back) == len(src)
    for a, b in zip(src, back, strict=True):
        same(a, b)
        assert b.source == "ergoglove" and b.mirrored is False
    assert not back[2].has("nose")


def test_recording_batch_and_spec_open(tmp_path: Path) -> None:
    batch = Skeleton(np.stack([f.positions for f in frames()]),
                     timestamp=np.array([float(f.timestamp) for f in frames()]),
                     camera=frames()[0].camera)
    write_frames(tmp_path / "b.jsonl", [batch])
    with open_source(f"file:{tmp_path / 'b.jsonl'}") as s:
        got = list(s)
        assert s.stats.frames == 5 and s.stats.bad == 0
    for a, b in zip(frames(), got, strict=True):
        same(a, b)
    # A bare path works by its suffix.
    assert len(list(open_source(str(tmp_path / "b.jsonl")))) == 5


def test_partial_files_are_documented_shape(tmp_path: Path) -> None:
    line = json.loads((lambda p: (write_frames(p, frames(1)), p.read_text())[1])(
        tmp_path / "one.jsonl"))
    assert set(line) == {"t", "source", "units", "joints", "up", "camera"}
    assert set(line["joints"]) == set(JOINTS)
    csv = (write_frames(tmp_path / "one.csv", frames(1)), (tmp_path / "one.csv").read_text())[1]
    meta, header = csv.splitlines()[:2]
    assert meta.startswith("# ergoglove-skeleton source=ergoglove units=m up=")
    assert header.split(",")[:4] == ["t", "head_x", "head_y", "head_z"]


@pytest.mark.parametrize("source, units, scale", [
    ("openni", "m", 1.0), ("kinect_v2", "m", 1.0), ("azure_kinect", "mm", 1000.0),
    ("azure_kinect", "m", 1.0), ("mediapipe", "m", 1.0)])
def test_tracker_names_go_through_the_adapters(tmp_path: Path, source: str, units: str,
                                               scale: float) -> None:
    path = tmp_path / "t.jsonl"
    with SkeletonWriter(path) as w:
        for i in range(3):
            joints = tracker_joints(source, flex=0.2 * i, scale=scale)
            w.write(RawFrame(float(i), source, units, joints))
    got = read_file(path)
    assert len(got) == 3 and all(g.source == source and g.mirrored is False for g in got)
    # Same skeleton as calling the adapter directly on the tracker's array.
    names = adapters.__dict__[{"openni": "OPENNI_FRAMES", "kinect_v2": "KINECT_V2_JOINTS",
                               "azure_kinect": "AZURE_KINECT_JOINTS",
                               "mediapipe": "MEDIAPIPE_LANDMARKS"}[source]]
    j = tracker_joints(source, flex=0.4, scale=scale)
    arr = np.array([j.get(n, [np.nan] * 3) for n in names])
    if source == "openni":
        ref = adapters.from_openni(dict(zip(names, arr, strict=True)), timestamp=2.0)
    elif source == "kinect_v2":
        ref = adapters.from_kinect_v2(arr, timestamp=2.0)
    elif source == "azure_kinect":
        ref = adapters.from_azure_kinect(arr * (1000.0 / scale), timestamp=2.0)
    else:
        ref = adapters.from_mediapipe_world(arr, timestamp=2.0)
    np.testing.assert_allclose(got[2].positions, ref.positions, equal_nan=True, atol=1e-12)
    # The shoulders are 0.38 m apart whatever the units of the file.
    d = np.linalg.norm(got[0].joint("left_shoulder") - got[0].joint("right_shoulder"))
    assert d == pytest.approx(0.38)


def test_csv_with_tracker_names(tmp_path: Path) -> None:
    path = tmp_path / "k.csv"
    with SkeletonWriter(path) as w:
        for i in range(3):
            w.write(RawFrame(float(i), "kinect_v2", "m", tracker_joints("kinect_v2", 0.1 * i)))
    text = path.read_text().splitlines()
    assert text[0] == "# ergoglove-skeleton source=kinect_v2 units=m"
    assert text[1].startswith("t,SpineBase_x,SpineBase_y,SpineBase_z,")
    got = read_file(path)
    assert [float(g.timestamp) for g in got] == [0.0, 1.0, 2.0]
    assert got[0].source == "kinect_v2"


# ----------------------------------------------------------------------------- handedness


def test_mirrored_file_is_detected(tmp_path: Path) -> None:
    path = tmp_path / "m.jsonl"
    write_frames(path, [native(0.0), native(0.1, mirrored=True), native(0.2)])
    with pytest.raises(MirroredSkeletonError, match=rf"{path}:2: mirrored"):
        read_file(path)
    with FileSource(path, handedness="drop") as s:
        got = list(s)
        assert len(got) == 2 and s.stats.mirrored == 1 and s.stats.frames == 2
    fixed = read_file(path, handedness="swap")
    assert [g.mirrored for g in fixed] == [False, False, False]
    same(fixed[1], native(0.1))
    flagged = read_file(path, handedness="flag")
    assert [g.mirrored for g in flagged] == [False, True, False]
    assert len(read_file(path, handedness="off")) == 3


@pytest.mark.parametrize("source", ["openni", "azure_kinect", "kinect_v2"])
def test_mirrored_tracker_labels_are_detected(tmp_path: Path, source: str) -> None:
    path = tmp_path / "m.jsonl"
    units = "m"
    write_frames(path, [RawFrame(0.0, source, units, tracker_joints(source, mirrored=True))])
    with pytest.raises(MirroredSkeletonError, match=":1: mirrored"):
        read_file(path)
    assert read_file(path, handedness="swap")[0].mirrored is False
    with open_source(f"file:{path}?handedness=drop") as s:
        assert list(s) == [] and s.stats.mirrored == 1


# ----------------------------------------------------------------------------- bad input


def good_line(t: float = 0.0) -> dict[str, object]:
    return json.loads(json.dumps({"t": t, "source": "ergoglove", "units": "m",
                                  "joints": {"neck": [0, 0, 1.5], "torso": [0, 0, 1.2]}}))


BAD_JSON: list[tuple[str, str]] = [
    ("not json", "not JSON"),
    ("[1, 2, 3]", "must be a JSON object"),
    ('{"t": 0, "source": "ergoglove", "units": "m"}', "missing key(s) joints"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {}, "frame": 1}',
     "unknown key(s) frame"),
    ('{"t": "0", "source": "ergoglove", "units": "m", "joints": {}}', "t: expected a number"),
    ('{"t": true, "source": "ergoglove", "units": "m", "joints": {}}', "t: expected a number"),
    ('{"t": NaN, "source": "ergoglove", "units": "m", "joints": {}}', "t must be finite"),
    ('{"t": 1e999, "source": "ergoglove", "units": "m", "joints": {}}', "t must be finite"),
    ('{"t": 0, "source": "kinect", "units": "m", "joints": {}}', "source: expected one of"),
    ('{"t": 0, "source": "ergoglove", "units": "cm", "joints": {}}', "units: expected m or mm"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": []}', "joints: expected an obj"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"elbow": [0,0,0]}}',
     'unknown ergoglove joint "elbow"'),
    ('{"t": 0, "source": "openni", "units": "m", "joints": {"right_wrist": [0,0,0]}}',
     'unknown openni joint "right_wrist"'),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"neck": [0,0]}}',
     "joints.neck: expected [x, y, z], got 2 values"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"neck": [0,"a",0]}}',
     "joints.neck: expected a number"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"neck": [0,NaN,0]}}',
     "NaN only marks a whole joint as missing"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"neck": [0,Infinity,0]}}',
     "Infinity is not allowed"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"neck": [0,1e400,0]}}',
     "coordinates must be finite"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {"neck": 5}}',
     "joints.neck: expected [x, y, z]"),
    ('{"t": 0, "source": "openni", "units": "m", "joints": {}, "up": [0,0,1]}',
     "up: fixed for source openni"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {}, "up": [0,0,0]}',
     "up: must not be the zero vector"),
    ('{"t": 0, "source": "ergoglove", "units": "m", "joints": {}, "up": null}',
     "up: expected [x, y, z]"),
    ('{"t": 0, "source": "mediapipe", "units": "m", "joints": {}, "camera": [0,0,0]}',
     "camera: fixed for source mediapipe"),
    ('{"t": ' + "1" * 5000 + ', "source": "ergoglove", "units": "m", "joints": {}}',
     "not a usable JSON value"),
    ("[" * 100000 + "]" * 100000, "longer than"),
]


@pytest.mark.parametrize("line, message", BAD_JSON, ids=[m for _, m in BAD_JSON])
def test_each_bad_json_line_names_file_and_line(tmp_path: Path, line: str,
                                                message: str) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_text(json.dumps(good_line(0.0)) + "\n\n" + line + "\n"
                    + json.dumps(good_line(1.0)) + "\n")
    with pytest.raises(SkeletonFormatError) as ei:
        read_file(path, handedness="off")
    assert str(ei.value).startswith(f"{path}:3: ")
    assert message in str(ei.value)
    # Skipped and counted by option; the frames around it still come through.
    with open_source(f"file:{path}?on_error=skip&handedness=off") as s:
        assert [float(f.timestamp) for f in s] == [0.0, 1.0]
        assert s.stats.bad == 1 and s.stats.frames == 2
        assert message in s.stats.last_error


def test_time_must_increase_and_bytes_must_be_utf8(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_bytes((json.dumps(good_line(1.0)) + "\n" + json.dumps(good_line(1.0)) + "\n"
                      ).encode() + b"\xff\xfe\n" + (json.dumps(good_line(0.5)) + "\n").encode())
    with pytest.raises(SkeletonFormatError, match=rf"{path}:2: t = 1.0 does not increase"):
        read_file(path, handedness="off")
    with FileSource(path, on_error="skip", handedness="off") as s:
        assert len(list(s)) == 1 and s.stats.bad == 3
    assert "does not increase" in s.stats.last_error


def csv_text(rows: list[str], header: str = "t,neck_x,neck_y,neck_z") -> str:
    return "\n".join([header, *rows]) + "\n"


BAD_CSV: list[tuple[str, str]] = [
    ("0.5,1,2", "expected 4 fields, got 3"),
    ("0.5,1,2,3,4", "expected 4 fields, got 5"),
    ("0.5,a,2,3", "neck_x: not a number"),
    ("0.5,1,,3", "NaN/empty only marks a whole joint"),
    ("0.5,inf,2,3", "is not finite"),
    (",1,2,3", "t is missing"),
    ("0.0,1,2,3", "does not increase"),
]


@pytest.mark.parametrize("row, message", BAD_CSV, ids=[m for _, m in BAD_CSV])
def test_each_bad_csv_row(tmp_path: Path, row: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(csv_text(["0.0,0,0,1.5", row, "1.0,,,"]))
    with pytest.raises(SkeletonFormatError, match=rf"^{path}:3: .*{message}"):
        read_file(path, handedness="off")
    with FileSource(path, on_error="skip", handedness="off") as s:
        got = list(s)
        assert [float(f.timestamp) for f in got] == [0.0, 1.0]
        assert s.stats.bad == 1
    assert not got[1].has("neck")


@pytest.mark.parametrize("text, message", [
    ("", "no CSV header"),
    ("x,neck_x,neck_y,neck_z\n", "header must start with t"),
    ("t,neck_x,neck_y\n", "triples"),
    ("t,neck_x,neck_z,neck_y\n", "expected NAME_x,NAME_y,NAME_z"),
    ("t,elbow_x,elbow_y,elbow_z\n", "unknown ergoglove joint 'elbow'"),
    ("t,neck_x,neck_y,neck_z,neck_x,neck_y,neck_z\n", "joint 'neck' twice"),
    ("# ergoglove-skeleton source=kinect units=m\nt\n", "source: expected one of"),
    ("# ergoglove-skeleton colour=red\nt\n", "unknown item 'colour=red'"),
    ("# ergoglove-skeleton up=0,x,1\nt\n", "up: not numbers"),
    ("# ergoglove-skeleton source=openni up=0,0,1\nt\n", "up: fixed for source openni"),
])
def test_bad_csv_header_is_fatal_even_when_skipping(tmp_path: Path, text: str,
                                                    message: str) -> None:
    path = tmp_path / "h.csv"
    path.write_text(text)
    for on_error in ("raise", "skip"):
        with pytest.raises(SkeletonFormatError, match=message), \
                FileSource(path, on_error=on_error) as s:  # type: ignore[arg-type]
            list(s)


def test_open_errors_are_one_clear_line(tmp_path: Path) -> None:
    with pytest.raises(SkeletonSourceError, match="cannot read .*nope.jsonl"):
        list(open_source(f"file:{tmp_path / 'nope.jsonl'}"))
    with pytest.raises(SkeletonSourceError, match="cannot tell the encoding"):
        open_source(f"file:{tmp_path / 'x.txt'}")
    with pytest.raises(SkeletonSourceError, match="unknown option"):
        open_source(f"file:{tmp_path / 'x.jsonl'}?colour=red")
    with pytest.raises(SkeletonSourceError, match="handedness policy must be one of"):
        open_source(f"file:{tmp_path / 'x.jsonl'}?handedness=maybe")
    with pytest.raises(SkeletonSourceError, match="speed: expected a number"):
        open_source(f"file:{tmp_path / 'x.jsonl'}?speed=nan")


def test_csv_writer_refuses_frames_it_cannot_hold(tmp_path: Path) -> None:
    a, b = native(0.0), native(0.1)
    b = Skeleton(b.positions, timestamp=0.1, up=np.array([0.0, 1.0, 0.0]), camera=b.camera)
    with pytest.raises(ValueError, match="one source, units, up and camera"), \
            SkeletonWriter(tmp_path / "x.csv") as w:
        w.write_all([a, b])


def test_speed_paces_the_replay(tmp_path: Path) -> None:
    import time

    path = tmp_path / "p.jsonl"
    write_frames(path, [native(t) for t in (0.0, 0.1, 0.2)])
    t0 = time.monotonic()
    assert len(list(open_source(f"file:{path}?speed=2"))) == 3
    assert 0.09 <= time.monotonic() - t0 < 1.0


# ----------------------------------------------------------------------------- properties

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids,
                                                               max_size=4),
    max_leaves=20)
frame_like = st.fixed_dictionaries(
    {"t": st.one_of(st.floats(), st.integers(), st.text(max_size=3)),
     "source": st.sampled_from(["ergoglove", "openni", "kinect_v2", "azure_kinect",
                                "mediapipe", "x"]),
     "units": st.sampled_from(["m", "mm", "km"]),
     "joints": st.dictionaries(st.sampled_from([*JOINTS[:6], "SpineBase", "NOSE", "x"]),
                               st.one_of(st.none(), st.lists(st.one_of(
                                   st.floats(), st.integers(), st.none()), max_size=4)),
                               max_size=5)},
    optional={"up": json_values, "camera": json_values, "x_id": json_values})


@settings(max_examples=300, deadline=None)
@given(st.one_of(json_values.map(lambda v: json.dumps(v)),
                 frame_like.map(lambda v: json.dumps(v)), st.text(max_size=60),
                 st.binary(max_size=60)))
def test_json_parser_only_raises_its_error(text: str | bytes) -> None:
    try:
        raw = parse_json_frame(text, "p:1")
    except SkeletonFormatError as e:
        assert str(e).startswith("p:1: ")
        return
    sk = to_skeleton(raw)  # anything accepted converts
    assert sk.positions.shape == (len(JOINTS), 3)
    assert not np.any(np.isinf(sk.positions))


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(st.text(alphabet="0123456789.,-naeiIf# \t", max_size=30),
                          st.just("0.5,1,2,3")), max_size=6),
       st.sampled_from(["t,neck_x,neck_y,neck_z", "t", "t,neck_x", "# x", ""]))
def test_csv_reader_only_raises_its_error(rows: list[str], header: str) -> None:
    import io

    data = ("\n".join([header, *rows]) + "\n").encode()
    try:
        got = list(read_raw_frames(io.BytesIO(data), "c.csv", "csv"))
    except SkeletonFormatError as e:
        assert str(e).startswith("c.csv")
        return
    ts = [r.t for r, _ in got]
    assert ts == sorted(set(ts)) and all(math.isfinite(t) for t in ts)
    for r, _ in got:
        to_skeleton(r)


def test_csv_parser_class_direct() -> None:
    p = CsvFrameParser("t,neck_x,neck_y,neck_z", {"units": "mm"}, "x:1")
    raw = p.parse_row("1.5,10,20,1500", "x:2")
    assert raw.units == "mm" and raw.joints["neck"] == (10.0, 20.0, 1500.0)
    np.testing.assert_allclose(to_skeleton(raw).joint("neck"), [0.01, 0.02, 1.5])
