"""Skeleton frames from a recorded bag through the public API (issue 12, point 7).

Writes an Azure Kinect body-tracking bag (ROS 1, MarkerArray, 32 joints, 15 Hz) with
rosbags' own writer, then measures, best CPU time of 5 interleaved runs:
- baseline: rosbags' own reading and decoding of every message (``AnyReader.messages`` +
  ``deserialize``), the strongest fair alternative doing the same reading;
- ours: ``open_source("rosbag:...")`` (reading, decoding, the Azure adapter, the
  handedness check, world up) and both arms scored on each frame
  (``BothArmsScorer.push_skeleton``, as every pipeline does by default).
The project's own share per frame is ours minus the baseline.

    .venv/bin/python bench/bench_skeleton.py [--frames N] [--json bench/results.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

from ergoglove.ergonomics.arms import BothArmsScorer
from ergoglove.ergonomics.calibration import PersonCalibration
from ergoglove.ergonomics.sources import AZURE_KINECT_JOINTS
from ergoglove.skeleton_sources import open_source

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Figure, report  # noqa: E402

MARKERS = "visualization_msgs/msg/MarkerArray"

# A standing person 1.5 m in front of the camera (x right, y down, z forward), metres.
_BODY = {
    "PELVIS": (0.0, 0.0, 1.5), "SPINE_NAVEL": (0.0, -0.2, 1.5), "SPINE_CHEST": (0.0, -0.35, 1.5),
    "NECK": (0.0, -0.5, 1.5), "CLAVICLE_LEFT": (0.05, -0.45, 1.5),
    "SHOULDER_LEFT": (0.19, -0.45, 1.5), "ELBOW_LEFT": (0.2, -0.15, 1.5),
    "WRIST_LEFT": (0.2, -0.1, 1.25), "CLAVICLE_RIGHT": (-0.05, -0.45, 1.5),
    "SHOULDER_RIGHT": (-0.19, -0.45, 1.5), "ELBOW_RIGHT": (-0.2, -0.15, 1.5),
    "WRIST_RIGHT": (-0.2, -0.1, 1.24), "HIP_LEFT": (0.1, 0.0, 1.5),
    "KNEE_LEFT": (0.1, 0.45, 1.5), "ANKLE_LEFT": (0.1, 0.9, 1.5),
    "FOOT_LEFT": (0.1, 0.95, 1.35), "HIP_RIGHT": (-0.1, 0.0, 1.5),
    "KNEE_RIGHT": (-0.1, 0.45, 1.5), "ANKLE_RIGHT": (-0.1, 0.9, 1.5),
    "FOOT_RIGHT": (-0.1, 0.95, 1.35), "HEAD": (0.0, -0.7, 1.5), "NOSE": (0.0, -0.68, 1.4),
    "EAR_LEFT": (0.08, -0.7, 1.5), "EAR_RIGHT": (-0.08, -0.7, 1.5),
}


def _write_bag(path: Path, frames: int) -> None:
    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    w = Writer(path)
    w.open()
    conn = w.add_connection("/body_tracking_data", MARKERS, typestore=ts)
    for i in range(frames):
        t = 1.0 + i / 15
        sec, nsec = int(t), int(round((t - int(t)) * 1e9))
        markers: list[Any] = []
        for j, name in enumerate(AZURE_KINECT_JOINTS):
            x, y, z = _BODY.get(name, (math.nan, math.nan, math.nan))
            if math.isnan(x):
                continue
            hdr = T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](
                sec=sec, nanosec=nsec), frame_id="depth_camera_link")
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x + 0.01 * math.sin(i / 5), y=y, z=z),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            markers.append(_marker(T, hdr, j, pose))
        msg = T[MARKERS](markers=markers)
        w.write(conn, int(t * 1e9), ts.serialize_ros1(msg, MARKERS))
    w.close()


def _marker(T: Any, hdr: Any, j: int, pose: Any) -> Any:

    zero_t = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)
    return T["visualization_msgs/msg/Marker"](
        header=hdr, ns="", id=j, type=2, action=0, pose=pose,
        scale=T["geometry_msgs/msg/Vector3"](x=0.05, y=0.05, z=0.05),
        color=T["std_msgs/msg/ColorRGBA"](r=1.0, g=1.0, b=1.0, a=1.0), lifetime=zero_t,
        frame_locked=False, points=[], colors=[], text="", mesh_resource="",
        mesh_use_embedded_materials=False)


def _best_of(fns: list[Callable[[], int]], repeat: int) -> list[tuple[float, int]]:
    """Best CPU time (this process's, ``time.process_time``) of each function, the
    runs interleaved: on a machine shared with other jobs, wall time swings by 2-10x
    from one second to the next, and a difference of two wall-clock bests taken a
    minute apart can even come out negative; CPU time of interleaved runs does not."""
    best = [math.inf] * len(fns)
    n = [0] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.process_time()
            n[i] = fn()
            best[i] = min(best[i], time.process_time() - t0)
    return list(zip(best, n, strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=900)
    ap.add_argument("--repeat", type=int, default=5, help="interleaved runs (best of)")
    ap.add_argument("--json")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "azure.bag"
        _write_bag(path, a.frames)

        def base() -> int:
            n = 0
            with AnyReader([path]) as r:
                for c, _t, raw in r.messages(connections=r.connections):
                    r.deserialize(raw, c.msgtype)
                    n += 1
            return n

        cal = PersonCalibration(person="bench", arm="right", upper_arm_length=0.30,
                                lower_arm_length=0.26, angle_offsets={},
                                wrist_reference=(1.0, 0.0, 0.0, 0.0),
                                forearm_mounting=(1.0, 0.0, 0.0, 0.0), source="nominal")

        def ours() -> int:
            sc = BothArmsScorer(cal)
            n = 0
            for sk in open_source(f"rosbag:{path}"):
                sc.push_skeleton(sk)
                n += 1
            return n

        (t_base, n_base), (t_ours, n_ours) = _best_of([base, ours], a.repeat)
    if n_base != a.frames or n_ours != a.frames:
        raise SystemExit(f"frames read: baseline {n_base}, ours {n_ours}, want {a.frames}")
    cmd = f"bench/bench_skeleton.py --frames {a.frames} --repeat {a.repeat}"
    own = (t_ours - t_base) / a.frames * 1e3
    figures = [
        Figure("skeleton bag: frames/s read + adapted + checked + both arms scored",
               a.frames / t_ours, "frames/s", "rosbags' own reading and decoding",
               a.frames / t_base, "higher", cmd),
        Figure("skeleton bag: the project's own share per frame (both arms)", own, "ms/frame",
               "rosbags' decoding per frame", t_base / a.frames * 1e3, "lower", cmd),
    ]
    report(figures, a.json)


if __name__ == "__main__":
    main()
