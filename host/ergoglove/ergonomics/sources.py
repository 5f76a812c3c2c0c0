"""Adapters from skeleton trackers to :class:`Skeleton`, and the run-time handedness check.

Each adapter keeps the source's own coordinate frame (converted to metres) and records in
the skeleton where "up" and the camera are in it; angles never depend on the source's
axes because they are taken in the body frame built from the joints themselves.  What
does depend on the source is whether "left_*" really is the person's left: a mirrored
image or a tracker that labels from the camera's view swaps the arms.  Every adapter
therefore runs :func:`check_handedness` (unless told not to).

Sources and their conventions
-----------------------------
OpenNI / NiTE, 15 joints, as ROS ``openni_tracker`` publishes them on /tf:
    frames ``head neck torso {left,right}_{shoulder,elbow,hand,hip,knee,foot}``, each
    with the user id appended (``head_1``) relative to ``openni_depth_frame``.  That frame
    follows ROS: x away from the camera, y to the camera's left, z up; metres; camera at
    the origin.  openni_tracker negates NiTE's X before publishing, and with the mirror
    mode of its shipped configuration the "left_*" frames are the *person's right* (a
    long-known quirk).  The run-time check catches it either way; ``labels="camera"``
    swaps up front when you know your setup does this.  NiTE's "hand" is the wrist end of
    the forearm and is mapped to ``wrist``; "foot" to ``ankle``; pelvis = mid-hips.
Kinect v2 (Kinect for Windows SDK 2.0), 25 joints (JointType order):
    camera space, metres, origin at the depth sensor, x to the sensor's left, y up
    (tilts with the sensor; pass the floor-plane normal as ``up`` if it is tilted),
    z out of the sensor towards the person.  Labels are the person's own left/right.
    ``SpineShoulder`` (on the shoulder line) is mapped to ``neck``, ``SpineMid`` to
    ``torso``, ``SpineBase`` to ``pelvis``, ``Foot*`` to ``*_toe``.
Azure Kinect Body Tracking, 32 joints (k4abt_joint_id_t order):
    depth camera frame, millimetres (converted), x right, y down, z forward from the
    camera; up is -y for a level camera (pass the IMU's gravity as ``up`` otherwise).
    Labels are the person's own.  ``SPINE_NAVEL`` -> torso, ``NECK`` -> neck, ``FOOT_*``
    -> toes; nose and ears are kept for the handedness check and neck twist.
MediaPipe Pose, 33 world landmarks:
    metres, origin at the midpoint of the hips, x to the image's right, y down, z away
    from the camera (smaller z = closer); up is -y; the camera is taken at z = -3 m
    (only its direction matters).  Labels are the person's own *for an unmirrored
    image*; a selfie-mirrored image gives a mirror person that cannot be detected
    (see :func:`check_handedness`).  neck = mid-shoulders, pelvis = mid-hips,
    torso = midway between them, head = mid-ears.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from .bodyframe import trunk_axes
from .scalar import div as _div
from .scalar import flat_trunk_axes as _flat_trunk_axes
from .skeleton import JOINT_INDEX, JOINTS, FloatArray, MirroredSkeletonError, Skeleton

HandednessPolicy = Literal["raise", "swap", "unmirror", "flag", "off"]

OPENNI_FRAMES: tuple[str, ...] = (
    "head", "neck", "torso",
    "left_shoulder", "left_elbow", "left_hand",
    "right_shoulder", "right_elbow", "right_hand",
    "left_hip", "left_knee", "left_foot",
    "right_hip", "right_knee", "right_foot",
)  # fmt: skip
_OPENNI_TO_JOINT = {
    "head": "head", "neck": "neck", "torso": "torso",
    "left_shoulder": "left_shoulder", "left_elbow": "left_elbow", "left_hand": "left_wrist",
    "right_shoulder": "right_shoulder", "right_elbow": "right_elbow",
    "right_hand": "right_wrist",
    "left_hip": "left_hip", "left_knee": "left_knee", "left_foot": "left_ankle",
    "right_hip": "right_hip", "right_knee": "right_knee", "right_foot": "right_ankle",
}  # fmt: skip

KINECT_V2_JOINTS: tuple[str, ...] = (
    "SpineBase", "SpineMid", "Neck", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip
_KINECT_V2_TO_JOINT = {
    "SpineBase": "pelvis", "SpineMid": "torso", "SpineShoulder": "neck", "Head": "head",
    "ShoulderLeft": "left_shoulder", "ElbowLeft": "left_elbow", "WristLeft": "left_wrist",
    "ShoulderRight": "right_shoulder", "ElbowRight": "right_elbow",
    "WristRight": "right_wrist",
    "HipLeft": "left_hip", "KneeLeft": "left_knee", "AnkleLeft": "left_ankle",
    "FootLeft": "left_toe",
    "HipRight": "right_hip", "KneeRight": "right_knee", "AnkleRight": "right_ankle",
    "FootRight": "right_toe",
}  # fmt: skip

AZURE_KINECT_JOINTS: tuple[str, ...] = (
    "PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK",
    "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT",
    "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT",
    "CLAVICLE_RIGHT", "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT",
    "HAND_RIGHT", "HANDTIP_RIGHT", "THUMB_RIGHT",
    "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT",
    "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
    "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT",
)  # fmt: skip
_AZURE_TO_JOINT = {
    "PELVIS": "pelvis", "SPINE_NAVEL": "torso", "NECK": "neck", "HEAD": "head",
    "SHOULDER_LEFT": "left_shoulder", "ELBOW_LEFT": "left_elbow", "WRIST_LEFT": "left_wrist",
    "SHOULDER_RIGHT": "right_shoulder", "ELBOW_RIGHT": "right_elbow",
    "WRIST_RIGHT": "right_wrist",
    "HIP_LEFT": "left_hip", "KNEE_LEFT": "left_knee", "ANKLE_LEFT": "left_ankle",
    "FOOT_LEFT": "left_toe",
    "HIP_RIGHT": "right_hip", "KNEE_RIGHT": "right_knee", "ANKLE_RIGHT": "right_ankle",
    "FOOT_RIGHT": "right_toe",
    "NOSE": "nose", "EAR_LEFT": "left_ear", "EAR_RIGHT": "right_ear",
    "CLAVICLE_LEFT": "left_clavicle", "CLAVICLE_RIGHT": "right_clavicle",
}  # fmt: skip

MEDIAPIPE_LANDMARKS: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer",
    "right_eye_inner", "right_eye", "right_eye_outer", "left_ear", "right_ear",
    "mouth_left", "mouth_right", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_pinky", "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)  # fmt: skip
_MEDIAPIPE_DIRECT = {
    "nose": "nose", "left_ear": "left_ear", "right_ear": "right_ear",
    "left_shoulder": "left_shoulder", "right_shoulder": "right_shoulder",
    "left_elbow": "left_elbow", "right_elbow": "right_elbow",
    "left_wrist": "left_wrist", "right_wrist": "right_wrist",
    "left_hip": "left_hip", "right_hip": "right_hip",
    "left_knee": "left_knee", "right_knee": "right_knee",
    "left_ankle": "left_ankle", "right_ankle": "right_ankle",
    "left_foot_index": "left_toe", "right_foot_index": "right_toe",
}  # fmt: skip


# --------------------------------------------------------------------------- handedness

# Evidence is a weighted vote in [-1, 1]; beyond this margin it is taken as decided.
HANDEDNESS_MARGIN = 0.3


def handedness_evidence(skeleton: Skeleton) -> FloatArray:
    """Per frame, a vote in [-1, 1]: > 0 the labels agree with the geometry, < 0 the
    skeleton is mirrored, NaN no cue available.

    The body frame built from the labels has y = z x x; with correct labels y points
    out of the person's front.  Cues for "front": the person faces the camera (trackers
    assume it), the nose is in front of the ears, the toes are in front of the ankles.
    """
    if not skeleton.batch_shape:
        return np.asarray(_evidence_one(skeleton))  # one frame: plain floats, ~10x faster
    y = trunk_axes(skeleton)[..., 1, :]
    votes: list[tuple[FloatArray, float]] = []

    def vote(direction: FloatArray, weight: float) -> None:
        n = np.linalg.norm(direction, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.sum(y * direction, axis=-1) / n
        # A cue that is nearly sideways is no evidence either way.
        votes.append((np.where(np.isnan(c), np.nan,
                               np.where(np.abs(c) > 0.2, np.sign(c), 0.0)), weight))

    if skeleton.camera is not None:
        vote(skeleton.camera - skeleton.joint("torso"), 1.0)
    ears_mid = 0.5 * (skeleton.joint("left_ear") + skeleton.joint("right_ear"))
    vote(skeleton.joint("nose") - ears_mid, 1.0)
    vote(skeleton.joint("left_toe") - skeleton.joint("left_ankle"), 0.5)
    vote(skeleton.joint("right_toe") - skeleton.joint("right_ankle"), 0.5)

    num = np.zeros(skeleton.batch_shape)
    den = np.zeros(skeleton.batch_shape)
    for v, w in votes:
        ok = np.isfinite(v)
        num = num + np.where(ok, w * np.nan_to_num(v), 0.0)
        den = den + np.where(ok, w, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


_JI = JOINT_INDEX
(_J_NECK, _J_TORSO, _J_RSH, _J_LSH, _J_LEAR, _J_REAR, _J_NOSE, _J_LTOE, _J_LANKLE, _J_RTOE,
 _J_RANKLE) = (JOINT_INDEX[n] for n in (
    "neck", "torso", "right_shoulder", "left_shoulder", "left_ear", "right_ear", "nose",
    "left_toe", "left_ankle", "right_toe", "right_ankle"))
_sqrt = math.sqrt


def _evidence_one(skeleton: Skeleton) -> float:
    """:func:`handedness_evidence` of one frame on plain floats (the stream path reads
    every frame through it); the same formulas in the same order, and
    ``test_handedness_scalar_agrees`` holds them together.  Vectors written out as
    floats (scalar.arm_angles' way: the calls and tuples cost more than the arithmetic)."""
    p = skeleton.positions.ravel().tolist()
    _, (y0, y1, y2), _ = _flat_trunk_axes(p, _J_NECK, _J_TORSO, _J_RSH, _J_LSH)
    j = 3 * _J_TORSO
    t0, t1, t2 = p[j], p[j + 1], p[j + 2]
    cues: list[tuple[float, float, float, float]] = []
    if skeleton.camera is not None:
        cam = skeleton.camera.tolist()
        cues.append((cam[0] - t0, cam[1] - t1, cam[2] - t2, 1.0))
    k, j, i = 3 * _J_LEAR, 3 * _J_REAR, 3 * _J_NOSE
    cues.append((p[i] - 0.5 * (p[k] + p[j]), p[i + 1] - 0.5 * (p[k + 1] + p[j + 1]),
                 p[i + 2] - 0.5 * (p[k + 2] + p[j + 2]), 1.0))
    k, j = 3 * _J_LTOE, 3 * _J_LANKLE
    cues.append((p[k] - p[j], p[k + 1] - p[j + 1], p[k + 2] - p[j + 2], 0.5))
    k, j = 3 * _J_RTOE, 3 * _J_RANKLE
    cues.append((p[k] - p[j], p[k + 1] - p[j + 1], p[k + 2] - p[j + 2], 0.5))
    num = den = 0.0
    for d0, d1, d2, w in cues:
        c = _div(y0 * d0 + y1 * d1 + y2 * d2, _sqrt(d0 * d0 + d1 * d1 + d2 * d2))
        if c != c:
            continue
        num += w * (0.0 if abs(c) <= 0.2 else (1.0 if c > 0 else -1.0))
        den += w
    return num / den if den > 0 else float("nan")


def check_handedness(skeleton: Skeleton, policy: HandednessPolicy = "raise") -> Skeleton:
    """Detect a mirrored skeleton and act on it.

    Geometry cannot tell *why* a skeleton is mirrored, and the two causes need different
    fixes, so the default is to refuse:
    "raise" -> :class:`MirroredSkeletonError`;
    "swap" -> exchange left/right labels of the mirrored frames (right for a tracker that
    labels from the camera's view, like openni_tracker's mirror mode: true geometry,
    swapped names);
    "unmirror" -> reflect the coordinates (x -> -x, also ``up`` and ``camera``) of the
    mirrored frames, keeping the labels (right for a left-handed / mirrored camera
    frame with anatomically correct names);
    "flag" -> only set ``mirrored``; "off" -> no check.
    ``mirrored`` is set to True/False when every frame is decided, None otherwise.

    A selfie-mirrored *image* fed to a tracker that names joints from the image gives a
    consistent mirror person (mirrored geometry and swapped names): no geometric check
    can see that; do not feed mirrored images.
    """
    if policy == "off":
        return skeleton
    if policy not in ("raise", "swap", "unmirror", "flag"):
        raise ValueError(f"unknown handedness policy {policy!r}")
    if not skeleton.batch_shape:
        # One frame (every frame of a stream): the same decision on a float, without
        # the half-dozen numpy calls on 0-d arrays below (~15 us a frame).
        e = _evidence_one(skeleton)
        if not e < -HANDEDNESS_MARGIN:  # NaN: undecided, not mirrored
            return skeleton._with(mirrored=False if abs(e) > HANDEDNESS_MARGIN else None)
    ev = handedness_evidence(skeleton)
    mirrored = ev < -HANDEDNESS_MARGIN
    decided = np.abs(ev) > HANDEDNESS_MARGIN
    if np.any(mirrored):
        if policy == "raise":
            n = int(np.count_nonzero(mirrored))
            raise MirroredSkeletonError(
                f"{n} of {mirrored.size} frame(s) from {skeleton.source!r} are mirrored: "
                "the 'left' joints are on the person's right. Fix the source's mirror "
                "setting or use labels='camera' / handedness='swap'."
            )
        done = False if np.all(decided) else None
        if policy == "swap":
            swapped = skeleton.swapped_left_right()
            p = np.where(mirrored[..., None, None], swapped.positions, skeleton.positions)
            return replace(skeleton, positions=p, mirrored=done)
        if policy == "unmirror":
            if skeleton.batch_shape and not np.all(mirrored == mirrored.flat[0]):
                # up/camera are shared by all frames, so a partly mirrored recording
                # cannot be reflected frame by frame.
                raise MirroredSkeletonError("only some frames are mirrored; cannot unmirror")
            flip = np.array([-1.0, 1.0, 1.0])
            cam = None if skeleton.camera is None else skeleton.camera * flip
            return replace(skeleton, positions=skeleton.positions * flip, up=skeleton.up * flip,
                           camera=cam, mirrored=done)
    # Any mirrored frame flags the whole skeleton; all-correct needs every frame decided.
    flag: bool | None = True if np.any(mirrored) else (False if np.all(decided) else None)
    return skeleton._with(mirrored=flag)  # only the flag changes: nothing to re-check


# --------------------------------------------------------------------------- adapters


def _array_joints(
    joints: npt.ArrayLike, names: tuple[str, ...], source: str
) -> FloatArray:
    a = np.asarray(joints, dtype=np.float64)
    if a.ndim < 2 or a.shape[-2] != len(names) or a.shape[-1] < 3:
        raise ValueError(
            f"{source}: expected shape (..., {len(names)}, 3) joint array, got {a.shape}"
        )
    return a[..., :3]


def _empty(lead: tuple[int, ...]) -> FloatArray:
    return np.full(lead + (len(JOINTS), 3), np.nan)


def _put(p: FloatArray, name: str, xyz: FloatArray) -> None:
    p[..., JOINTS.index(name), :] = xyz


def _mask_unconfident(
    a: FloatArray, confidence: npt.ArrayLike | None, minimum: float
) -> FloatArray:
    if confidence is None:
        return a
    c = np.asarray(confidence, dtype=np.float64)
    if c.shape != a.shape[:-1]:
        raise ValueError(f"confidence shape {c.shape} does not match joints {a.shape[:-1]}")
    return np.where((c >= minimum)[..., None], a, np.nan)


_IndexMap = tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]
_INDEX_MAPS: dict[tuple[tuple[str, ...], int], _IndexMap] = {}


def _index_map(names: tuple[str, ...], to_joint: Mapping[str, str]
               ) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """(SDK indices, our indices) of the joints ``to_joint`` maps, computed once."""
    key = (names, id(to_joint))
    m = _INDEX_MAPS.get(key)
    if m is None:
        pairs = [(i, JOINT_INDEX[to_joint[n]]) for i, n in enumerate(names) if n in to_joint]
        m = _INDEX_MAPS[key] = (np.array([i for i, _ in pairs], dtype=np.intp),
                                np.array([j for _, j in pairs], dtype=np.intp))
    return m


def _from_indexed(a: FloatArray, names: Sequence[str], to_joint: Mapping[str, str],
                  source: str, timestamp: float | FloatArray, up: npt.ArrayLike,
                  handedness: HandednessPolicy) -> Skeleton:
    """A skeleton from an SDK's joint array (..., len(names), 3) in metres: the joints
    ``to_joint`` names are copied over, the rest of ours stay NaN."""
    src, dst = _index_map(tuple(names), to_joint)
    p = _empty(a.shape[:-2])
    p[..., dst, :] = a[..., src, :]  # one copy (a per-joint loop cost ~30 us a frame)
    sk = Skeleton(p, timestamp=timestamp, up=np.asarray(up, dtype=np.float64),
                  camera=np.zeros(3), source=source)
    return check_handedness(sk, handedness)


_OPENNI_ROWS = np.array([JOINT_INDEX[_OPENNI_TO_JOINT[f]] for f in OPENNI_FRAMES], dtype=np.intp)


def _openni_one(frames: Mapping[str, npt.ArrayLike], suffix: str) -> FloatArray | None:
    """One frame's joint rows (every translation a 3-vector) in one copy, as a live
    tracker's stream delivers them (the loop below costs ~20 us a frame); None for
    anything else (batches, bad shapes: the loop's checks and messages)."""
    try:
        a = np.array([frames[f + suffix] for f in OPENNI_FRAMES], dtype=np.float64)
    except (ValueError, TypeError):
        return None
    if a.shape != (len(OPENNI_FRAMES), 3):
        return None
    p = _empty(())
    p[_OPENNI_ROWS] = a
    return p


def from_openni(
    frames: Mapping[str, npt.ArrayLike],
    *,
    user: int | None = None,
    timestamp: float | FloatArray = 0.0,
    labels: Literal["tracker", "camera"] = "tracker",
    handedness: HandednessPolicy = "raise",
) -> Skeleton:
    """From openni_tracker tf translations {frame name: (x, y, z) metres}.

    ``user`` selects the "_<id>" suffix; ``labels="camera"`` swaps left/right first
    (for the mirror-mode configuration that labels joints from the camera's view).
    """
    suffix = "" if user is None else f"_{user}"
    missing = [f for f in OPENNI_FRAMES if f + suffix not in frames]
    if missing:
        raise KeyError(f"openni: missing frames {[m + suffix for m in missing]}")
    p = _openni_one(frames, suffix)
    if p is None:
        first = np.asarray(frames[OPENNI_FRAMES[0] + suffix], dtype=np.float64)
        p = _empty(first.shape[:-1])
        for f in OPENNI_FRAMES:
            xyz = np.asarray(frames[f + suffix], dtype=np.float64)
            if xyz.shape != first.shape or xyz.shape[-1] != 3:
                raise ValueError(f"openni: frame {f + suffix!r} has shape {xyz.shape}")
            _put(p, _OPENNI_TO_JOINT[f], xyz)
    _put(p, "pelvis", 0.5 * (p[..., JOINTS.index("left_hip"), :]
                             + p[..., JOINTS.index("right_hip"), :]))
    sk = Skeleton(p, timestamp=timestamp, up=np.array([0.0, 0.0, 1.0]),
                  camera=np.zeros(3), source="openni")
    if labels == "camera":
        sk = sk.swapped_left_right()
    elif labels != "tracker":
        raise ValueError(f"labels must be 'tracker' or 'camera', got {labels!r}")
    return check_handedness(sk, handedness)


def from_kinect_v2(
    joints: npt.ArrayLike,
    *,
    tracking_state: npt.ArrayLike | None = None,
    timestamp: float | FloatArray = 0.0,
    up: npt.ArrayLike = (0.0, 1.0, 0.0),
    handedness: HandednessPolicy = "raise",
) -> Skeleton:
    """From Kinect v2 camera-space joints (..., 25, 3) in metres, JointType order.

    ``tracking_state`` (..., 25): 0 NotTracked, 1 Inferred, 2 Tracked; not-tracked
    joints become NaN (inferred ones are kept: the filter and plausibility checks
    deal with their noise).
    """
    a = _mask_unconfident(_array_joints(joints, KINECT_V2_JOINTS, "kinect_v2"),
                          tracking_state, 1.0)
    return _from_indexed(a, KINECT_V2_JOINTS, _KINECT_V2_TO_JOINT, "kinect_v2", timestamp,
                         up, handedness)


def from_azure_kinect(
    joints_mm: npt.ArrayLike,
    *,
    confidence: npt.ArrayLike | None = None,
    timestamp: float | FloatArray = 0.0,
    up: npt.ArrayLike = (0.0, -1.0, 0.0),
    min_confidence: int = 1,
    handedness: HandednessPolicy = "raise",
) -> Skeleton:
    """From Azure Kinect Body Tracking joints (..., 32, 3) in millimetres.

    ``confidence`` (..., 32): K4ABT_JOINT_CONFIDENCE_NONE 0, LOW 1, MEDIUM 2, HIGH 3;
    joints below ``min_confidence`` become NaN.
    """
    a = _array_joints(joints_mm, AZURE_KINECT_JOINTS, "azure_kinect") / 1000.0
    a = _mask_unconfident(a, confidence, float(min_confidence))
    return _from_indexed(a, AZURE_KINECT_JOINTS, _AZURE_TO_JOINT, "azure_kinect",
                         timestamp, up, handedness)


def azure_kinect_slots() -> tuple[int, ...]:
    """Per Azure Kinect joint index (``AZURE_KINECT_JOINTS``), the row of ``JOINTS`` it
    fills, -1 for a joint we do not use: lets a reader build our joint rows directly."""
    return tuple(JOINT_INDEX[_AZURE_TO_JOINT[n]] if n in _AZURE_TO_JOINT else -1
                 for n in AZURE_KINECT_JOINTS)


_AZURE_UP = (0.0, -1.0, 0.0)  # the depth camera's -y (its y axis points down)


def azure_kinect_from_rows(rows: Sequence[Sequence[float]] | Sequence[float], *,
                           timestamp: float = 0.0) -> Skeleton:
    """One frame of ``JOINTS`` rows (metres, NaN = absent) filled through
    :func:`azure_kinect_slots` (the ROS driver's MarkerArray), or the same rows as one
    flat list of ``3 * len(JOINTS)`` floats: what :func:`from_azure_kinect` gives for
    it, no confidence, no handedness check (the source runs its own)."""
    p = np.array(rows, dtype=np.float64)
    if p.ndim == 1 and p.size == 3 * len(JOINTS):
        p = p.reshape(len(JOINTS), 3)  # flat (a flat list converts ~3x faster)
    if p.shape != (len(JOINTS), 3):
        raise ValueError(f"positions must have shape ({len(JOINTS)}, 3), got {p.shape}")
    if np.isinf(p).any():
        raise ValueError("positions contain infinite values")
    # Skeleton's own checks on a constant up and camera, done once (_AZURE_ROWS_FRAME):
    # the per-frame construction cost as much as the decoding of the markers
    return _AZURE_ROWS_FRAME._with(positions=p, timestamp=timestamp)


_AZURE_ROWS_FRAME = Skeleton(np.zeros((len(JOINTS), 3)), up=np.array(_AZURE_UP),
                             camera=np.zeros(3), source="azure_kinect")
for _a in (_AZURE_ROWS_FRAME.up, _AZURE_ROWS_FRAME.camera):
    _a.setflags(write=False)  # shared by every frame


def from_mediapipe_world(
    landmarks: npt.ArrayLike,
    *,
    visibility: npt.ArrayLike | None = None,
    timestamp: float | FloatArray = 0.0,
    min_visibility: float = 0.5,
    handedness: HandednessPolicy = "raise",
) -> Skeleton:
    """From MediaPipe Pose world landmarks (..., 33, 3) metres (a 4th column, if given,
    is taken as visibility)."""
    raw = np.asarray(landmarks, dtype=np.float64)
    if visibility is None and raw.ndim >= 2 and raw.shape[-1] >= 4:
        visibility = raw[..., 3]
    a = _array_joints(raw, MEDIAPIPE_LANDMARKS, "mediapipe")
    a = _mask_unconfident(a, visibility, min_visibility)
    idx = {n: i for i, n in enumerate(MEDIAPIPE_LANDMARKS)}
    p = _empty(a.shape[:-2])
    for name, joint in _MEDIAPIPE_DIRECT.items():
        _put(p, joint, a[..., idx[name], :])
    shoulders = 0.5 * (a[..., idx["left_shoulder"], :] + a[..., idx["right_shoulder"], :])
    hips = 0.5 * (a[..., idx["left_hip"], :] + a[..., idx["right_hip"], :])
    _put(p, "neck", shoulders)
    _put(p, "pelvis", hips)
    _put(p, "torso", 0.5 * (shoulders + hips))
    _put(p, "head", 0.5 * (a[..., idx["left_ear"], :] + a[..., idx["right_ear"], :]))
    sk = Skeleton(p, timestamp=timestamp, up=np.array([0.0, -1.0, 0.0]),
                  camera=np.array([0.0, 0.0, -3.0]), source="mediapipe")
    return check_handedness(sk, handedness)
