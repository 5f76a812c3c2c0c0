"""Source adapters: axes, units, joint mapping, and the run-time handedness check."""

from __future__ import annotations

import numpy as np
import pytest
import synth

from ergoglove.ergonomics import sources
from ergoglove.ergonomics.angles import skeleton_angles
from ergoglove.ergonomics.skeleton import MirroredSkeletonError

POSE = {"arm": "right", "flexion": 35.0, "abduction": 15.0, "elbow": 75.0,
        "trunk_flexion": 12.0}
# Body world (x right, y anterior, z up) -> each camera frame; camera 2.5 m in front.
ROS = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
KINECT_V2 = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
AZURE = np.array([[-1.0, 0, 0], [0, 0, -1], [0, -1, 0]])
MEDIAPIPE = AZURE


def _to(r: np.ndarray, t: np.ndarray, pts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: r @ v + t for k, v in pts.items()}


def _expected() -> dict[str, float]:
    a = skeleton_angles(synth.skeleton(**POSE), "right")  # type: ignore[arg-type]
    return {k: float(getattr(a, k)) for k in ("upper_arm_flexion", "upper_arm_abduction",
                                              "elbow_flexion", "trunk_flexion")}


def _check(sk: sources.Skeleton) -> None:
    a = skeleton_angles(sk, "right")
    for k, v in _expected().items():
        assert float(getattr(a, k)) == pytest.approx(v, abs=1e-6), k
    assert sk.mirrored is False


def _openni_frames(swap: bool = False, user: int = 1) -> dict[str, np.ndarray]:
    pts = _to(ROS, np.array([2.5, 0.0, -1.4]), synth.body_points(**POSE))  # type: ignore[arg-type]
    names = {"head": "head", "neck": "neck", "torso": "torso"}
    for side in ("left", "right"):
        other = ("right" if side == "left" else "left") if swap else side
        for nj, j in (("shoulder", "shoulder"), ("elbow", "elbow"), ("hand", "wrist"),
                      ("hip", "hip"), ("knee", "knee"), ("foot", "ankle")):
            names[f"{side}_{nj}"] = f"{other}_{j}"
    return {f"{k}_{user}": pts[v] for k, v in names.items()}


def test_openni_axes_and_mapping() -> None:
    sk = sources.from_openni(_openni_frames(), user=1)
    _check(sk)
    np.testing.assert_allclose(sk.up, [0, 0, 1])


def test_openni_camera_view_labels_are_caught_and_can_be_swapped() -> None:
    frames = _openni_frames(swap=True)
    with pytest.raises(MirroredSkeletonError, match="mirrored"):
        sources.from_openni(frames, user=1)
    _check(sources.from_openni(frames, user=1, labels="camera"))
    _check(sources.from_openni(frames, user=1, handedness="swap"))
    flagged = sources.from_openni(frames, user=1, handedness="flag")
    assert flagged.mirrored is True


def test_openni_missing_frame_raises() -> None:
    frames = _openni_frames()
    del frames["neck_1"]
    with pytest.raises(KeyError, match="neck_1"):
        sources.from_openni(frames, user=1)


def _kinect_v2_array(r: np.ndarray = KINECT_V2) -> np.ndarray:
    pts = _to(r, np.array([0.0, -1.4, 2.5]) if r is KINECT_V2 else np.zeros(3),
              synth.body_points(**POSE))  # type: ignore[arg-type]
    to_joint = sources._KINECT_V2_TO_JOINT
    arr = np.zeros((25, 3))
    for i, name in enumerate(sources.KINECT_V2_JOINTS):
        arr[i] = pts[to_joint[name]] if name in to_joint else [9.0, 9.0, 9.0]
    return arr


def test_kinect_v2_axes_and_mapping() -> None:
    _check(sources.from_kinect_v2(_kinect_v2_array()))


def test_kinect_v2_not_tracked_joint_is_nan() -> None:
    state = np.full(25, 2)
    state[sources.KINECT_V2_JOINTS.index("WristRight")] = 0
    sk = sources.from_kinect_v2(_kinect_v2_array(), tracking_state=state)
    assert not sk.has("right_wrist")
    assert np.isnan(skeleton_angles(sk, "right").elbow_flexion)


def test_kinect_v2_mirrored_image_is_detected() -> None:
    arr = _kinect_v2_array()
    arr[:, 0] *= -1.0  # a mirrored (left-handed) camera frame
    with pytest.raises(MirroredSkeletonError):
        sources.from_kinect_v2(arr)
    _check(sources.from_kinect_v2(arr, handedness="unmirror"))
    # Swapping labels would put the other arm's posture on "right": not the same pose.
    swapped = skeleton_angles(sources.from_kinect_v2(arr, handedness="swap"), "right")
    assert float(swapped.upper_arm_flexion) != pytest.approx(POSE["flexion"], abs=1.0)


def test_azure_kinect_millimetres_and_axes() -> None:
    pts = _to(AZURE, np.array([0.0, 1.4, 2.5]), synth.body_points(**POSE))  # type: ignore[arg-type]
    to_joint = sources._AZURE_TO_JOINT
    arr = np.zeros((32, 3))
    for i, name in enumerate(sources.AZURE_KINECT_JOINTS):
        arr[i] = 1000.0 * pts[to_joint[name]] if name in to_joint else 0.0
    sk = sources.from_azure_kinect(arr, confidence=np.full(32, 2))
    _check(sk)
    assert sk.joint("neck")[2] == pytest.approx(2.5, abs=0.15)  # metres, not mm
    low = np.full(32, 2)
    low[sources.AZURE_KINECT_JOINTS.index("ELBOW_RIGHT")] = 0
    assert not sources.from_azure_kinect(arr, confidence=low).has("right_elbow")


def _mediapipe_array(selfie: bool = False) -> np.ndarray:
    pts = _to(MEDIAPIPE, np.array([0.0, 1.0, 0.0]), synth.body_points(**POSE))  # type: ignore[arg-type]
    arr = np.zeros((33, 4))
    arr[:, 3] = 0.99
    for i, name in enumerate(sources.MEDIAPIPE_LANDMARKS):
        j = sources._MEDIAPIPE_DIRECT.get(name)
        if j is not None:
            arr[i, :3] = pts[j]
    if selfie:
        arr[:, 0] *= -1.0
    return arr


def test_mediapipe_world_landmarks() -> None:
    sk = sources.from_mediapipe_world(_mediapipe_array())
    a = skeleton_angles(sk, "right")
    exp = _expected()
    # MediaPipe's neck and torso are synthesised (mid-shoulders, mid-trunk) so the body
    # frame matches; arm angles must agree.
    for k in ("upper_arm_flexion", "upper_arm_abduction", "elbow_flexion"):
        assert float(getattr(a, k)) == pytest.approx(exp[k], abs=1e-6)
    assert sk.mirrored is False


def test_mediapipe_mirrored_coordinates_are_detected() -> None:
    with pytest.raises(MirroredSkeletonError):
        sources.from_mediapipe_world(_mediapipe_array(selfie=True))
    sk = sources.from_mediapipe_world(_mediapipe_array(selfie=True), handedness="unmirror")
    assert float(skeleton_angles(sk, "right").upper_arm_flexion) == pytest.approx(
        POSE["flexion"], abs=1e-6)


def test_low_visibility_landmark_is_dropped() -> None:
    arr = _mediapipe_array()
    arr[sources.MEDIAPIPE_LANDMARKS.index("right_wrist"), 3] = 0.1
    assert not sources.from_mediapipe_world(arr).has("right_wrist")


def test_wrong_shapes_raise() -> None:
    with pytest.raises(ValueError, match="25"):
        sources.from_kinect_v2(np.zeros((24, 3)))
    with pytest.raises(ValueError):
        sources.from_mediapipe_world(np.zeros((33, 2)))


def test_handedness_evidence_without_cues_is_inconclusive() -> None:
    sk = synth.skeleton(drop=("nose", "left_ear", "right_ear", "left_toe", "right_toe"))
    sk = sources.replace(sk, camera=None)
    assert np.isnan(sources.handedness_evidence(sk))
    assert sources.check_handedness(sk).mirrored is None


def test_handedness_scalar_agrees() -> None:
    """The single-frame (plain float) handedness vote equals the vectorised one, on
    random skeletons with joints lost, mirrored ones, and sideways cues."""
    from ergoglove.ergonomics import sources as srcs

    rng = np.random.default_rng(12)
    from ergoglove.ergonomics.skeleton import JOINTS as _J
    from ergoglove.ergonomics.skeleton import Skeleton as _S

    n = 400
    pos = rng.normal(size=(n, len(_J), 3))
    pos[rng.random(size=(n, len(_J))) < 0.15] = np.nan
    batch = _S(pos, timestamp=np.arange(n, dtype=float), camera=np.array([0.0, 2.0, 1.0]))
    want = srcs.handedness_evidence(batch)
    for i in range(n):
        one = _S(pos[i], timestamp=float(i), camera=np.array([0.0, 2.0, 1.0]))
        got = float(srcs.handedness_evidence(one))
        assert (np.isnan(got) and np.isnan(want[i])) or got == pytest.approx(want[i]), i
