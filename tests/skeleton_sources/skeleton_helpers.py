"""A standing person facing the camera, and the same points in each tracker's frame and
naming, for the skeleton-source tests."""

from __future__ import annotations

import numpy as np

from ergoglove.ergonomics.skeleton import JOINTS, Skeleton

# Body world: x the person's right, y anterior, z up; the camera 2.5 m in front.
CAMERA_WORLD = np.array([0.0, 2.5, 1.4])


def body_points(flex: float = 0.0) -> dict[str, np.ndarray]:
    """All JOINTS; the right arm raised forward by ``flex`` radians, for varied frames."""
    p: dict[str, np.ndarray] = {}
    for side, sx in (("left", -1.0), ("right", 1.0)):
        p[f"{side}_hip"] = np.array([0.1 * sx, 0.0, 1.0])
        p[f"{side}_knee"] = np.array([0.1 * sx, 0.02, 0.55])
        p[f"{side}_ankle"] = np.array([0.1 * sx, 0.0, 0.1])
        p[f"{side}_toe"] = np.array([0.1 * sx, 0.15, 0.05])
        p[f"{side}_shoulder"] = np.array([0.19 * sx, 0.0, 1.5])
        p[f"{side}_ear"] = np.array([0.08 * sx, 0.0, 1.7])
        p[f"{side}_clavicle"] = np.array([0.04 * sx, 0.0, 1.5])  # Azure's CLAVICLE joints
    p["pelvis"] = np.array([0.0, 0.0, 1.0])
    p["torso"] = np.array([0.0, 0.0, 1.25])
    p["neck"] = np.array([0.0, 0.0, 1.5])
    p["head"] = np.array([0.0, 0.0, 1.7])
    p["nose"] = np.array([0.0, 0.1, 1.7])
    p["left_elbow"] = np.array([-0.19, 0.0, 1.2])
    p["left_wrist"] = np.array([-0.19, 0.05, 0.95])
    u = np.array([0.0, np.sin(flex), -np.cos(flex)])
    p["right_elbow"] = p["right_shoulder"] + 0.3 * u
    p["right_wrist"] = p["right_elbow"] + np.array([0.0, 0.27, 0.0])
    return p


def native(t: float, flex: float = 0.0, mirrored: bool = False) -> Skeleton:
    pts = body_points(flex)
    pos = np.array([pts[j] for j in JOINTS])
    sk = Skeleton(pos, timestamp=t, up=np.array([0.0, 0.0, 1.0]), camera=CAMERA_WORLD.copy(),
                  source="ergoglove")
    return sk.swapped_left_right() if mirrored else sk


def swap_name(n: str) -> str:
    for a, b in (("left", "right"), ("right", "left"), ("LEFT", "RIGHT"), ("RIGHT", "LEFT"),
                 ("Left", "Right"), ("Right", "Left")):
        if a in n:
            return n.replace(a, b)
    return n


# Camera frames (world p -> R (p - c)); see ergonomics.sources for the conventions.
ROS = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # openni_depth_frame
AZURE = np.array([[-1.0, 0, 0], [0, 0, -1], [0, -1, 0]])  # x right, y down, z forward
KINECT_V2 = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])

OPENNI_NAMES = {
    "head": "head", "neck": "neck", "torso": "torso",
    "left_shoulder": "left_shoulder", "left_elbow": "left_elbow", "left_hand": "left_wrist",
    "right_shoulder": "right_shoulder", "right_elbow": "right_elbow",
    "right_hand": "right_wrist", "left_hip": "left_hip", "left_knee": "left_knee",
    "left_foot": "left_ankle", "right_hip": "right_hip", "right_knee": "right_knee",
    "right_foot": "right_ankle",
}  # fmt: skip
AZURE_NAMES = {
    "PELVIS": "pelvis", "SPINE_NAVEL": "torso", "NECK": "neck", "HEAD": "head",
    "SHOULDER_LEFT": "left_shoulder", "ELBOW_LEFT": "left_elbow", "WRIST_LEFT": "left_wrist",
    "SHOULDER_RIGHT": "right_shoulder", "ELBOW_RIGHT": "right_elbow",
    "WRIST_RIGHT": "right_wrist", "HIP_LEFT": "left_hip", "KNEE_LEFT": "left_knee",
    "ANKLE_LEFT": "left_ankle", "FOOT_LEFT": "left_toe", "HIP_RIGHT": "right_hip",
    "KNEE_RIGHT": "right_knee", "ANKLE_RIGHT": "right_ankle", "FOOT_RIGHT": "right_toe",
    "NOSE": "nose", "EAR_LEFT": "left_ear", "EAR_RIGHT": "right_ear",
}  # fmt: skip
KINECT_NAMES = {
    "SpineBase": "pelvis", "SpineMid": "torso", "SpineShoulder": "neck", "Head": "head",
    "ShoulderLeft": "left_shoulder", "ElbowLeft": "left_elbow", "WristLeft": "left_wrist",
    "ShoulderRight": "right_shoulder", "ElbowRight": "right_elbow",
    "WristRight": "right_wrist", "HipLeft": "left_hip", "KneeLeft": "left_knee",
    "AnkleLeft": "left_ankle", "FootLeft": "left_toe", "HipRight": "right_hip",
    "KneeRight": "right_knee", "AnkleRight": "right_ankle", "FootRight": "right_toe",
}  # fmt: skip
MEDIAPIPE_NAMES = {n: n for n in (
    "nose", "left_ear", "right_ear", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
    "right_knee", "left_ankle", "right_ankle")} | {
    "left_foot_index": "left_toe", "right_foot_index": "right_toe"}


def tracker_joints(source: str, flex: float = 0.0, mirrored: bool = False,
                   scale: float = 1.0) -> dict[str, list[float]]:
    """{tracker's joint name: [x, y, z]} in the tracker's frame, times ``scale``."""
    pts = body_points(flex)
    if source == "openni":
        r, c, names = ROS, np.array([0.0, 2.5, 1.4]), OPENNI_NAMES
    elif source == "azure_kinect":
        r, c, names = AZURE, CAMERA_WORLD, AZURE_NAMES
    elif source == "kinect_v2":
        r, c, names = KINECT_V2, CAMERA_WORLD, KINECT_NAMES
    elif source == "mediapipe":
        r, c, names = AZURE, pts["pelvis"], MEDIAPIPE_NAMES
    else:
        raise ValueError(source)
    out = {}
    for tracker, joint in names.items():
        name = swap_name(tracker) if mirrored else tracker
        out[name] = [float(v) * scale for v in r @ (pts[joint] - c)]
    return out
