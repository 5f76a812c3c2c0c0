"""The bag reader's gaps (issue 12, point 5), on Azure Kinect body-tracking bags written
with rosbags' own ROS 1 writer (MarkerArray on /body_tracking_data, 32 joints, plus
/tf_static as the driver publishes it): the body-tracking topic is picked by itself,
messages with nobody in view are counted, a damaged compressed chunk is one line naming
the file and the message, and ``on_error=skip`` reads on past it."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import Writer as Writer1
from skeleton_helpers import tracker_joints
from test_skeleton_rosbag import Bag, build, header, marker_array, typestore

from ergoglove.skeleton_sources import SkeletonFormatError, SkeletonSourceError, open_source

TOPIC = "/body_tracking_data"
MARKERS = "visualization_msgs/msg/MarkerArray"


def _tf_static(bag: Bag) -> None:
    ts = bag.ts
    tr = build(ts, "geometry_msgs/msg/TransformStamped",
               header=header(ts, 0.0, "camera_base"), child_frame_id="depth_camera_link",
               transform=build(ts, "geometry_msgs/msg/Transform",
                               rotation=build(ts, "geometry_msgs/msg/Quaternion", w=1.0)))
    bag.write("/tf_static", "tf2_msgs/msg/TFMessage",
              build(ts, "tf2_msgs/msg/TFMessage", transforms=[tr]), 0.0)


def _azure_bag(path: Path, n: int = 30, empty_every: int = 0, compress: bool = False,
               ) -> list[float]:
    """n messages at 15 Hz; every ``empty_every``-th has no body. Returns frame times."""
    if compress:
        bag = Bag.__new__(Bag)
        bag.ros, bag.ts, bag.conns = 1, typestore(1), {}
        bag.w = Writer1(path)
        bag.w.set_compression(Writer1.CompressionFormat.BZ2)
        bag.w.chunk_threshold = 20_000  # several chunks (a 32-marker message is ~5 kB)
        bag.w.open()
    else:
        bag = Bag(path, 1)
    _tf_static(bag)
    times = []
    for i in range(n):
        t = 1.0 + i / 15
        if empty_every and i % empty_every == empty_every - 1:
            bodies: dict = {}
        else:
            bodies = {0: tracker_joints("azure_kinect", 0.3)}
            times.append(t)
        bag.write(TOPIC, MARKERS, marker_array(bag.ts, t, bodies), t)
    bag.close()
    return times


def test_body_tracking_topic_picked_and_empty_messages_counted(tmp_path: Path) -> None:
    path = tmp_path / "azure.bag"
    times = _azure_bag(path, n=20, empty_every=4)
    with open_source(f"rosbag:{path}") as src:  # no ?topic=: /tf_static is not a skeleton
        got = list(src)
    assert src.topic == TOPIC
    assert [float(g.timestamp) for g in got] == pytest.approx(times)
    assert src.stats.no_body == 5 and src.stats.frames == 15 and src.stats.bad == 0
    # Asked for, a TF topic is still read as one (and here has no tracker frames).
    with open_source(f"rosbag:{path}?topic=/tf_static") as src:
        assert list(src) == []


def test_only_static_tf_is_no_skeleton_topic(tmp_path: Path) -> None:
    path = tmp_path / "static.bag"
    bag = Bag(path, 1)
    _tf_static(bag)
    bag.close()
    with pytest.raises(SkeletonSourceError, match="no skeleton topic"):
        open_source(f"rosbag:{path}").open()


def _damage_second_chunk(path: Path) -> None:
    with Reader1(path) as r:
        chunks = sorted(r.chunks.values(), key=lambda c: c.datapos)
    assert len(chunks) >= 3, "the fixture needs several chunks"
    c = chunks[1]
    raw = bytearray(path.read_bytes())
    for k in range(c.datapos + 8, c.datapos + 40):
        raw[k] ^= 0x5A
    path.write_bytes(bytes(raw))


def test_damaged_chunk_is_one_line_and_skip_reads_on(tmp_path: Path) -> None:
    path = tmp_path / "damaged.bag"
    times = _azure_bag(path, n=40, compress=True)
    assert len(list(open_source(f"rosbag:{path}"))) == len(times)  # intact first
    _damage_second_chunk(path)
    with pytest.raises(SkeletonFormatError) as e:
        list(open_source(f"rosbag:{path}"))
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and "message " in msg and "damaged" in msg
    src = open_source(f"rosbag:{path}?on_error=skip")
    got = list(src)
    assert src.stats.bad == 1
    # The frames of the damaged chunk are lost, those of the chunks after it are read.
    assert 0 < len(got) < len(times)
    assert float(got[-1].timestamp) == pytest.approx(times[-1])
    assert len([g for g in got if float(g.timestamp) > float(got[0].timestamp) + 1.0]) > 0


def test_record_with_a_source_that_gives_no_frame_fails(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from ergoglove.cli import main

    path = tmp_path / "azure.bag"
    _azure_bag(path, n=6)
    out = tmp_path / "run.mcap"
    # body=7 is nobody in this bag: the recording would have no skeleton at all.
    rc = main(["record", "--port", "loop://", "--out", str(out), "--duration", "0.3",
               "--skeleton", f"rosbag:{path}?body=7", "-q"])
    err = capsys.readouterr().err
    assert rc != 0, err
    line = next(ln for ln in err.splitlines() if "gave no frame" in ln)
    assert f"rosbag:{path}?body=7" in line and "ignored" in line
    assert out.exists()  # what was recorded is kept


def test_monitor_with_a_source_that_gives_no_frame_fails(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """``monitor`` too: a skeleton source that yields nothing is an error that says why
    (before the glove's own complaint), not a silent camera-less session."""
    from ergoglove.cli import main

    path = tmp_path / "azure.bag"
    _azure_bag(path, n=6)
    rc = main(["monitor", "--port", "loop://", "--skeleton", f"rosbag:{path}?body=7",
               "--frames", "1", "--interval", "0.3"])
    err = capsys.readouterr().err
    assert rc == 1, err
    line = next(ln for ln in err.splitlines() if "gave no frame" in ln)
    assert line.startswith("ergoglove monitor: error:")
    assert f"rosbag:{path}?body=7" in line and "ignored" in line
    # with the body that is there: no such error
    assert main(["monitor", "--port", "loop://", "--skeleton", f"rosbag:{path}",
                 "--frames", "1", "--interval", "0.3"]) == 1  # no glove on loop://
    assert "gave no frame" not in capsys.readouterr().err
