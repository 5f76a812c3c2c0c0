"""World up (issue 12, point 4): every source takes ``?up=x,y,z``; a bag, whose format
carries no gravity, estimates it from the standing body over the first seconds (and
says so), so that a camera pitched down does not read as trunk flexion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from skeleton_helpers import tracker_joints
from test_skeleton_rosbag import Bag, marker_array

from ergoglove.ergonomics.angles import skeleton_angles
from ergoglove.skeleton_sources import SkeletonSourceError, open_source, write_frames

PITCH = 13.0  # deg, the camera looking down at the worker


def _pitched(joints: dict[str, list[float]]) -> dict[str, list[float]]:
    # Azure camera axes: x right, y down, z forward; looking down = turning about x.
    c, s = np.cos(np.radians(PITCH)), np.sin(np.radians(PITCH))
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return {k: (rx @ np.asarray(v)).tolist() for k, v in joints.items()}


def _bag(path: Path, seconds: float = 4.0) -> np.ndarray:
    bag = Bag(path, 1)
    for i in range(int(seconds * 15)):
        t = 1.0 + i / 15
        bag.write("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
                  marker_array(bag.ts, t, {0: _pitched(tracker_joints("azure_kinect"))}), t)
    bag.close()
    c, s = np.cos(np.radians(PITCH)), np.sin(np.radians(PITCH))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]) @ np.array([0.0, -1.0, 0.0])


def _trunk(frames) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.array([float(skeleton_angles(f, "right").trunk_flexion) for f in frames])


def test_pitched_camera_is_not_trunk_flexion(tmp_path: Path) -> None:
    path = tmp_path / "pitched.bag"
    true_up = _bag(path)
    level = list(open_source(f"rosbag:{path}?up=source"))  # the adapter's level camera
    assert np.all(np.abs(np.abs(_trunk(level)) - PITCH) < 0.5)
    with open_source(f"rosbag:{path}") as src:  # estimated from the standing body
        est = list(src)
        assert "estimated from the standing body" in src.up_status
    assert np.all(np.abs(_trunk(est)) < 0.5)
    np.testing.assert_allclose(est[-1].up, true_up, atol=1e-6)
    given = ",".join(f"{v:.6f}" for v in true_up)
    with open_source(f"rosbag:{path}?up={given}") as src:
        got = list(src)
        assert src.up_status.startswith("up given")
    assert np.all(np.abs(_trunk(got)) < 0.01)


def test_every_source_takes_up(tmp_path: Path) -> None:
    path = tmp_path / "pitched.bag"
    _bag(path, seconds=0.5)
    frames = list(open_source(f"rosbag:{path}?up=source"))
    jl = tmp_path / "f.jsonl"
    write_frames(jl, frames)
    got = list(open_source(f"file:{jl}?up=0,-1,0.2"))
    assert np.allclose(got[0].up, np.array([0, -1, 0.2]) / np.linalg.norm([0, -1, 0.2]))
    for bad in ("1,2", "0,0,0", "up", "nan,1,0"):
        with pytest.raises(SkeletonSourceError, match="up: expected x,y,z"):
            open_source(f"file:{jl}?up={bad}")
