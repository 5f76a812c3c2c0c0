"""ROS bags written here with rosbags' own writers (ROS 1 .bag and ROS 2 directories):
openni_tracker TF frames and Azure Kinect body-tracking markers read back as the same
skeletons the adapters give; users/bodies picked; bad bags and topics reported."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from skeleton_helpers import tracker_joints

from ergoglove.ergonomics import sources as adapters
from ergoglove.ergonomics.skeleton import MirroredSkeletonError
from ergoglove.skeleton_sources import SkeletonFormatError, SkeletonSourceError, open_source

TF_DEF = "geometry_msgs/TransformStamped[] transforms"
NUMPY = {"bool": bool, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8,
         "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
         "int64": np.int64, "uint64": np.uint64, "float32": np.float32,
         "float64": np.float64}


def typestore(ros: int) -> Typestore:
    ts = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    if ros == 1:  # noetic's store has neither; bags embed their definitions anyway
        ts.register(get_types_from_msg(TF_DEF, "tf2_msgs/msg/TFMessage"))
        ts.register(get_types_from_msg(TF_DEF, "tf/msg/tfMessage"))
    return ts


def build(ts: Typestore, name: str, **values: Any) -> Any:
    """A message with every field at its zero value, then ``values``."""
    fields: dict[str, Any] = {}
    for fname, (kind, arg) in ts.fielddefs[name][1]:
        if fname in values:
            fields[fname] = values[fname]
        elif kind == 2:  # NAME
            fields[fname] = build(ts, arg)
        elif kind == 1:  # BASE
            fields[fname] = "" if arg[0] == "string" else NUMPY[arg[0]](0)
        else:  # ARRAY (3) / SEQUENCE (4)
            (ekind, earg), n = arg
            if ekind == 1 and earg[0] != "string":
                fields[fname] = np.zeros(n if kind == 3 else 0, dtype=NUMPY[earg[0]])
            else:
                fields[fname] = [build(ts, earg) if ekind == 2 else "" for _ in
                                 range(n if kind == 3 else 0)]
    return ts.types[name](**fields)


def stamp(ts: Typestore, t: float) -> Any:
    sec = int(t)
    return build(ts, "builtin_interfaces/msg/Time", sec=sec, nanosec=int(round((t - sec) * 1e9)))


def header(ts: Typestore, t: float, frame: str) -> Any:
    return build(ts, "std_msgs/msg/Header", stamp=stamp(ts, t), frame_id=frame)


class Bag:
    """Writes one or more topics into a ROS 1 or ROS 2 bag."""

    def __init__(self, path: Path, ros: int) -> None:
        self.ros, self.ts = ros, typestore(ros)
        self.w: Any = Writer1(path) if ros == 1 else Writer2(path, version=9)
        self.w.open()
        self.conns: dict[str, Any] = {}

    def write(self, topic: str, msgtype: str, msg: Any, t: float) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.w.add_connection(topic, msgtype, typestore=self.ts)
        data = (self.ts.serialize_ros1(msg, msgtype) if self.ros == 1
                else self.ts.serialize_cdr(msg, msgtype))
        self.w.write(self.conns[topic], int(t * 1e9), data)

    def raw(self, topic: str, msgtype: str, data: bytes, t: float) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.w.add_connection(topic, msgtype, typestore=self.ts)
        self.w.write(self.conns[topic], int(t * 1e9), data)

    def close(self) -> None:
        self.w.close()


def tf_messages(ts: Typestore, msgtype: str, t: float, user: int, joints: dict[str, list[float]],
                per_message: int) -> list[Any]:
    """openni_tracker publishes one transform per joint; ``per_message`` groups them."""
    trs = []
    for name, xyz in joints.items():
        v = build(ts, "geometry_msgs/msg/Vector3", x=xyz[0], y=xyz[1], z=xyz[2])
        q = build(ts, "geometry_msgs/msg/Quaternion", w=1.0)
        tr = build(ts, "geometry_msgs/msg/Transform", translation=v, rotation=q)
        trs.append(build(ts, "geometry_msgs/msg/TransformStamped",
                         header=header(ts, t, "openni_depth_frame"),
                         child_frame_id=f"/{name}_{user}" if user == 2 else f"{name}_{user}",
                         transform=tr))
    return [build(ts, msgtype, transforms=trs[i:i + per_message])
            for i in range(0, len(trs), per_message)]


def marker_array(ts: Typestore, t: float, bodies: dict[int, dict[str, list[float]]]) -> Any:
    markers = []
    for body, joints in bodies.items():
        for name, xyz in joints.items():
            idx = adapters.AZURE_KINECT_JOINTS.index(name)
            p = build(ts, "geometry_msgs/msg/Point", x=xyz[0], y=xyz[1], z=xyz[2])
            pose = build(ts, "geometry_msgs/msg/Pose", position=p,
                         orientation=build(ts, "geometry_msgs/msg/Quaternion", w=1.0))
            markers.append(build(ts, "visualization_msgs/msg/Marker",
                                 header=header(ts, t, "depth_camera_link"),
                                 id=body * 100 + idx, type=2, pose=pose))
    return build(ts, "visualization_msgs/msg/MarkerArray", markers=markers)


def openni_reference(flex: float, t: float) -> adapters.Skeleton:
    j = tracker_joints("openni", flex)
    return adapters.from_openni({f"{k}_1": v for k, v in j.items()}, user=1, timestamp=t)


def bag_path(tmp_path: Path, ros: int) -> Path:
    return tmp_path / ("run.bag" if ros == 1 else "run_ros2")


@pytest.mark.parametrize("ros, msgtype", [(1, "tf/msg/tfMessage"), (1, "tf2_msgs/msg/TFMessage"),
                                          (2, "tf2_msgs/msg/TFMessage")])
def test_openni_tf_frames(tmp_path: Path, ros: int, msgtype: str) -> None:
    path = bag_path(tmp_path, ros)
    bag = Bag(path, ros)
    times = [10.0 + i / 30 for i in range(4)]
    for i, t in enumerate(times):
        # Two users in view, joints split over messages; an unrelated camera frame too.
        for user, flex in ((2, 0.5), (1, 0.1 * i)):
            for m in tf_messages(bag.ts, msgtype, t, user, tracker_joints("openni", flex), 4):
                bag.write("/tf", msgtype, m, t)
        cam = tf_messages(bag.ts, msgtype, t, 0, {"camera_link": [0.0, 0.0, 0.0]}, 1)[0]
        bag.write("/tf", msgtype, cam, t)
    # A cycle that loses joints is given up on, not half-used.
    for m in tf_messages(bag.ts, msgtype, 20.0, 1, dict(list(
            tracker_joints("openni").items())[:5]), 5):
        bag.write("/tf", msgtype, m, 20.0)
    bag.close()

    with open_source(f"rosbag:{path}?topic=/tf") as src:
        got = list(src)
        assert len(got) == 4
        for i, (g, t) in enumerate(zip(got, times, strict=True)):
            assert float(g.timestamp) == pytest.approx(t, abs=1e-9)
            np.testing.assert_allclose(g.positions, openni_reference(0.1 * i, t).positions,
                                       atol=1e-12)
            assert g.source == "openni" and g.mirrored is False
        assert src.stats.incomplete == 1 and src.stats.ignored >= 4
    with open_source(f"rosbag:{path}?user=2") as src:  # the only skeleton topic: no topic=
        got = list(src)
        assert len(got) == 4
        np.testing.assert_allclose(got[0].positions, openni_reference(0.5, 0).positions,
                                   atol=1e-12)


@pytest.mark.parametrize("ros", [1, 2])
def test_openni_camera_view_labels_caught_and_swapped(tmp_path: Path, ros: int) -> None:
    path = bag_path(tmp_path, ros)
    bag = Bag(path, ros)
    for m in tf_messages(bag.ts, "tf2_msgs/msg/TFMessage", 1.0, 1,
                         tracker_joints("openni", mirrored=True), 15):
        bag.write("/tf", "tf2_msgs/msg/TFMessage", m, 1.0)
    bag.close()
    with pytest.raises(MirroredSkeletonError, match="message 1 .user 1.: mirrored"):
        list(open_source(f"rosbag:{path}"))
    for spec in (f"rosbag:{path}?labels=camera", f"rosbag:{path}?handedness=swap"):
        (sk,) = list(open_source(spec))
        np.testing.assert_allclose(sk.positions, openni_reference(0.0, 1.0).positions,
                                   atol=1e-12)


@pytest.mark.parametrize("ros", [1, 2])
def test_azure_kinect_markers(tmp_path: Path, ros: int) -> None:
    path = bag_path(tmp_path, ros)
    bag = Bag(path, ros)
    times = [5.0 + i / 15 for i in range(3)]
    for i, t in enumerate(times):
        bodies = {3: tracker_joints("azure_kinect", 0.2 * i),
                  1: tracker_joints("azure_kinect", 0.7)}
        if i == 1:
            del bodies[1]  # body 1 left the view for a frame
        bag.write("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
                  marker_array(bag.ts, t, bodies), t)
    # An unrelated topic is left alone.
    bag.write("/tf", "tf2_msgs/msg/TFMessage", build(bag.ts, "tf2_msgs/msg/TFMessage"), 6.0)
    bag.close()

    def ref(flex: float, t: float) -> adapters.Skeleton:
        j = tracker_joints("azure_kinect", flex)
        a = np.array([j.get(n, [np.nan] * 3) for n in adapters.AZURE_KINECT_JOINTS]) * 1000
        return adapters.from_azure_kinect(a, timestamp=t)

    # The body-tracking topic is found by itself: /tf is not a skeleton unless asked for.
    with open_source(f"rosbag:{path}") as src:
        assert src.topic == "/body_tracking_data"  # type: ignore[attr-defined]
    with open_source(f"rosbag:{path}?topic=/body_tracking_data&body=3") as src:
        got = list(src)
        assert [float(g.timestamp) for g in got] == pytest.approx(times)
        for i, g in enumerate(got):
            np.testing.assert_allclose(g.positions, ref(0.2 * i, 0).positions, atol=1e-9,
                                       equal_nan=True)
            assert g.source == "azure_kinect" and g.mirrored is False
    # Without body=, each frame takes the lowest id in view.
    got = list(open_source(f"rosbag:{path}?topic=/body_tracking_data"))
    np.testing.assert_allclose(got[0].positions, ref(0.7, 0).positions, atol=1e-9,
                               equal_nan=True)
    np.testing.assert_allclose(got[1].positions, ref(0.2, 0).positions, atol=1e-9,
                               equal_nan=True)


def test_mirrored_markers_detected(tmp_path: Path) -> None:
    path = bag_path(tmp_path, 2)
    bag = Bag(path, 2)
    bag.write("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
              marker_array(bag.ts, 1.0, {0: tracker_joints("azure_kinect", mirrored=True)}), 1.0)
    bag.close()
    with pytest.raises(MirroredSkeletonError):
        list(open_source(f"rosbag:{path}"))
    src = open_source(f"rosbag:{path}?handedness=drop")
    assert list(src) == [] and src.stats.mirrored == 1


def test_bad_bags_and_topics(tmp_path: Path) -> None:
    with pytest.raises(SkeletonSourceError, match="no such file"):
        open_source(f"rosbag:{tmp_path / 'none.bag'}").open()
    (tmp_path / "junk.bag").write_bytes(b"#ROSBAG V2.0\nnot really")
    with pytest.raises(SkeletonSourceError, match="not a readable ROS bag"):
        open_source(f"rosbag:{tmp_path / 'junk.bag'}").open()
    path = bag_path(tmp_path, 2)
    bag = Bag(path, 2)
    bag.write("/chatter", "std_msgs/msg/String", build(bag.ts, "std_msgs/msg/String"), 1.0)
    bag.write("/tf", "tf2_msgs/msg/TFMessage", build(bag.ts, "tf2_msgs/msg/TFMessage"), 1.0)
    bag.raw("/body_tracking_data", "visualization_msgs/msg/MarkerArray", b"\x00\x01\x00", 2.0)
    bag.close()
    with pytest.raises(SkeletonSourceError, match="topic /chatter has type std_msgs/msg/String"):
        open_source(f"rosbag:{path}?topic=/chatter").open()
    with pytest.raises(SkeletonSourceError, match="no topic /nope .topics: /body_tracking"):
        open_source(f"rosbag:{path}?topic=/nope").open()
    with pytest.raises(SkeletonFormatError, match="message 1: cannot decode"):
        list(open_source(f"rosbag:{path}?topic=/body_tracking_data"))
    src = open_source(f"rosbag:{path}?topic=/body_tracking_data&on_error=skip")
    assert list(src) == [] and src.stats.bad == 1
    with pytest.raises(SkeletonSourceError, match="user: expected an integer"):
        open_source(f"rosbag:{path}?user=me")


def test_bare_paths_pick_the_backend(tmp_path: Path) -> None:
    path = bag_path(tmp_path, 2)
    bag = Bag(path, 2)
    bag.write("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
              marker_array(bag.ts, 1.0, {0: tracker_joints("azure_kinect")}), 1.0)
    bag.close()
    assert len(list(open_source(str(path)))) == 1  # a directory with metadata.yaml


def test_infinite_marker_is_one_error_and_skippable(tmp_path: Path) -> None:
    path = bag_path(tmp_path, 1)
    bag = Bag(path, 1)
    for i in range(3):
        joints = tracker_joints("azure_kinect", 0.1 * i)
        if i == 1:
            joints["ELBOW_RIGHT"] = [float("inf"), 0.0, 1.0]
        bag.write("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
                  marker_array(bag.ts, 1.0 + i / 15, {0: joints}), 1.0 + i / 15)
    bag.close()
    with pytest.raises(SkeletonFormatError, match=r"message 2.*marker position not finite"):
        list(open_source(f"rosbag:{path}"))
    src = open_source(f"rosbag:{path}?on_error=skip")
    assert len(list(src)) == 2 and src.stats.bad == 1
